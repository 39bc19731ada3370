"""`runs.jsonl`: one flat JSON line per finished cell, appended atomically.

Rules
-----
* A row is appended with one ``write`` of the whole line on an ``O_APPEND``
  descriptor, then flushed to disk (``fsync``) before the cell counts as done;
  only the parent process writes, so lines never interleave.
* A kill can leave at most the last line torn (no final newline). Reading
  ignores it; `RunStore.repair` cuts it off before new rows are appended,
  and its cell is redone.
* A cell key is (tuner, scenario, seed, budget). Reading keeps the first row
  of each key, so the file never yields duplicates even if one slipped in.
"""
from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path

import numpy as np

RUNS_FILE = "runs.jsonl"
#: the `fj-bench run` command lines that wrote a folder's rows, one per line (`record_command`)
COMMANDS_FILE = "commands.txt"
KEY_FIELDS = ("tuner", "scenario", "seed", "budget")


def measures_the_machine(field: str) -> bool:
    """Whether a row field measures the machine (wall and CPU seconds) rather than the cell.

    A cell is a pure function of its key and settings: two runs of it give the same row
    apart from these fields.
    """
    return "wall" in field or field == "cpu_s"


def cell_key(row: dict) -> tuple:
    """The identity of a cell in a row or a cell dict: (tuner, scenario, seed, budget)."""
    return tuple(row[name] for name in KEY_FIELDS)


def to_jsonable(value):
    """Numpy arrays and scalars as lists and floats; non-finite floats as None (strict JSON)."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else None
    return value


def read_runs(path) -> list[dict]:
    """Rows of a runs.jsonl, first of each cell key; a torn or malformed line is skipped."""
    path = Path(path)
    if not path.exists():
        return []
    rows, seen = [], set()
    data = path.read_bytes()
    lines = data.split(b"\n")
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
            key = cell_key(row)
        except (ValueError, KeyError, TypeError):
            if number < len(lines):  # a complete but bad line is worth a word; the torn tail is expected
                warnings.warn(f"{path}:{number}: unreadable line skipped", stacklevel=2)
            continue
        if key not in seen:
            seen.add(key)
            rows.append(row)
    return rows


class RunStore:
    """Appends rows to ``DIR/runs.jsonl`` and knows which cells are finished."""

    def __init__(self, directory):
        self.directory = Path(directory)
        self.path = self.directory / RUNS_FILE

    def repair(self) -> None:
        """Cut a torn last line (a kill mid-write) so the next append starts on a fresh line."""
        if not self.path.exists():
            return
        data = self.path.read_bytes()
        if not data or data.endswith(b"\n"):
            return
        with open(self.path, "r+b") as handle:
            handle.truncate(data.rfind(b"\n") + 1)
            handle.flush()
            os.fsync(handle.fileno())

    def finished_keys(self) -> set:
        return {cell_key(row) for row in read_runs(self.path)}

    def append(self, row: dict) -> None:
        """Write one row as one line, flushed and fsynced before returning."""
        line = (json.dumps(to_jsonable(row), sort_keys=True, allow_nan=False) + "\n").encode()
        descriptor = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            written = os.write(descriptor, line)
            while written < len(line):  # a short write is rare on files, but not forbidden
                written += os.write(descriptor, line[written:])
            os.fsync(descriptor)
        finally:
            os.close(descriptor)


def record_command(folder, command: str) -> None:
    """Add ``command`` (the `fj-bench run` line that writes rows into ``folder``) to its COMMANDS_FILE,
    once: a folder filled by several invocations names each of them."""
    path = Path(folder) / COMMANDS_FILE
    known = path.read_text().splitlines() if path.exists() else []
    if command not in known:
        with open(path, "a") as handle:
            handle.write(command + "\n")


def recorded_commands(folder) -> list:
    """The command lines of ``folder``'s COMMANDS_FILE ([] without one)."""
    path = Path(folder) / COMMANDS_FILE
    return [line for line in path.read_text().splitlines() if line.strip()] if path.exists() else []
