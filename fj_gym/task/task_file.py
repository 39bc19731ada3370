"""Task files: one TOML file (read with `tomllib`) that says which arm does which task, how it is scored
and tuned, and which draws the training and held-out sets hold. The reference table of keys and units
is docs/task-file.md; `SCHEMA` below is its one home.

`load_task(path)` returns a `Task`: a base `Scenario` (its `arm_source` the preset or URDF), the
`CostWeights`, the gain box, whether the gains are per joint, and per scenario set (`train`,
`validation`) its size, `ScenarioDistribution` and randomisation ranges. A key the file does not
give takes the `paper` preset's value (`Scenario()`, `CostWeights()`, `PID_LOW`/`PID_HIGH`,
`SET_SIZES`, `DEFAULT_DISTRIBUTION`), so a file with only ``[arm] preset = "paper"`` is the `paper`
task; fj_gym/tasks/paper.toml writes those values out.

Every problem in a file is one `ValueError` line led by the file and the key, e.g.
``task.toml: [impact] peak: unknown key; did you mean 'peak_N'?``. Units are in the key names
(``clearance_mm``, ``time_s``, ``peak_N``) except in `[arm]`, whose keys are `ArmModel` fields in
SI units (documented per key). A relative `urdf` path resolves against the task file's folder.
"""
from __future__ import annotations

import difflib
import importlib.metadata
import itertools
import os
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from ..constants import N_JOINTS, PID_HIGH, PID_LOW
from ..control.backstepping import CONTROLLER_UNITS, ControllerGains
from .arm_source import OVERRIDABLE, ArmSource
from .cache import LRUCache
from .metrics import CostWeights
from .scenario import RANDOMIZABLE, Scenario
from .scenario_sets import DEFAULT_DISTRIBUTION, SET_NAMES, SET_SIZES, ScenarioDistribution


@dataclass(frozen=True)
class Key:
    """One key of a task-file table: its kind (how it is checked), unit and meaning, and the field
    it sets (`target`: a Scenario, ArmModel, CostWeights or ScenarioDistribution field)."""

    kind: str  # number, int, bool, string, path, vector6, vector3, gains, positions, range, times, poses
    unit: str
    meaning: str
    target: str | None = None


def _arm_keys() -> dict:
    units = {"stiffness": "N·m/rad", "damping": "N·m·s/rad", "bearing_radius": "m", "young_modulus": "Pa",
             "poisson": "-", "restitution": "-", "contact_law": "", "approach_speed_floor": "m/s",
             "mu_static": "-", "mu_dynamic": "-", "v_static": "m/s", "v_dynamic": "m/s", "gear_ratio": "-",
             "rotor_inertia": "kg·m²", "motor_viscous": "N·m·s/rad", "torque_constant": "N·m/A",
             "resistance": "Ω", "inductance": "H", "voltage_limit": "V", "current_limit": "A",
             "gravity": "m/s²", "damping_ratio": "-"}
    scalars = {"approach_speed_floor", "mu_static", "mu_dynamic", "v_static", "v_dynamic", "damping_ratio"}
    keys = {
        "preset": Key("string", "", "an arm preset (`paper`); the default when `urdf` is absent"),
        "urdf": Key("path", "", "a URDF file (`fj_gym.model.from_urdf`); relative to the task file's folder, or `<distribution>:<path in it>` of an installed package"),
        "tool_link": Key("string", "", "the URDF link whose origin is the tool point (impact, payload)"),
        "locked_joints": Key("positions", "rad or m", "URDF joints fixed at a position, {name = position}"),
    }
    for name in OVERRIDABLE:
        kind = ("string" if name == "contact_law" else "vector3" if name == "gravity"
                else "number" if name in scalars else "vector6")
        keys[name] = Key(kind, units[name], "the ArmModel field (default: the paper arm's)", name)
    return keys


