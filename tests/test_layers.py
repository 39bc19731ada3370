"""No module imports a higher layer.

The import statements of every module in fj_gym, optimizers and baselines are
read with ast (imports inside functions count: a lazy import is still a
dependency) and each imported module of these packages must sit in the same
layer as the importer or a lower one. The layer order is LAYERS, written here
once; the README's layout section describes the same order.

At run time any fj_gym submodule also runs fj_gym/__init__.py, which registers
the env with gymnasium: `import fj_gym.model` imports gymnasium itself (not the
env's modules). gymnasium 1.x has no lazy plugin registration, and
`import fj_gym; gym.make(...)` must work, so this stays.
"""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fj_gym", "optimizers", "baselines")

# Lowest first. A module may import its own layer and the layers before it.
LAYERS = [
    ("tuners", ["optimizers"]),  # ask/tell tuners, independent of fj_gym
    ("baselines", ["baselines"]),  # tuners from other libraries, registered through optimizers
    ("constants", ["fj_gym.constants"]),
    ("model", ["fj_gym.model"]),
    ("integrators", ["fj_gym.integrators"]),
    ("dynamics", ["fj_gym.dynamics"]),
    # paper_arm's default damping comes from the rigid mass matrix at the home pose.
    ("presets", ["fj_gym.presets"]),
    ("control", ["fj_gym.control"]),  # the control law
    ("sim", ["fj_gym.sim"]),  # open loop and the compiled closed loop
    ("task", ["fj_gym.task"]),  # scenarios, scenario sets, episodes, metrics and cost, reference points
    ("analysis", ["fj_gym.analysis", "fj_gym.reference"]),  # modal, robustness, PID scales; Radau
    ("envs", ["fj_gym.envs"]),
    # The fj_gym package itself registers the env and exposes TuningProblem.
    ("tuning", ["fj_gym.tuning", "fj_gym"]),
    ("cli", ["fj_gym.cli", "fj_gym.bench"]),
    # RL trains on the env and scores like the bench: above everything it uses.
    ("rl", ["baselines.rl"]),
]
# Packages split into several layers: their bare name matches only itself.
SPLIT_PACKAGES = {"fj_gym"}


def layer_of(module: str) -> int | None:
    best, best_length = None, -1
    for index, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            exact_only = prefix in SPLIT_PACKAGES
            if module == prefix or (not exact_only and module.startswith(prefix + ".")):
                if len(prefix) > best_length:
                    best, best_length = index, len(prefix)
    return best


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(path: Path) -> set[str]:
    """Modules of PACKAGES that `path` imports, resolved to absolute dotted names."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            found.add(target)
            # `from pkg import sub` may name a submodule
            for alias in node.names:
                candidate = f"{target}.{alias.name}"
                if (ROOT / Path(*candidate.split("."))).with_suffix(".py").exists() or \
                        (ROOT / Path(*candidate.split(".")) / "__init__.py").exists():
                    found.add(candidate)
    return {module for module in found if module.split(".")[0] in PACKAGES}


SOURCES = sorted(path for package in PACKAGES for path in (ROOT / package).rglob("*.py"))


def test_every_module_has_a_layer():
    missing = [module_name(path) for path in SOURCES if layer_of(module_name(path)) is None]
    assert not missing, f"add these modules to LAYERS in {Path(__file__).name}: {missing}"


def upward_imports() -> set[tuple[str, str]]:
    upward = set()
    for path in SOURCES:
        importer = module_name(path)
        for imported in imported_modules(path):
            if layer_of(imported) is not None and layer_of(imported) > layer_of(importer):
                upward.add((importer, imported))
    return upward


def test_no_module_imports_a_higher_layer():
    names = [name for name, _ in LAYERS]
    found = sorted(upward_imports())
    assert not found, "upward imports (layer order: " + " < ".join(names) + "):\n" + "\n".join(
        f"  {importer} ({names[layer_of(importer)]}) imports {imported} ({names[layer_of(imported)]})"
        for importer, imported in found)


@pytest.mark.parametrize("source, expected", [
    ("from ..dynamics.rigid import rigid_mass_matrix", "fj_gym.dynamics.rigid"),
    ("from . import kinematics", "fj_gym.model.kinematics"),
    ("import fj_gym.task.episode", "fj_gym.task.episode"),
])
def test_imports_are_resolved(tmp_path, monkeypatch, source, expected):
    """The walker resolves relative imports as Python does (from fj_gym/model/x.py)."""
    path = ROOT / "fj_gym" / "model" / "x.py"
    monkeypatch.setattr(Path, "read_text", lambda self, *a, **k: f"def f():\n    {source}\n")
    assert expected in imported_modules(path)


def test_layer_lookup():
    assert layer_of("fj_gym.dynamics.rigid") > layer_of("fj_gym.model.arm")
    assert layer_of("fj_gym.presets") > layer_of("fj_gym.dynamics.rigid")
    assert layer_of("fj_gym.tuning.ziegler_nichols") > layer_of("fj_gym.task.episode")
    assert layer_of("fj_gym") == layer_of("fj_gym.tuning.problem")
    assert layer_of("fj_gym.new_module") is None, "a new root module must be given a layer"
    assert layer_of("baselines.pso") > layer_of("optimizers.registry")
    assert layer_of("baselines.rl.train") > layer_of("fj_gym.bench.runner") > layer_of("baselines.pso")


def test_importing_the_model_loads_no_dynamics():
    code = "import sys, fj_gym.model; print(sorted(m for m in sys.modules if m.startswith('fj_gym.dynamics')))"
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "[]"
