"""Problems found in a released dataset's files (HOTS, OCID-VLG), each naming the file and the field.

A validator (:func:`nsman.data.hots.validate_hots`, :func:`nsman.data.ocid_vlg.validate_ocid_vlg`) walks a
tree and returns every :class:`Problem` it finds; a loader raises :class:`DataFormatError` with the
error-severity ones of the files it reads. Warnings (a box that disagrees with a second annotation, an
ignored stray file) never stop a loader; they are kept on what it returns.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from nsman.checkpoint import InputError

Severity = Literal["error", "warning"]


@dataclass(frozen=True)
class Problem:
    """One problem: the file, the field inside it (a key path, ``line 3``, ``pixels``, ...), and what is wrong."""

    path: Path
    field: str
    message: str
    severity: Severity = "error"

    def __str__(self) -> str:
        tag = "" if self.severity == "error" else " (warning)"
        return f"{self.path}: {self.field}: {self.message}{tag}"


class DataFormatError(InputError, ValueError):
    """A dataset file is missing or malformed; the message names each file and field (at most ``SHOWN``)."""

    SHOWN = 10

    def __init__(self, problems: Iterable[Problem]):
        self.problems: tuple[Problem, ...] = tuple(problems)
        lines = [str(p) for p in self.problems[: self.SHOWN]]
        if len(self.problems) > self.SHOWN:
            lines.append(f"... and {len(self.problems) - self.SHOWN} more")
        super().__init__("\n".join(lines) if lines else "dataset format error")


def errors(problems: Iterable[Problem]) -> list[Problem]:
    return [p for p in problems if p.severity == "error"]


def raise_on_errors(problems: Iterable[Problem]) -> None:
    """Raise :class:`DataFormatError` with the error-severity problems, if there are any."""
    bad = errors(problems)
    if bad:
        raise DataFormatError(bad)


__all__ = ["DataFormatError", "Problem", "Severity", "errors", "raise_on_errors"]
