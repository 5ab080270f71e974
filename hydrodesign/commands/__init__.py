"""The sub-commands of ``hydrodesign``, one module each: a command module defines
``register(subparsers, parents)`` (found by ``hydrodesign.cli._command_modules``) and parses
its arguments, calls the library and prints or writes the result; :mod:`.shared` holds the
steps they share."""
