"""No function over MAX_LINES lines without the reason in its docstring.

A long function says why it stays one piece in a docstring paragraph that
starts with "Long:". The packages and scripts/ are read with ast.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SEARCHED = ("fj_gym", "optimizers", "baselines", "scripts")
MAX_LINES = 100
#: long functions in files another branch owns (the simulator's), to be given their reason there
NOT_YET = {("fj_gym/dynamics/clearance_rnea.py", "clearance_rnea_into"),
           ("fj_gym/dynamics/journal.py", "simulate_impact"),
           ("fj_gym/integrators/genalpha.py", "genalpha_step")}


def long_without_reason(source: str) -> list[tuple[str, int]]:
    """(name, lines) of each function in `source` over MAX_LINES lines whose docstring gives no reason."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            lines = node.end_lineno - node.lineno + 1
            if lines > MAX_LINES and "Long:" not in (ast.get_docstring(node) or ""):
                found.append((node.name, lines))
    return found


def test_long_functions_say_why():
    found = [f"{path.relative_to(ROOT)}: {name} ({lines} lines)"
             for folder in SEARCHED for path in sorted((ROOT / folder).rglob("*.py"))
             for name, lines in long_without_reason(path.read_text())
             if (path.relative_to(ROOT).as_posix(), name) not in NOT_YET]
    assert not found, f"over {MAX_LINES} lines without a 'Long:' reason in the docstring:\n" + "\n".join(found)


@pytest.mark.parametrize("docstring, flagged", [("One tick.", True), ("One tick.\\n\\nLong: the loop.", False)])
def test_a_long_function_is_found(docstring, flagged):
    body = "\n".join(f"    x{k} = {k}" for k in range(MAX_LINES))
    source = f'def f():\n    """{docstring}"""\n{body}\n'
    assert bool(long_without_reason(source)) is flagged
