"""No module imports a higher layer, and no modules import each other.

The import statements of every module in fj_gym, optimizers, baselines and
scripts/ are read with ast (imports inside functions count: a lazy import is
still a dependency) and each imported module of these packages must sit in the
same layer as the importer or a lower one. A module loaded by name counts as
imported: a literal `importlib.import_module("...")` or `__import__("...")`, a
gymnasium `entry_point="module:Class"`, and the `vec_env_wrapper` classes that
baselines/rl/hyperparams/*.yml name for `baselines.rl.train`. A name computed at
run time is allowed only in the loaders of COMPUTED_LOADERS, each with its
reason; the one upward load, the `optimizers.tuners` entry points that
`optimizers.registry` imports, is the plugin registration itself (the tuners
sit above the registry they register in) and is checked on its own. scripts/
is the top layer: a script may import any package, nothing imports a script.
The layer order is LAYERS, written here once; docs/layout.md
describes the same order. The import graph has no cycle.

At run time any fj_gym submodule also runs fj_gym/__init__.py, which registers
the env with gymnasium: `import fj_gym.model` imports gymnasium itself (not the
env's modules). gymnasium 1.x has no lazy plugin registration, and
`import fj_gym; gym.make(...)` must work, so this stays.
"""
from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("fj_gym", "optimizers", "baselines", "scripts")
#: files that name project modules for a module to load: (loader, glob under ROOT)
NAMING_FILES = (("baselines.rl.train", "baselines/rl/hyperparams/*.yml"),)
#: modules that call import_module with a name computed at run time, and what the names are
COMPUTED_LOADERS = {
    "optimizers.registry": "the optimizers.tuners entry points and the bench plugins' tuner modules",
    "baselines.optional": "the third-party libraries a baseline tuner needs (pycma, optuna)",
    "baselines.rl.train": "the vec_env_wrapper classes of the hyperparameter files (NAMING_FILES)",
}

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
    ("analysis", ["fj_gym.analysis", "fj_gym.radau"]),  # modal, robustness, PID scales; the Radau solution
    ("envs", ["fj_gym.envs"]),
    # The fj_gym package itself registers the env and exposes TuningProblem.
    ("tuning", ["fj_gym.tuning", "fj_gym"]),
    ("cli", ["fj_gym.cli", "fj_gym.bench"]),
    # RL trains on the env and scores like the bench: above everything it uses.
    ("rl", ["baselines.rl"]),
    # The studies: they may use every package; nothing imports them.
    ("scripts", ["scripts"]),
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


def is_module(name: str) -> bool:
    """Whether the dotted `name` is a module or package of this checkout."""
    path = ROOT / Path(*name.split("."))
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def _call_name(node: ast.Call) -> str | None:
    func = node.func
    return func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else None


def _literal_string(node) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def loaded_by_name(tree: ast.AST) -> tuple[set[str], bool]:
    """Modules `tree` loads by a literal name, and whether it also loads one by a computed name."""
    found, computed = set(), False
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        if _call_name(node) in ("import_module", "__import__") and node.args:
            name = _literal_string(node.args[0])
            if name is None:
                computed = True
            else:
                found.add(name)
        for keyword in node.keywords:
            value = _literal_string(keyword.value)
            if keyword.arg in ("entry_point", "vector_entry_point") and value:
                found.add(value.partition(":")[0])
    return found, computed


def named_in_files(importer: str) -> set[str]:
    """Project modules that the NAMING_FILES of `importer` name (a dotted class name's module)."""
    found = set()
    for loader, pattern in NAMING_FILES:
        if loader != importer:
            continue
        for path in ROOT.glob(pattern):
            for dotted in re.findall(rf"\b(?:{'|'.join(PACKAGES)})(?:\.\w+)+", path.read_text()):
                module = dotted
                while module and not is_module(module):
                    module = module.rpartition(".")[0]
                found.add(module or dotted)
    return found


def imported_modules(path: Path) -> set[str]:
    """Modules of PACKAGES that `path` imports or loads by name, resolved to absolute dotted names.

    `from pkg import sub` depends on the submodule; on `pkg` itself only where it also takes a name
    that is not a submodule (the package is loaded before any of its submodules anyway)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), filename=str(path))
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            submodules = {f"{target}.{alias.name}" for alias in node.names if is_module(f"{target}.{alias.name}")}
            found.update(submodules)
            if len(submodules) < len(node.names):
                found.add(target)
    found |= loaded_by_name(tree)[0] | named_in_files(name)
    return {module for module in found if module.split(".")[0] in PACKAGES}


SOURCES = sorted(path for package in PACKAGES for path in (ROOT / package).rglob("*.py"))
MODULES = {module_name(path): path for path in SOURCES}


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


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports or loads by name (modules of this checkout only)."""
    return {importer: {m for m in imported_modules(path) if m in MODULES and m != importer}
            for importer, path in MODULES.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on_stack, stack, found, counter = {}, {}, set(), [], [], 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_no_import_cycle():
    found = cycles(import_graph())
    assert not found, "modules that import each other (directly or round a loop), loads by name included:\n" + \
        "\n".join("  " + ", ".join(component) for component in found)


def test_a_cycle_is_found():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("source, expected", [
    ('import importlib\ndef f():\n    importlib.import_module("fj_gym.bench.plans")', "fj_gym.bench.plans"),
    ('gym.register(id="x", entry_point="fj_gym.envs.vector:FlexJointClearanceVectorEnv")', "fj_gym.envs.vector"),
])
def test_loads_by_name_are_followed(source, expected):
    assert expected in loaded_by_name(ast.parse(source))[0]


def test_only_the_known_loaders_compute_module_names():
    computing = {module for module, path in MODULES.items() if loaded_by_name(ast.parse(path.read_text()))[1]}
    assert computing <= set(COMPUTED_LOADERS), (
        f"{sorted(computing - set(COMPUTED_LOADERS))} import a module by a computed name: load it by a literal "
        "name, register it as an entry point, or add the loader and its reason to COMPUTED_LOADERS")


def test_the_hyperparameter_files_name_modules_that_exist():
    named = named_in_files("baselines.rl.train")
    assert named and all(is_module(module) for module in named), named


def entry_point_modules() -> list[str]:
    tomllib = pytest.importorskip("tomllib")
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return list(config["project"]["entry-points"]["optimizers.tuners"].values())


def test_entry_points_are_the_registrys_plugins():
    """The registry's one upward load: each tuner module it imports by entry point exists, sits above
    the registry, and the registry imports none of them by name or statement."""
    registry = "optimizers.registry"
    modules = entry_point_modules()
    assert modules and all(module in MODULES for module in modules), modules
    assert all(layer_of(module) >= layer_of(registry) for module in modules)
    assert not set(modules) & imported_modules(MODULES[registry])


def test_scripts_are_the_top_layer():
    """A script imports only modules that exist (a renamed module fails here, not when the study
    next runs), and no module, script or package, imports a script."""
    missing, importing = [], []
    for importer, path in MODULES.items():
        for imported in imported_modules(path):
            if imported.startswith("scripts"):
                importing.append(f"{importer} imports {imported}")
            elif importer.startswith("scripts.") and not is_module(imported):
                missing.append(f"{importer} imports {imported}")
    assert not missing, "scripts import modules that do not exist:\n" + "\n".join(missing)
    assert not importing, "scripts are imported by nothing:\n" + "\n".join(importing)
    assert layer_of("scripts.problem_study") == len(LAYERS) - 1