def _controller_keys() -> dict:
    """The ControllerGains fields (bool `adapt`, strings `pid_form` and `pid_reference`, numbers else)."""
    keys = {}
    for f in fields(ControllerGains):
        kind = "bool" if f.type in (bool, "bool") else "string" if f.type in (str, "str") else "number"
        keys[f.name] = Key(kind, CONTROLLER_UNITS[f.name], "the ControllerGains field (default: the paper arm's)",
                           f.name)
    return keys


#: table -> key -> Key; "" is the top level. docs/task-file.md is this table in prose.
SCHEMA = {
    "": {"name": Key("string", "", "the task's label (default: the file's name without .toml)")},
    "arm": _arm_keys(),
    "scenario": {
        "duration_s": Key("number", "s", "episode length T", "duration_s"),
        "control_period_s": Key("number", "s", "controller tick T_s; T is a whole number of ticks",
                                "control_period_s"),
        "clearance_mm": Key("vector6", "mm", "radial clearance per joint (one number or 6)", "clearance_mm"),
        "payload_kg": Key("number", "kg", "tool payload of the plant", "payload_kg"),
        "nominal_payload_kg": Key("number", "kg", "payload the controller's model assumes", "nominal_payload_kg"),
        "friction_scale": Key("number", "-", "multiplies the journal friction coefficients", "friction_scale"),
        "seed": Key("int", "", "seed of the episode's random draws", "seed"),
    },
    "motion": {
        "q0_rad": Key("vector6", "rad", "start pose and centre of the sinusoids", "q0"),
        "amplitudes_rad": Key("vector6", "rad", "sinusoid amplitudes A_j", "amplitudes_rad"),
        "periods_s": Key("vector6", "s", "sinusoid periods P_j", "periods_s"),
        "phases_rad": Key("vector6", "rad", "sinusoid phases φ_j", "phases_rad"),
        "ramp_s": Key("number", "s", "ramp-in window T_r, at most the impact time", "ramp_s"),
        "waypoint_times_s": Key("times", "s", "times of the waypoints, increasing, > 0", "waypoint_times_s"),
        "waypoints_rad": Key("poses", "rad", "one pose of 6 angles per waypoint time", "waypoints_rad"),
    },
    "impact": {
        "time_s": Key("number", "s", "start of the half-sine tool force pulse", "impact_time_s"),
        "duration_s": Key("number", "s", "pulse length; the pulse ends by T", "impact_duration_s"),
        "peak_N": Key("number", "N", "pulse peak (0: no impact)", "impact_peak_N"),
        "direction": Key("vector3", "-", "force direction in base coordinates (normalised)", "impact_direction"),
        "link": Key("string", "", "where the force acts: `tool` (the tool point; `[arm] tool_link` moves it)"),
    },
    "cost": {f.name: Key("number", "-", "the CostWeights field", f.name) for f in fields(CostWeights)},
    "gains": {
        "per_joint": Key("bool", "", "18 gains [Kp, Ki, Kd] per joint instead of 3 shared ones"),
        "low": Key("gains", "Kp [-], Ki [1/s], Kd [s]", "lower corner of the gain box, 3 values (or 18)"),
        "high": Key("gains", "Kp [-], Ki [1/s], Kd [s]", "upper corner of the gain box, 3 values (or 18)"),
    },
    "controller": _controller_keys(),
}
_SET_KEYS = {
    "size": Key("int", "", "number of draws of the set"),
    "impact_time_fraction": Key("number", "-", "half-width of the impact-time jitter / T", "impact_time_fraction"),
    "direction_cone_deg": Key("number", "deg", "half-angle of the impact-direction cap", "direction_cone_deg"),
    "clearance_jitter": Key("number", "-", "half-width of the per-joint clearance factor around 1",
                            "clearance_jitter"),
    "ranges": Key("table", "", "fields drawn uniformly from [lo, hi] in every draw (see [<set>.ranges])"),
}
_RANGE_UNITS = {"clearance_mm": "mm", "payload_kg": "kg", "impact_peak_N": "N", "impact_time_s": "s",
                "impact_duration_s": "s", "friction_scale": "-", "clearance_scale": "-"}
