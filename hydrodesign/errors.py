"""Errors that the user, not the code, has to fix.

:class:`InputError` is raised for bad user input (a model file, a CLI argument, a measurement
campaign). Its message is one line that names where the problem is (file and field, or the CLI
option) and, where possible, what would be accepted. The CLI prints it as
``hydrodesign: error: <message>`` and exits with status 2, without a traceback.
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad user input; the message is one line naming the file/field or CLI argument."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))
