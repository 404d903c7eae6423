"""Errors that reach users, each naming where the problem is and what to do about it.

Readers and stages raise ``InputError`` instead of letting a parser's traceback escape, so
the command line and the Blender panel can show one clear sentence and keep going.
"""

from __future__ import annotations

import os


class InputError(Exception):
    """Bad input from a user's file, with its location and the fix."""

    def __init__(
        self,
        path: str | os.PathLike | None,
        problem: str,
        fix: str = "",
        *,
        line: int | None = None,
        frame: int | None = None,
    ) -> None:
        self.path = None if path is None else os.fspath(path)
        self.problem = problem
        self.fix = fix
        self.line = line
        self.frame = frame
        super().__init__(self.message())

    def message(self) -> str:
        where = self.path or "input"
        if self.line is not None:
            where += f", line {self.line}"
        if self.frame is not None:
            where += f", frame {self.frame}"
        text = f"{where}: {self.problem}"
        if self.fix:
            text += f". {self.fix}"
        return text


class OutputError(Exception):
    """A result could not be written (unwritable folder, full disk); nothing was left half-written."""
