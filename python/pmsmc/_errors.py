"""The exceptions of pmsmc.

Every failure on user input (the spec, the tables, an argument) is a :class:`SpecError`
carrying the fields of the compiler's diagnostic: the message, the file, the 1-based line
and column, and the dotted spec key (or the table column). ``pmsmc check`` exits with code 2
on the same errors. Anything else (a bug, a failed write) is a :class:`PmsmcError`.
"""

from __future__ import annotations

from typing import Optional

__all__ = ["PmsmcError", "SpecError"]


class PmsmcError(Exception):
    """A failure of pmsmc that is not the user's input (the CLI's exit code 1).

    Attributes:
        message: the message alone, one line.
        file: the file it concerns, or None.
        line: the 1-based line in ``file``, or None.
        column: the 1-based column, or None.
        key: the dotted spec key (``"sampling.period_s"``) or the table column, or None.
        kind: ``"input"`` (a :class:`SpecError`) or ``"internal"``.
    """

    def __init__(
        self,
        text: str,
        *,
        message: Optional[str] = None,
        file: Optional[str] = None,
        line: Optional[int] = None,
        column: Optional[int] = None,
        key: Optional[str] = None,
        kind: str = "internal",
    ) -> None:
        super().__init__(text)
        self.text = text
        self.message = text if message is None else message
        self.file = file
        self.line = line
        self.column = column
        self.key = key
        self.kind = kind

    def __str__(self) -> str:
        return self.text

    def __reduce__(self):  # picklable with its fields (multiprocessing, joblib)
        return (
            _rebuild,
            (type(self), self.text, self.message, self.file, self.line, self.column, self.key, self.kind),
        )


class SpecError(PmsmcError, ValueError):
    """Bad input: the spec, its tables or an argument (``pmsmc check`` exits with 2).

    ``str(e)`` is the one-line message the CLI prints, e.g.
    ``error: pmsmc.toml:31:12: `sampling.period_s`: expected a sampling period ...``;
    the parts are the attributes ``message``, ``file``, ``line``, ``column`` and ``key``.
    """

    def __init__(self, text: str, **fields) -> None:
        fields.setdefault("kind", "input")
        super().__init__(text, **fields)


def _rebuild(cls, text, message, file, line, column, key, kind):
    return cls(text, message=message, file=file, line=line, column=column, key=key, kind=kind)


def spec_error(message: str, key: Optional[str] = None) -> SpecError:
    """A :class:`SpecError` raised by the Python layer itself (no file)."""
    text = "error: " + (f"`{key}`: " if key else "") + message
    return SpecError(text, message=message, key=key)
