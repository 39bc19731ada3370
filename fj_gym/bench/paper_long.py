"""The paper's procedure at a budget (`fj-bench paper --afsa-budget N`): the paper-settings fish swarm
in both controller forms, and one modern tuner (CMA-ES) at the same budget for scale; resumable.

Each run (tuner × form) asks and tells on `fj_gym.TuningProblem` and appends every newly simulated
batch to its evaluation log, `<out>/long/<tuner>-<form>.jsonl` (a header line with the run's
settings, then one `{"x": [[Kp, Ki, Kd], ...], "cost": [...]}` line per batch, flushed at once). A
killed run resumes by replaying: the tuner is rebuilt with the same seed and asks the same points,
which are answered from the log until it runs out, so a rerun continues where the kill stopped
and ends on the same bits as an unbroken run (tuners are deterministic for a seed). A log whose
header does not match the run's settings is refused (ValueError naming the file), never mixed in.

Every asked point is charged against the budget, answered from the log or simulated. The incumbent
(lowest in-sample J) is then validated on the held-out set (`TuningProblem.validate`, never
charged), beside the paper's gains (10, 23, 25).
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ..constants import PAPER_GAINS

#: The tuners of the long runs: the paper's fish swarm and one modern tuner for scale.
LONG_TUNERS = ("afsa", "cmaes")
#: The objective of a candidate: "single" (the paper's procedure: one episode of the base
#: scenario, `scenario_set=None`) or "train" (the mean over the 8 fixed training draws).
OBJECTIVES = ("single", "train")
LOG_FOLDER = "long"
#: The header's commit: recorded (a resume on another commit is reported in the results), not compared.
COMMIT_KEY = "commit"
#: Prey tries per behaviour. The paper does not give it; the MATLAB reference's 100 makes one generation cost
#: up to ~10,000 evaluations (1,000 did not finish generation 1 here), so a few generations need fewer tries.
DEFAULT_AFSA_TRIES = 3


def _header(tuner, form, scenario_name, budget, seed, objective, settings) -> dict:
    from .paper_heldout import FORMS

    pid_form, pid_reference = FORMS[form]
    return {"tuner": tuner, "form": form, "pid_form": pid_form, "pid_reference": pid_reference,
            "scenario": scenario_name, "budget": int(budget), "seed": int(seed), "objective": objective,
            "settings": settings}


def log_commit(path: Path):
    """The commit in an evaluation log's header (None if absent or unreadable)."""
    try:
        return json.loads(Path(path).read_text().splitlines()[0]).get(COMMIT_KEY)
    except (OSError, IndexError, json.JSONDecodeError, AttributeError):
        return None


def read_log(path: Path, header: dict) -> dict[tuple, float]:
    """{gains tuple: cost} of an evaluation log written under `header` (empty if the file is
    absent; ValueError naming the file if its header differs, but for the commit, or a line is not
    JSON). A last line cut short by a kill is dropped."""
    path = Path(path)
    if not path.is_file():
        return {}
    lines = path.read_text().splitlines()
    if not lines:
        return {}
    try:
        found = json.loads(lines[0])
    except json.JSONDecodeError:
        raise ValueError(f"{path}: the first line is not the run's JSON header") from None
    changed = sorted(k for k in (set(found) | set(header)) - {COMMIT_KEY} if found.get(k) != header.get(k))
    if changed:
        raise ValueError(f"{path}: written by another run ({', '.join(changed)} differ); "
                         "move it away or pass the same options")
    cache = {}
    for number, line in enumerate(lines[1:], start=2):
        try:
            batch = json.loads(line)
        except json.JSONDecodeError:
            if number == len(lines):
                break  # the batch a kill cut short is simulated again
            raise ValueError(f"{path}: line {number} is not JSON") from None
        for x, cost in zip(batch["x"], batch["cost"]):
            cache[tuple(float(v) for v in x)] = float(cost)
    return cache


def _problem(form, scenario_name, budget, seed, objective, validation_size):
    import fj_gym

    from .paper_heldout import FORMS

    pid_form, pid_reference = FORMS[form]
    env = {"scenario": scenario_name, "pid_form": pid_form, "pid_reference": pid_reference}
    return fj_gym.TuningProblem(env, budget=budget, seed=seed, validation_size=validation_size,
                                scenario_set=None if objective == "single" else "train")


