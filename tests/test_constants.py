"""One definition each of the joint count, the gain box, the paper's gains and the clearance sweep.

`fj_gym/constants.py` is their home; every other module imports them. The
packages and scripts/ are read with ast, and a second definition is any of:
an assignment to one of the shared names (or to a retired alias of one), an
assignment of the literal 6 to a name about joints, or a literal tuple or list
with the numbers of the box, the paper's gains or the sweep.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

from fj_gym import constants

ROOT = Path(__file__).resolve().parents[1]
HOME = ROOT / "fj_gym" / "constants.py"
SEARCHED = ("fj_gym", "optimizers", "baselines", "scripts")

#: names defined only in constants.py, and the aliases they replaced (GAIN_LOW/HIGH in the env,
#: PID_BOUNDS(_18) in the task's reference points, BOX_EDGE in the PID scales)
SHARED_NAMES = {"N_JOINTS", "PID_LOW", "PID_HIGH", "PID_BOUNDS", "PAPER_GAINS", "SWEEP_CLEARANCES_MM",
                "GAIN_LOW", "GAIN_HIGH", "BOX_EDGE", "PID_BOUNDS_18"}
#: the numbers that give a literal away (the sweep without its 0 is the paper's Fig 3 set)
SHARED_VALUES = {
    "the box's lower edges": tuple(constants.PID_LOW.tolist()),
    "the box's upper edges": tuple(constants.PID_HIGH.tolist()),
    "the paper's gains": tuple(constants.PAPER_GAINS),
    "the clearance sweep": tuple(constants.SWEEP_CLEARANCES_MM),
    "the clearance sweep without 0": tuple(c for c in constants.SWEEP_CLEARANCES_MM if c > 0),
}


def _number(node):
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        return float(node.value)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        value = _number(node.operand)
        return None if value is None else -value
    return None


def _literal(node) -> tuple | None:
    """The numbers of a tuple or list literal whose elements are all numbers, else None."""
    if not isinstance(node, (ast.Tuple, ast.List)) or not node.elts:
        return None
    values = [_number(element) for element in node.elts]
    return None if None in values else tuple(values)


def _targets(node) -> list[str]:
    if isinstance(node, ast.Assign):
        found = node.targets
    elif isinstance(node, (ast.AnnAssign, ast.AugAssign)):
        found = [node.target]
    else:
        return []
    names = []
    for target in found:
        for sub in ast.walk(target):
            if isinstance(sub, ast.Name):
                names.append(sub.id)
            elif isinstance(sub, ast.Attribute):
                names.append(sub.attr)
    return names


def definitions(source: str) -> list[tuple[int, str]]:
    """(line, what) of each second definition in ``source``."""
    found = []
    for node in ast.walk(ast.parse(source)):
        for name in _targets(node):
            if name in SHARED_NAMES:
                found.append((node.lineno, f"assigns {name}"))
            elif "joint" in name.lower() and _number(getattr(node, "value", None)) == constants.N_JOINTS:
                found.append((node.lineno, f"assigns the joint count to {name}"))
        values = _literal(node)
        if values is not None:
            for what, shared in SHARED_VALUES.items():
                if values == shared:
                    found.append((node.lineno, f"writes {what} {values} as a literal"))
    return found


SOURCES = sorted(path for folder in SEARCHED for path in (ROOT / folder).rglob("*.py") if path != HOME)


def test_constants_are_defined_once():
    found = [f"{path.relative_to(ROOT)}:{line}: {what}" for path in SOURCES
             for line, what in definitions(path.read_text())]
    assert not found, "import these from fj_gym/constants.py instead:\n" + "\n".join(found)


@pytest.mark.parametrize("source", [
    "N_JOINTS = 6",
    "n_joints: int = 6",
    "GAIN_LOW = np.array([-20.0, -30.0, -30.0])",
    "BOX_EDGE = (20.0, 30.0, 30.0)",
    "def f():\n    return run(gains=(10, 23, 25))",
    "for c in (0.0, 0.1, 0.25, 0.5):\n    pass",
    "CLEARANCES = (0.1, 0.25, 0.5)",
    "self.gain_low = np.tile([-20, -30, -30], 6)",
])
def test_a_second_definition_is_found(source):
    assert definitions(source)


@pytest.mark.parametrize("source", [
    "from fj_gym.constants import N_JOINTS, PAPER_GAINS",
    "GAINS = (10.0, 23.0, 26.0)",
    "shape = (6, 3)",
])
def test_other_code_is_not_flagged(source):
    assert not definitions(source)
