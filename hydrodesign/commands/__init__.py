"""Sub-commands of ``hydrodesign`` beyond the core ones, one module each (see
``hydrodesign.cli._command_modules``): a module defines ``register(subparsers, parents)``."""
