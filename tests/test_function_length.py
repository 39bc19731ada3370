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
             for name, lines in long_without_reason(path.read_text())]
    assert not found, f"over {MAX_LINES} lines without a 'Long:' reason in the docstring:\n" + "\n".join(found)


@pytest.mark.parametrize("docstring, flagged", [("One tick.", True), ("One tick.\\n\\nLong: the loop.", False)])
def test_a_long_function_is_found(docstring, flagged):
    body = "\n".join(f"    x{k} = {k}" for k in range(MAX_LINES))
    source = f'def f():\n    """{docstring}"""\n{body}\n'
    assert bool(long_without_reason(source)) is flagged