def long_run(out: Path, tuner_name: str, form: str, scenario_name: str, budget: int, seed: int = 0,
             objective: str = "single", validation_size: int | None = None, settings: dict | None = None,
             log=print) -> dict:
    """One resumable run of `tuner_name` in controller `form` (a key of `paper_heldout.FORMS`).

    Returns {"tuner", "form", "history": [{generation, evaluations, best_cost}], "best_gains",
    "best_cost", "validated": (mean, se), "paper_validated": (mean, se), "paper_gains_cost",
    "zero_gains_cost", "budget", "evaluations", "simulated", "replayed", "wall_s", "log", "commit",
    "log_commit"} (the commit now and the one the log was started on); wall_s is
    this call's search (a resumed run's replay is fast), without the validation.
    """
    from optimizers import make

    if tuner_name not in LONG_TUNERS:
        raise ValueError(f"tuner_name: expected one of {LONG_TUNERS}, got {tuner_name!r}")
    if objective not in OBJECTIVES:
        raise ValueError(f"objective: expected one of {OBJECTIVES}, got {objective!r}")
    settings = dict(settings or {})
    path = Path(out) / LOG_FOLDER / f"{tuner_name}-{form}.jsonl"
    path.parent.mkdir(parents=True, exist_ok=True)
    from .runner import provenance

    header = _header(tuner_name, form, scenario_name, budget, seed, objective, settings)
    cache = read_log(path, header)
    commit = provenance().git_commit
    if not cache:
        path.write_text(json.dumps({**header, COMMIT_KEY: commit}) + "\n")
    started_on = log_commit(path)
    log(f"fj-bench paper: {tuner_name} ({form} form), {budget} evaluations, {len(cache)} in {path} ...")
    problem = _problem(form, scenario_name, budget, seed, objective, validation_size)
    tuner = make(tuner_name, bounds=problem.bounds, seed=seed, budget=budget, **settings)
    started = time.perf_counter()
    history, best_cost, best_gains, charged, simulated, tells = [], math.inf, None, 0, 0, 0
    try:
        with open(path, "a") as handle:
            while not tuner.stop() and charged < budget:
                batch = np.asarray(tuner.ask(), dtype=float)
                if batch.shape[0] == 0:
                    break
                generation = int(getattr(tuner, "generation", tells))  # the batch's own: tell() may start the next
                batch = batch[:budget - charged]  # every point is charged once; never overspend
                keys = [tuple(float(v) for v in row) for row in batch]
                new = [row for row, key in enumerate(keys) if key not in cache and key not in keys[:row]]
                if new:
                    costs, _ = problem.evaluate(batch[new])
                    for row, cost in zip(new, costs):
                        cache[keys[row]] = float(cost)
                    handle.write(json.dumps({"x": batch[new].tolist(), "cost": [float(c) for c in costs]}) + "\n")
                    handle.flush()
                    simulated += len(new)
                costs = np.array([cache[key] for key in keys])
                tuner.tell(batch, costs)
                tells, charged = tells + 1, charged + len(batch)
                row = int(np.argmin(costs))
                if costs[row] < best_cost:
                    best_cost, best_gains = float(costs[row]), batch[row].copy()
                history.append({"generation": generation, "evaluations": charged, "best_cost": best_cost})
    finally:
        tuner.close()
    wall = time.perf_counter() - started
    log(f"fj-bench paper: {tuner_name} ({form}) done: {charged} evaluations, {simulated} simulated, "
        f"{wall:.0f} s; validating ...")
    reference = _problem(form, scenario_name, 2, seed, "single", validation_size)
    held_out = problem.validate(np.vstack([best_gains, PAPER_GAINS]))
    single, _ = reference.evaluate(np.array([PAPER_GAINS, np.zeros(3)], dtype=float))
    reference.close()
    problem.close()
    return {"tuner": tuner_name, "form": form, "objective": objective, "history": history,
            "best_gains": [float(g) for g in best_gains], "best_cost": best_cost,
            "validated": (float(held_out.mean[0]), float(held_out.se[0])),
            "paper_validated": (float(held_out.mean[1]), float(held_out.se[1])),
            "validation_draws": int(held_out.costs.shape[1]),
            "paper_gains_cost": float(single[0]), "zero_gains_cost": float(single[1]), "budget": int(budget),
            "evaluations": charged, "simulated": simulated, "replayed": charged - simulated, "wall_s": wall,
            "try_number": settings.get("try_number"), "log": str(path), "commit": commit,
            "log_commit": started_on}