for _set_name in SET_NAMES:
    SCHEMA[_set_name] = dict(_SET_KEYS)
    SCHEMA[f"{_set_name}.ranges"] = {name: Key("range", _RANGE_UNITS[name], "[lo, hi] (clearance: numbers or 6)",
                                               name) for name in RANDOMIZABLE}
#: Scenario field -> "[table] key" in a task file (to lead a Scenario's own error with the file's key)
_FIELD_KEYS = {key.target: f"[{table}] {name}" for table in ("scenario", "motion", "impact")
               for name, key in SCHEMA[table].items() if key.target}

TASK_CACHE_SIZE = 16
_TASKS = LRUCache(TASK_CACHE_SIZE)


@dataclass(frozen=True)
class TaskSet:
    """One scenario set of a task: its size, jitter distribution and ranges ({field: (lo, hi)} or None)."""

    size: int
    distribution: ScenarioDistribution
    ranges: dict | None


@dataclass(frozen=True, eq=False)
class Task:
    """A loaded task file. gain_low, gain_high: the gain box, (3,) shared by the joints or (18,) per
    joint [Kp, Ki, Kd, ...] (read-only); sets: {"train": TaskSet, "validation": TaskSet}."""

    name: str
    path: str
    scenario: Scenario
    weights: CostWeights
    per_joint: bool
    gain_low: np.ndarray
    gain_high: np.ndarray
    sets: dict
    controller: ControllerGains = ControllerGains()

    def gain_box(self, per_joint: bool) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) of the box for 3 shared (per_joint False) or 18 per-joint gains; ValueError
        when the file gives 18 values and shared gains are asked for."""
        reps = N_JOINTS if per_joint else 1
        if self.gain_low.size == 3:
            return np.tile(self.gain_low, reps), np.tile(self.gain_high, reps)
        if not per_joint:
            raise ValueError(f"per_joint: the task file {self.path} gives an 18-value gain box; per_joint must be True")
        return self.gain_low.copy(), self.gain_high.copy()


# -------------------------------------------------------------- loading
def load_task(path) -> Task:
    """The `Task` of a TOML task file; one ValueError line led by the file and the key on bad input.

    Loaded tasks are kept (by path, modification time and size), so building many envs from one
    file reads it once.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"expected the path of a task file, got {type(path).__name__}")
    resolved = Path(path).expanduser().resolve()
    try:
        stat = resolved.stat()
    except OSError:
        raise ValueError(f"no such task file: {path}") from None
    key = (str(resolved), stat.st_mtime_ns, stat.st_size)
    try:
        return _TASKS.get_or_build(key, lambda: _read(resolved))
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def _read(path: Path) -> Task:
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as error:
        raise ValueError(f"not valid TOML: {error}") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot read it: {error}") from None
    tables = _tables(document)
    values = {table: _checked_table(table, tables.get(table, {}), path.parent) for table in SCHEMA}
    source = _arm_source(values["arm"])
    scenario = _scenario(values, source, values[""].get("name", path.stem))
    _check_arms(scenario)
    weights = _weights(values["cost"])
    per_joint, low, high = _gain_box(values["gains"])
    sets = {name: _task_set(name, values, scenario) for name in SET_NAMES}
    return Task(name=scenario.name, path=str(path), scenario=scenario, weights=weights, per_joint=per_joint,
                gain_low=low, gain_high=high, sets=sets, controller=_controller(values["controller"]))


def _suggest(name: str, valid) -> str:
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.5)
    return f"; did you mean {close[0]!r}?" if close else f"; valid: {', '.join(valid)}"


def _tables(document: dict) -> dict:
    """{table name: its raw dict} with the set ranges flattened to "train.ranges"; unknown tables refused."""
    tables = {"": {}}
    for name, value in document.items():
        if not isinstance(value, dict):
            tables[""][name] = value
            continue
        if name not in SCHEMA or not name:
            raise ValueError(f"[{name}]: unknown table{_suggest(name, [t for t in SCHEMA if t and '.' not in t])}")
        value = dict(value)
        if name in SET_NAMES and "ranges" in value:
            ranges = value.pop("ranges")
            if not isinstance(ranges, dict):
                raise ValueError(f"[{name}] ranges: expected a table of [lo, hi] pairs, got {ranges!r}")
            tables[f"{name}.ranges"] = ranges
        tables[name] = value
    return tables


