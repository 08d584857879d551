"""Argument helpers shared by the sub-commands (no heavy imports here)."""

from __future__ import annotations

import argparse
import re


def grid(text: str) -> tuple[int, int]:
    """Parse ``NUxNV`` (e.g. ``41x41``) into two ints >= 3."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"grid must look like 41x41 (NU x NV), got {text!r}")
    nu, nv = int(m.group(1)), int(m.group(2))
    if nu < 3 or nv < 4:
        raise argparse.ArgumentTypeError(f"grid needs NU >= 3 and NV >= 4, got {text!r}")
    return nu, nv


class Choice:
    """argparse type that names every valid value in its error."""

    def __init__(self, what, valid, plural=None):
        self.what, self.valid, self.plural = what, valid, plural or what + "s"

    def __call__(self, text):
        if text not in self.valid:
            raise argparse.ArgumentTypeError(f"unknown {self.what} {text!r}; valid {self.plural}: {', '.join(self.valid)}")
        return text


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive finite number, got {text!r}")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return value


def add_force(p: argparse.ArgumentParser) -> None:
    p.add_argument("--force", action="store_true", help="overwrite existing outputs")


def precheck(path, force: bool, suffixes, what: str) -> None:
    """Refuse a side output (picture, plot, preview) before any work is done.

    Checks the extension against ``suffixes`` and, without ``force``, that the file
    does not exist yet — so a bad ``--filmstrip x.jpg`` never leaves the main output
    written and the picture missing.
    """
    if not path:
        return
    from pathlib import Path

    from ..errors import PdeanimError

    p = Path(path)
    if p.suffix.lower() not in suffixes:
        raise PdeanimError(f"{what} {path}: use one of {', '.join(suffixes)}")
    if p.exists() and not force:
        raise PdeanimError(f"{path}: already exists; pass --force to overwrite it")
