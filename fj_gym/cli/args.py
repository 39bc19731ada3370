"""Argument handling shared by the command-line tools (`fj-sim`, `fj-perf`).

Every CLI answers a bad argument the same way: one line on stderr,
``<prog>: error: <message naming the option>``, and exit status 2, never a
traceback. Output paths are checked (and their folder created) before
anything runs, so a typo in a path does not cost a whole simulation.

Exit statuses: 0 success, 2 a bad argument or configuration (usage error),
1 an unexpected failure (a bug: the traceback is kept).
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

#: exit status of a usage or configuration error (argparse's convention)
USAGE_ERROR = 2


class OneLineArgumentParser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit status 2 (no usage dump)."""

    def error(self, message: str):
        single_line = " ".join(str(message).split())
        self.exit(USAGE_ERROR, f"{self.prog}: error: {single_line}\n")


def output_path(parser: argparse.ArgumentParser, option: str, path: str, suffixes=None) -> Path:
    """`path` as a Path whose folder exists (created if missing) and is writable; a usage error otherwise.

    option: the option's name for the message (e.g. "--plot"); suffixes: allowed file endings
    (lower case, with the dot), or None for any.
    """
    target = Path(path)
    if not str(path).strip():
        parser.error(f"{option}: expected a file path, got an empty string")
    if target.is_dir():
        parser.error(f"{option}: {path} is a folder; give a file path")
    if suffixes is not None and target.suffix.lower() not in suffixes:
        parser.error(f"{option}: {path} must end in one of {', '.join(sorted(suffixes))}")
    folder = target.parent
    existing = next((part for part in (folder, *folder.parents) if part.exists()), None)
    if existing is not None and not existing.is_dir():
        parser.error(f"{option}: {existing} is a file, not a folder, so {path} cannot be written")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        parser.error(f"{option}: cannot create the folder {folder} for {path}: {error.strerror or error}")
    if not folder.is_dir():
        parser.error(f"{option}: {folder} is not a folder, so {path} cannot be written")
    if not os.access(folder, os.W_OK) or (target.exists() and not os.access(target, os.W_OK)):
        parser.error(f"{option}: {path} is not writable")
    return target


def finite_positive(parser: argparse.ArgumentParser, option: str, value: float) -> float:
    """`value` if it is a finite number > 0; a usage error naming `option` otherwise."""
    if not (value == value and 0 < value < float("inf")):
        parser.error(f"{option}: must be a finite number > 0, got {value!r}")
    return value


__all__ = ["OneLineArgumentParser", "USAGE_ERROR", "finite_positive", "output_path"]