def _checked_table(table: str, raw: dict, folder: Path) -> dict:
    schema = SCHEMA[table]
    out = {}
    for name, value in raw.items():
        label = f"[{table}] {name}" if table else name
        if name not in schema:
            where = f"[{table}]" if table else "the top level"
            raise ValueError(f"{label}: unknown key in {where}{_suggest(name, schema)}")
        out[name] = _checked_value(schema[name], value, label, folder)
        if table == "arm" and name != "gravity" and isinstance(out[name], (float, np.ndarray)) \
                and np.any(np.asarray(out[name]) < 0):
            raise ValueError(f"{label}: must be >= 0 [{schema[name].unit}], got {value!r}")
    return out


def _number(value, label: str, unit: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        units = f" [{unit}]" if unit and unit != "-" else ""
        raise ValueError(f"{label}: expected a number{units}, got {value!r} ({type(value).__name__})")
    if not np.isfinite(value):
        raise ValueError(f"{label}: must be finite, got {value!r}")
    return float(value)


def _numbers(value, label: str, unit: str, lengths: tuple) -> np.ndarray:
    if not isinstance(value, list):
        if 1 in lengths:
            return np.array([_number(value, label, unit)])
        raise ValueError(f"{label}: expected {' or '.join(map(str, lengths))} numbers, got {value!r}")
    if len(value) not in lengths:
        raise ValueError(f"{label}: expected {' or '.join(map(str, lengths))} numbers, got {len(value)}")
    return np.array([_number(v, label, unit) for v in value])


def _resolve_path(value: str, folder: Path, label: str) -> Path:
    """A file path: `<distribution>:<path inside it>` (e.g. an installed package's URDF, so a task file
    names it without this machine's site-packages), else relative to the task file's folder."""
    distribution, sep, inside = value.partition(":")
    if sep and len(distribution) > 1 and "/" not in distribution and "\\" not in distribution:
        try:
            return Path(importlib.metadata.distribution(distribution).locate_file(inside)).resolve()
        except importlib.metadata.PackageNotFoundError:
            raise ValueError(f"{label}: {value!r} names the installed distribution {distribution!r}, which is "
                             f"not installed (pip install {distribution})") from None
    return (folder / value).resolve()


def _checked_value(key: Key, value, label: str, folder: Path):
    """The value of one key, type-checked (not yet range-checked: the target objects do that)."""
    if key.kind == "number":
        return _number(value, label, key.unit)
    if key.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{label}: expected an integer, got {value!r} ({type(value).__name__})")
        return value
    if key.kind == "bool":
        if not isinstance(value, bool):
            raise ValueError(f"{label}: expected true or false, got {value!r}")
        return value
    if key.kind in ("string", "path"):
        if not isinstance(value, str) or not value:
            raise ValueError(f"{label}: expected a nonempty string, got {value!r}")
        if key.kind == "path":
            resolved = _resolve_path(value, folder, label)
            if not resolved.is_file():
                raise ValueError(f"{label}: no such file: {resolved} (a relative path resolves against the "
                                 f"task file's folder)")
            return str(resolved)
        return value
    if key.kind in ("vector6", "vector3", "gains"):
        lengths = {"vector6": (1, N_JOINTS), "vector3": (3,), "gains": (3, 3 * N_JOINTS)}[key.kind]
        array = _numbers(value, label, key.unit, lengths)
        return float(array[0]) if array.size == 1 else array
    if key.kind in ("times", "poses"):
        if not isinstance(value, list) or not value:
            raise ValueError(f"{label}: expected a nonempty list, got {value!r}")
        if key.kind == "times":
            return np.array([_number(v, label, key.unit) for v in value])
        return np.array([_numbers(v, label, key.unit, (N_JOINTS,)) for v in value])
    if key.kind == "positions":
        if not isinstance(value, dict):
            raise ValueError(f"{label}: expected a table {{joint name = position}}, got {value!r}")
        return {joint: _number(position, f"{label}.{joint}", key.unit) for joint, position in value.items()}
    if key.kind == "range":
        if not isinstance(value, list) or len(value) != 2:
            raise ValueError(f"{label}: expected [lo, hi], got {value!r}")
        lengths = (1, N_JOINTS) if key.target == "clearance_mm" else (1,)
        lo, hi = (_numbers(v, label, key.unit, lengths) for v in value)
        if np.any(lo > hi):
            raise ValueError(f"{label}: need lo <= hi, got {value!r}")
        if key.target == "clearance_mm" and lo.size == hi.size == N_JOINTS:
            return lo, hi
        if key.target == "clearance_mm" and N_JOINTS in (lo.size, hi.size):
            return np.broadcast_to(lo, (N_JOINTS,)).copy(), np.broadcast_to(hi, (N_JOINTS,)).copy()
        return float(lo[0]), float(hi[0])
    raise AssertionError(key.kind)


# ----------------------------------------------------------- building
def _arm_source(arm: dict) -> ArmSource:
    overrides = tuple((name, value) for name, value in arm.items() if name in OVERRIDABLE)
    preset = arm.get("preset", None if "urdf" in arm else "paper")
    if "urdf" in arm and "preset" in arm:
        raise ValueError("[arm] preset, urdf: give one of them, not both")
    try:
        return ArmSource(preset=preset, urdf=arm.get("urdf"), tool_link=arm.get("tool_link"),
                         locked_joints=tuple(arm.get("locked_joints", {}).items()), overrides=overrides)
    except ValueError as error:
        raise ValueError(f"[arm] {error}") from None


def _led_by_key(error: ValueError, default: str) -> ValueError:
    """The error led by the file's key for the field its message starts with (else by `default`)."""
    text = str(error)
    field = text.split(":", 1)[0].strip()
    if field in _FIELD_KEYS:
        return ValueError(f"{_FIELD_KEYS[field]}:{text.split(':', 1)[1]}")
    if field in OVERRIDABLE:
        return ValueError(f"[arm] {text}")
    return ValueError(f"{default}: {text}")


def _scenario(values: dict, source: ArmSource, name: str) -> Scenario:
    changes = {}
    for table in ("scenario", "motion", "impact"):
        for key, value in values[table].items():
            target = SCHEMA[table][key].target
            if target is not None:
                changes[target] = value
    sinusoid = [key for key in ("amplitudes_rad", "periods_s", "phases_rad") if key in values["motion"]]
    if sinusoid and "waypoints_rad" in values["motion"]:
        raise ValueError(f"[motion] waypoints_rad, {sinusoid[0]}: a motion is the sinusoids or waypoints, not both")
    link = values["impact"].get("link", "tool")
    if link != "tool":
        raise ValueError(f"[impact] link: only 'tool' (the tool point) is supported, got {link!r}; to strike "
                         f"another point, make it the tool with [arm] tool_link")
    try:
        return Scenario(name=name, arm_source=source, **changes)
    except ValueError as error:
        raise _led_by_key(error, "[scenario]") from None


def _check_arms(scenario: Scenario) -> None:
    """Build the plant and the nominal model: a clearance the bearings cannot hold, an unsupported
    URDF or a bad arm value fails here, led by its key (an unsupported URDF by `[arm] urdf`)."""
    label = "[arm] urdf" if scenario.arm_source.urdf is not None else "[arm] preset"
    for build in (scenario.arm, scenario.nominal_arm):
        try:
            build()
        except (ValueError, ImportError) as error:
            raise _led_by_key(ValueError(str(error)), label) from None


def _weights(cost: dict) -> CostWeights:
    try:
        return CostWeights(**cost)
    except ValueError as error:
        text = str(error).removeprefix("CostWeights.")
        raise ValueError(f"[cost] {text}") from None


def _controller(controller: dict) -> ControllerGains:
    try:
        return ControllerGains(**controller)
    except ValueError as error:
        raise ValueError(f"[controller] {str(error).removeprefix('ControllerGains.')}") from None


def _gain_box(gains: dict) -> tuple[bool, np.ndarray, np.ndarray]:
    per_joint = gains.get("per_joint", False)
    low = np.asarray(gains.get("low", PID_LOW), dtype=float)
    high = np.asarray(gains.get("high", PID_HIGH), dtype=float)
    for name, array in (("low", low), ("high", high)):
        if array.size == 3 * N_JOINTS and not per_joint:
            raise ValueError(f"[gains] {name}: 18 values need per_joint = true (or give 3 shared by the joints)")
    if low.size != high.size:
        raise ValueError("[gains] low, high: give both with 3 values or both with 18")
    if not np.all(low < high):
        bad = int(np.argmax(~(low < high)))
        raise ValueError(f"[gains] low, high: need low < high in every entry (entry {bad + 1}: "
                         f"{low[bad]:g} >= {high[bad]:g})")
    for array in (low, high):
        array.flags.writeable = False
    return per_joint, low, high


def _spans(name: str, values: dict, base: Scenario, distribution: ScenarioDistribution) -> dict:
    """{field: ((lo, hi), label)} of every field a draw of the set varies: a range of the file, or
    the distribution's jitter of the impact time and of the clearances around the base."""
    ranges = values[f"{name}.ranges"]
    spans = {field: (pair, f"[{name}.ranges] {field}") for field, pair in ranges.items()}
    if "impact_time_s" not in spans:
        offset = distribution.impact_time_fraction * base.duration_s
        spans["impact_time_s"] = ((base.impact_time_s - offset, base.impact_time_s + offset),
                                  f"[{name}] impact_time_fraction")
    if "clearance_mm" not in spans:
        jitter = distribution.clearance_jitter
        spans["clearance_mm"] = ((base.clearance_mm * (1 - jitter), base.clearance_mm * (1 + jitter)),
                                 f"[{name}] clearance_jitter")
    return spans


def _task_set(name: str, values: dict, base: Scenario) -> TaskSet:
    """The set's size, distribution and ranges, checked at every corner of what its draws vary (each
    corner a valid Scenario, the largest clearances a buildable plant), so no draw fails later."""
    table = values[name]
    size = table.get("size", SET_SIZES[name])
    if size < 1:
        raise ValueError(f"[{name}] size: must be a positive integer, got {size}")
    settings = {key: table[key] for key in ("impact_time_fraction", "direction_cone_deg", "clearance_jitter")
                if key in table}
    try:
        distribution = ScenarioDistribution(**settings) if settings else DEFAULT_DISTRIBUTION
    except ValueError as error:
        raise ValueError(f"[{name}] {str(error).removeprefix('ScenarioDistribution.')}") from None
    spans = _spans(name, values, base, distribution)
    fields_ = sorted(spans)
    for corner in itertools.product((0, 1), repeat=len(fields_)):
        changes = {field: spans[field][0][end] for field, end in zip(fields_, corner)}
        try:
            base.replace(**changes)
        except ValueError as error:
            labels = " and ".join(spans[field][1] for field in fields_ if field in str(error)) \
                or " and ".join(spans[field][1] for field in fields_)
            raise ValueError(f"{labels}: a draw at the end of its range is infeasible: {error}") from None
    widest = base.replace(clearance_mm=spans["clearance_mm"][0][1],
                          payload_kg=spans.get("payload_kg", ((base.payload_kg,) * 2, ""))[0][1])
    try:
        widest.arm()
    except ValueError as error:
        raise ValueError(f"{spans['clearance_mm'][1]}: the set's largest clearances or payload make an "
                         f"impossible plant: {error}") from None
    ranges = values[f"{name}.ranges"] or None
    return TaskSet(size=size, distribution=distribution, ranges=ranges)
