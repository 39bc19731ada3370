"""RL study (issue 17): amortized tuner and gain scheduler against the best constant gains.

Writes `results/rl.md` and `results/rl_learning_curves.png` (with `--out results`, the default):

1. **Amortized tuner**: `--seeds` PPO policies (tuning mode) trained over clearance (0–0.5 mm
   per joint) and payload (0–5 kg), a fixed sample of `--amortized-draws` training-set draws
   of those ranges (their no-PID baselines simulated once, not at every reset), each scored on the held-out validation draws of
   HELD_OUT scenarios it never trained on, proposing gains in **one evaluation** per draw;
   against (a) the best single constant gain vector for all of them (CMA-ES on the mean of their
   training-set costs, `--constant-budget` evaluations, or the no-PID or paper gains where those
   train better), (b) `afsa-adaptive`, `cmaes` and `tpe` (the best median of the baselines in
   `fj-bench run paper` at the same budget) run from scratch per scenario (`--tuner-budget`
   evaluations each), and the paper's gains.
2. **Gain scheduler**: `--seeds` PPO policies in scheduling mode (gains change every
   `--segment-s`), trained on the training draws of `--scenario`, scored on its held-out draws
   against the best constant gains of that scenario (chosen the same way).
3. **Learning curves**: mean validated J of the deterministic policy on the first
   `--curve-draws` held-out draws against timesteps, median and IQR band over the seeds, with the
   best constant gains on the same draws as a line.

Every figure is a median [IQR] over the seeds; a policy "beats" the constant gains only if
their difference exceeds twice its SE (the two validation SEs combined). Per-run artefacts (models, logs, rows) go to
`--work` (default `runs/rl-study`); each finished unit's result (a training seed, a tuner run, a
scoring: small JSON) goes to `--units` (default `<--out>/rl_units`, committed with the results),
so rerunning the command resumes, also on a fresh checkout. The budgeted RL tuner's rows come
from the fj-bench tables in `--bench` (default `results/bench/paper`, written by
`fj-bench run paper --out results/bench/paper`).

Full run (about 5.5 h on 2 cores, by machine; see docs/rl.md); rerunning it resumes::

    NUMBA_NUM_THREADS=2 python scripts/rl_study.py --seeds 5

Toy run (minutes; checks the pipeline, writes to a scratch folder)::

    python scripts/rl_study.py --toy --out /tmp/rl-toy --work /tmp/rl-toy/runs
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fj_gym.constants import PAPER_GAINS  # noqa: E402 - after the checkout is on the path

#: the fj-bench folder with `ppo-tuner` beside the other tuners
DEFAULT_BENCH = ROOT / "results" / "bench" / "paper"
#: held-out (clearance [mm], payload [kg]) pairs: inside the training ranges, never a training draw
HELD_OUT = ((0.05, 1.0), (0.2, 4.0), (0.35, 0.5), (0.45, 3.0))
RANDOMIZE = {"clearance_mm": (0.0, 0.5), "payload_kg": (0.0, 5.0)}
TRAINING_KINDS = ("amortized", "scheduler")


def held_out_scenarios(scenario: str, pairs=HELD_OUT) -> list[dict]:
    return [{"scenario": scenario, "clearance_mm": c, "payload_kg": p} for c, p in pairs]


def quartiles(values) -> tuple[float, float, float]:
    values = np.asarray(values, dtype=float)
    return tuple(float(q) for q in np.percentile(values, [25, 50, 75]))


def fmt(values) -> str:
    low, median, high = quartiles(values)
    return f"{median:.4f} [{low:.4f}, {high:.4f}]"


# ------------------------------------------------------------- constant gains
class MixtureProblem:
    """Mean training-set J over several TuningProblems (one per scenario): one charged evaluation per point."""

    def __init__(self, problems, budget: int):
        from optimizers.problem import FunctionProblem

        self.problems = problems
        self.inner = FunctionProblem(self._objective, problems[0].bounds, budget)

    def _objective(self, X):
        return np.mean([problem.evaluate(X)[0] for problem in self.problems], axis=0)

    def __getattr__(self, name):
        return getattr(self.inner, name)


def tune_constant(env_list: list[dict], tuner: str, budget: int, seed: int, also: dict | None = None) -> dict:
    """Best gains of `tuner` on the mean training-set J of `env_list` in `budget` evaluations.

    The tuner searches the unit box as in fj-bench (`UnitBoxProblem`; AFSA with the paper's
    settings the gains box); returns the incumbent's gains, its training cost, the evaluations
    charged and the wall time. `also` ({name: gains}) are fixed points evaluated on the same
    training set afterwards (one charged evaluation each); the best of the incumbent and them
    is returned, with its name under "source" ("tuner" for the incumbent).
    """
    import fj_gym
    import optimizers
    from fj_gym.bench.plans import NATIVE_COORDINATE_TUNERS
    from fj_gym.bench.problem_adapter import UnitBoxProblem

    also = dict(also or {})
    problems = [fj_gym.TuningProblem(kwargs, budget=budget, seed=seed) for kwargs in env_list]
    try:
        problem = problems[0] if len(problems) == 1 else MixtureProblem(problems, budget)
        unit_problem = UnitBoxProblem(problem, native=tuner in NATIVE_COORDINATE_TUNERS)
        instance = optimizers.make(tuner, bounds=unit_problem.bounds, seed=seed, budget=budget)
        started = time.perf_counter()
        optimizers.minimize_problem(instance, unit_problem)
        gains, train_cost = unit_problem.incumbent_at(unit_problem.charged)
        best = {"source": "tuner", "gains": np.asarray(gains, dtype=float).tolist(), "train_cost": float(train_cost)}
        candidates = {"tuner": dict(best)}
        evaluations = int(problem.evaluations)
        if also:
            # the same training draws (same seed), on problems of their own: the tuner's budget stays its own
            fixed = [fj_gym.TuningProblem(kwargs, budget=len(also), seed=seed) for kwargs in env_list]
            problems += fixed
            points = np.array([also[name] for name in also], dtype=float)
            costs = MixtureProblem(fixed, len(also)).evaluate(points)[0]
            evaluations += len(also)
            for name, cost in zip(also, costs):
                candidates[name] = {"source": name, "gains": [float(g) for g in also[name]], "train_cost": float(cost)}
                if cost < best["train_cost"]:
                    best = dict(candidates[name])
        return {**best, "candidates": candidates, "evaluations": evaluations,
                "wall_s": time.perf_counter() - started}
    finally:
        for inner in problems:
            inner.close()


# ----------------------------------------------------------------- the study
def cached_unit(units: Path, name: str, compute):
    """`compute()`'s JSON result, kept in `units/<name>.json`: a rerun skips finished units.

    The study takes longer than one sitting; each training seed, tuner run and scoring is one
    unit, written atomically when it ends, so an interrupted study resumes where it stopped.
    """
    path = units / f"{name}.json"
    if path.exists():
        return json.loads(path.read_text())
    value = json.loads(json.dumps(compute(), default=str))
    path.parent.mkdir(parents=True, exist_ok=True)
    scratch = path.with_suffix(".tmp")
    scratch.write_text(json.dumps(value, separators=(",", ":")) + "\n")  # write-once: compact
    scratch.replace(path)
    return value


#: the settings a finished unit depends on; a `--units` folder holds units of one setting only
UNIT_SETTINGS = ("algo", "scenario", "amortized_timesteps", "amortized_draws", "scheduler_timesteps", "segment_s",
                 "n_envs", "tuner_budget", "constant_budget", "eval_draws", "curve_draws", "eval_every")


def check_unit_settings(units: Path, args) -> None:
    """Record the unit settings in `units/settings.json`; refuse a folder made with others."""
    settings = {name: getattr(args, name) for name in UNIT_SETTINGS}
    path = units / "settings.json"
    if path.exists():
        stored = json.loads(path.read_text())
        changed = sorted(name for name in settings if stored.get(name) != settings[name])
        if changed:
            raise SystemExit(f"rl_study: --units {units} holds units made with other {', '.join(changed)}; "
                             "pass those settings again or a fresh --units")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(settings, indent=1) + "\n")
    (units / "README.md").write_text(
        "# Finished units of the RL study\n\n"
        "Written by `NUMBA_NUM_THREADS=2 python scripts/rl_study.py --seeds 5`, one JSON per training seed, "
        "tuner run or scoring, when it ends; rerunning the command skips the units here and resumes. "
        "Delete this folder to rebuild them all.\n")


def warm_up_compiled_code(env_kwargs_list, n_envs: int = 2) -> float:
    """Compile (or load from numba's cache) what training calls, before any training clock starts.

    A fresh checkout or a changed numba module recompiles for minutes at the first vector-env
    reset; counted inside a training unit, that would be JIT time reported as training time.
    Returns the seconds spent.
    """
    started = time.perf_counter()
    for env_kwargs in env_kwargs_list:
        _one_vector_step(n_envs, env_kwargs)
    return time.perf_counter() - started


def _one_vector_step(n_envs: int, env_kwargs: dict, gains=None) -> float:
    """Reset a native vector env of `n_envs` and time one step at `gains` (None: the box centre) [s]."""
    import gymnasium as gym

    from fj_gym.envs import ENV_ID

    envs = gym.make_vec(ENV_ID, num_envs=n_envs, vectorization_mode="vector_entry_point", **env_kwargs)
    try:
        envs.reset(seed=0)
        if gains is None:
            action = np.zeros(envs.action_space.shape, dtype=envs.action_space.dtype)
        else:
            action = np.tile(np.asarray(gains, dtype=envs.action_space.dtype), (n_envs, 1))
        started = time.perf_counter()
        envs.step(action)
        return time.perf_counter() - started
    finally:
        envs.close()


def machine_record(n_envs: int) -> dict:
    """Where a training unit ran: the CPU, and a calibration measured just before it.

    The calibration is the wall time of one vector-env step of `n_envs` episodes of the paper
    task at the paper gains, the training's own unit of work: the study's seeds may run on
    different machines (one per session), so their wall times are compared through it.
    """
    import os

    import numba

    cpu = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            key = key.strip()
            if key in ("model name", "cpu family", "model", "cpu MHz") and key not in cpu:
                cpu[key] = value.strip()
            if key == "flags" and "avx512" not in cpu:
                cpu["avx512"] = "avx512f" in value.split()
    except OSError:
        pass
    step_s = _one_vector_step(n_envs, {"scenario": "paper"}, PAPER_GAINS)
    return {"cpu": cpu, "cores": os.cpu_count(), "numba_threads": numba.get_num_threads(), "n_envs": n_envs,
            "paper_vector_step_s": step_s}


def run_study(args) -> dict:
    """Every unit of the study (training seeds, constants, per-scenario tuners, scorings), each kept
    and resumed through `cached_unit`; returns the record the report is written from.

    Long: the units are closures over the study's settings, listed in the order they run.
    """
    from baselines.rl.evaluate import ConstantGains, NormalizedPolicy, evaluate_predictor
    from baselines.rl.train import TrainConfig, train

    work, units = Path(args.work), Path(args.units)
    work.mkdir(parents=True, exist_ok=True)
    check_unit_settings(units, args)
    seeds = list(range(args.seeds))
    held_out = held_out_scenarios(args.scenario)
    draws = range(args.eval_draws)
    record: dict = {"args": vars(args), "amortized": [], "scheduler": [], "constants": {}, "per_scenario": []}

    # 1. amortized policies
    amortized_env = {"scenario": args.scenario, "randomize": dict(RANDOMIZE), "scenario_set": "train",
                     "set_size": args.amortized_draws}

    def amortized(seed):
        out = work / f"amortized-{args.algo}-{seed}"
        shutil.rmtree(out, ignore_errors=True)  # a run the last, interrupted study left unfinished
        config = TrainConfig(algo=args.algo, mode="tuning", out=str(out), seed=seed,
                             timesteps=args.amortized_timesteps, n_envs=args.n_envs,
                             env_kwargs=amortized_env,
                             eval_scenarios=held_out, eval_draws=args.curve_draws, eval_every=args.eval_every,
                             progress=not args.no_progress)
        machine = machine_record(args.n_envs)
        summary = train(config)
        rows = evaluate_predictor(NormalizedPolicy.load(out), held_out, seeds=(seed,), draws=draws,
                                  extra={"train_wall_s": summary["train_wall_s"]})
        if seed == 0 and args.ship_to:
            ship_policy(out, rows, Path(args.ship_to))  # now: the run folder need not outlive the session
        return {"seed": seed, "summary": summary, "rows": rows, "machine": machine}

    # 2. the best single constant gains for all held-out scenarios, and per-scenario tuners from scratch
    def constant(scenarios, seed):
        # the no-PID and paper gains are candidates too: the best constant is never worse in training than either
        tuned = tune_constant(scenarios, "cmaes", args.constant_budget, seed,
                              also={"no-pid": (0.0, 0.0, 0.0), "paper": PAPER_GAINS})
        rows = evaluate_predictor(ConstantGains(tuple(tuned["gains"]), "best-constant"), scenarios, seeds=(seed,),
                                  draws=draws, kind="reference", evaluations=tuned["evaluations"])
        return {"seed": seed, "tuned": tuned, "rows": rows}

    def per_scenario(scenario, tuner, seed):
        tuned = tune_constant([scenario], tuner, args.tuner_budget, seed)
        row = evaluate_predictor(ConstantGains(tuple(tuned["gains"]), tuner), [scenario], seeds=(seed,),
                                 draws=draws, kind="tuner", budget=args.tuner_budget,
                                 evaluations=tuned["evaluations"])[0]
        return {"tuner": tuner, "seed": seed, "tuned": tuned, "row": row}

    # 3. the gain scheduler (trained on its scenario's training draws)
    schedule_env = {"scenario": args.scenario, "segment_s": args.segment_s}

    def scheduler(seed):
        out = work / f"scheduler-{args.algo}-{seed}"
        shutil.rmtree(out, ignore_errors=True)  # a run the last, interrupted study left unfinished
        config = TrainConfig(algo=args.algo, mode="scheduling", out=str(out), seed=seed,
                             timesteps=args.scheduler_timesteps, n_envs=args.n_envs,
                             env_kwargs={"scenario": args.scenario, "scenario_set": "train",
                                         "segment_s": args.segment_s},
                             eval_scenarios=[schedule_env], eval_draws=args.curve_draws, eval_every=args.eval_every,
                             progress=not args.no_progress)
        machine = machine_record(args.n_envs)
        summary = train(config)
        rows = evaluate_predictor(NormalizedPolicy.load(out), [dict(schedule_env, mode="scheduling")],
                                  seeds=(seed,), draws=draws)
        return {"seed": seed, "summary": summary, "rows": rows, "machine": machine}

    record["constants"]["amortized"] = [cached_unit(units, f"constant-held-out-{seed}",
                                                    lambda: constant(held_out, seed)) for seed in seeds]
    # The training units next, the scoring and tuning units after them: training wall time is a
    # result (keep the machine quiet), the others' is not (the session's tests may run beside them).
    training_units = [f"{kind}-{args.algo}-{seed}" for kind in args.train for seed in seeds]
    if not all((units / f"{name}.json").exists() for name in training_units):
        warm_s = warm_up_compiled_code([amortized_env,
                                        dict(schedule_env, scenario_set="train", mode="scheduling")])
        print(f"rl_study: compiled code warm in {warm_s:.0f} s (not counted in any training unit)", flush=True)
    trainers = {"amortized": amortized, "scheduler": scheduler}
    for kind in args.train:
        for seed in seeds:
            record[kind].append(cached_unit(units, f"{kind}-{args.algo}-{seed}",
                                            lambda: trainers[kind](seed)))
    for index, scenario in enumerate(held_out):
        for tuner in args.per_scenario_tuners:
            for seed in seeds:
                record["per_scenario"].append(cached_unit(
                    units, f"per-scenario-{index}-{tuner}-{seed}", lambda: per_scenario(scenario, tuner, seed)))
    record["paper"] = cached_unit(units, "paper-gains", lambda: evaluate_predictor(
        ConstantGains(PAPER_GAINS, "paper-gains"), held_out, draws=draws, kind="reference"))

    # the best constant gains of the scheduler's scenario
    record["constants"]["scheduler"] = [cached_unit(units, f"constant-{args.scenario}-{seed}",
                                                    lambda: constant([{"scenario": args.scenario}], seed))
                                        for seed in seeds]

    # the constants on the learning-curve draws, for the curves' reference lines
    curve_draws = range(args.curve_draws)
    record["curve_reference"] = cached_unit(units, "curve-reference", lambda: {
        "amortized": [float(np.mean([r["val_cost"] for r in evaluate_predictor(
            ConstantGains(tuple(c["tuned"]["gains"])), held_out, draws=curve_draws)]))
            for c in record["constants"]["amortized"]],
        "scheduler": [evaluate_predictor(ConstantGains(tuple(c["tuned"]["gains"])), [{"scenario": args.scenario}],
                                         draws=curve_draws)[0]["val_cost"] for c in record["constants"]["scheduler"]],
    })
    if set(args.train) != set(TRAINING_KINDS):
        return None
    (work / "study.json").write_text(json.dumps(record, indent=1, default=str) + "\n")
    return record


def ship_policy(run_dir: Path, rows: list[dict], target: Path) -> None:
    """Copy training seed 0's amortized policy (fixed in advance, not the best seed) to `target`.

    The model and its observation statistics (well under 1 MB), its summary, and a README
    with its held-out scores and the command that rebuilt it.
    """
    target.mkdir(parents=True, exist_ok=True)
    for name in ("model.zip", "vecnormalize.pkl", "summary.json"):
        shutil.copy2(run_dir / name, target / name)
    lines = ["# Shipped amortized PPO policy", "",
             "Rebuilt by `NUMBA_NUM_THREADS=2 python scripts/rl_study.py --seeds 5` (training seed 0, "
             "fixed in advance; the other seeds' scores are in results/rl.md).", "",
             "```python", "from baselines.rl.evaluate import SHIPPED_AMORTIZED_POLICY, NormalizedPolicy, evaluate_predictor",
             "policy = NormalizedPolicy.load(SHIPPED_AMORTIZED_POLICY)",
             'rows = evaluate_predictor(policy, [{"scenario": "paper", "clearance_mm": 0.3, "payload_kg": 2.0}], draws=range(8))',
             'print(rows[0]["best_gains"], rows[0]["val_cost"])', "```", "",
             "| held-out scenario | J (mean over draws) | SE | gains |", "|---|---|---|---|"]
    for row in rows:
        gains = ", ".join(f"{g:.2f}" for g in np.atleast_1d(row["best_gains"]))
        lines.append(f"| {row['scenario']} | {row['val_cost']:.4f} | {row['val_se']:.4f} | ({gains}) |")
    (target / "README.md").write_text("\n".join(lines) + "\n")


# ------------------------------------------------------------------ reporting
def combined_se(policies: list[dict], constants: list[dict], index: int) -> float:
    """Median over seeds of the SE of (policy J − constant J) on row `index`: sqrt(se_p² + se_c²).

    The constant's SE alone can be 0 (no PID scores J = 1 on every draw by definition).
    """
    return float(np.median([np.hypot(p["rows"][index]["val_se"], c["rows"][index]["val_se"])
                            for p, c in zip(policies, constants)]))


def beats(policy_costs, constant_costs, se) -> str:
    """'yes' if the median policy J is below the median constant J by more than twice `se` (their combined SE)."""
    gap = float(np.median(constant_costs) - np.median(policy_costs))
    if gap > 2 * se:
        return f"yes (by {gap:.4f} > 2 SE = {2 * se:.4f})"
    if gap < -2 * se:
        return f"no, worse (by {-gap:.4f} > 2 SE = {2 * se:.4f})"
    return f"no difference beyond 2 SE ({gap:+.4f}, 2 SE = {2 * se:.4f})"


def wall_time_line(runs: list[dict], label: str) -> str:
    """Training wall times per seed (learning-curve scoring excluded), with each machine's calibration.

    Seeds may have run on different machines; where a unit recorded its machine, its wall time
    is also given scaled to the fastest recorded machine (wall × fastest / own calibration step).
    """
    walls = [run["summary"]["train_wall_s"] - run["summary"].get("learning_curve_wall_s", 0.0) for run in runs]
    steps = [run.get("machine", {}).get("paper_vector_step_s") for run in runs]
    known = [step for step in steps if step]
    parts = []
    for run, wall, step in zip(runs, walls, steps):
        text = f"seed {run['seed']} {wall / 60:.1f} min"
        if step:
            cpu = run["machine"].get("cpu", {})
            text += (f" (calibration step {step:.2f} s on {cpu.get('model name', '?')} family {cpu.get('cpu family', '?')}"
                     f" model {cpu.get('model', '?')}; {wall * min(known) / step / 60:.1f} min scaled)")
        else:
            text += " (machine not recorded)"
        parts.append(text)
    return (f"Training wall time of the {label} (2 cores, without scoring the learning curve): median "
            f"{np.median(walls) / 60:.1f} min, max {np.max(walls) / 60:.1f} min; " + "; ".join(parts) + ".")


def bench_lines(bench: Path) -> list[str]:
    """`ppo-tuner`'s rows in the fj-bench tables of `bench` (read from its summary.csv and runs.jsonl)."""
    import csv

    from fj_gym.bench.storage import RUNS_FILE, read_runs

    command = (f"`fj-bench run paper --out {bench.relative_to(ROOT) if bench.is_relative_to(ROOT) else bench}` "
               "(then `fj-bench report` on the same folder)")
    summary = bench / "summary.csv"
    if not summary.exists():
        return [f"No fj-bench results in {bench}: {command} writes them."]
    lines = [f"`ppo-tuner` runs in fj-bench beside the other tuners at the same budget, every env step one "
             f"evaluation; from {command}. Validated J of the final incumbent, median [IQR] over seeds, "
             "SE of the validation mean, and the answer to \"better than untuned?\" (the bench's summary.md):", "",
             "| scenario | budget | tuner | runs | median [IQR] J | SE | better than untuned? |",
             "|---|---|---|---|---|---|---|"]
    with summary.open() as handle:
        for row in csv.DictReader(handle):
            name = row["tuner"] if row["kind"] == "tuner" else f"*{row['tuner']}*"
            lines.append(f"| {row['scenario']} | {row['budget']} | {name} | {row['runs']} | "
                         f"{float(row['median']):.4g} [{float(row['q1']):.4g}, {float(row['q3']):.4g}] | "
                         f"{float(row['median_se']):.2g} | {row['verdict']} |")
    policy = [r["policy_val_cost"] for r in read_runs(bench / RUNS_FILE)
              if r.get("tuner") == "ppo-tuner" and r.get("policy_val_cost") is not None]
    if policy:
        q1, median, q3 = np.percentile(policy, [25, 50, 75])
        lines += ["", f"The deterministic policy's final gains (the budget's last evaluation), validated on the "
                  f"same draws: median {median:.4g} [{q1:.4g}, {q3:.4g}] over {len(policy)} runs."]
    else:
        lines += ["", "The deterministic policy's final gains are not validated in these rows (written before "
                  "fj-bench scored reported points); rerun the ppo-tuner cells to add them."]
    return lines


def why_line(record: dict, key: str, constant_budget: int) -> str:
    """What the figures say about the outcome of `key` ("amortized" or "scheduler"): where the best
    constant came from, the policy's gains and its learning curve against the constant."""
    sources = [c["tuned"].get("source", "tuner") for c in record["constants"][key]]
    no_pid, seeds = sum(source == "no-pid" for source in sources), len(sources)
    found_none = f"{constant_budget} CMA-ES evaluations found no constant that trains better than untuned"
    if no_pid == seeds:
        parts = [f"The best constant is the no-PID gains (0, 0, 0) for all {seeds} seeds: {found_none}"]
    elif no_pid:
        parts = [f"The best constant is the no-PID gains (0, 0, 0) for {no_pid} of {seeds} seeds (on "
                 f"{'it' if no_pid == 1 else 'those'}, {found_none}) and a tuned one for the others"]
    else:
        parts = [f"The best constant is a tuned one, not the no-PID gains, for all {seeds} seeds"]
    gains = [row["best_gains"] for run in record[key] for row in run["rows"] if row.get("best_gains") is not None]
    if gains and key == "amortized":
        median = np.median(np.asarray(gains, dtype=float), axis=0)
        parts.append("the policy's gains, median over seeds and scenarios, are (Kp, Ki, Kd) = ("
                     + ", ".join(f"{value:.1f}" for value in median) + ")")
    curves = [run["summary"].get("learning_curve") or [] for run in record[key]]
    has_curves = bool(curves) and all(curves)
    if has_curves:
        length = min(len(curve) for curve in curves)
        first = float(np.median([curve[0]["val_cost"] for curve in curves]))
        last = float(np.median([curve[length - 1]["val_cost"] for curve in curves]))
        reference = float(np.median(record["curve_reference"][key]))
        medians = [float(np.median([curve[i]["val_cost"] for curve in curves])) for i in range(length)]
        lowest = int(np.argmin(medians))
        parts.append(f"the policy's median learning curve goes from {first:.3g} at {curves[0][0]['timesteps']:,} steps to "
                     f"{last:.3g} at {curves[0][length - 1]['timesteps']:,}, lowest {medians[lowest]:.3g} at "
                     f"{curves[0][lowest]['timesteps']:,} (the best constant on the same draws: {reference:.3g})")
    text = "**Why**: " + "; ".join(parts) + "."
    if no_pid == seeds and key == "amortized" and has_curves and last > reference:
        # a reading of the figures above, not a measured cause: the report says so
        text += (" The policy settles away from the no-PID gains, which lie at the centre of the box where a fresh "
                 "policy starts. A likely cause, not tested here: PPO maximises the reward under its own "
                 "exploration noise, and most of the box is worse than untuned (on `paper`, 97.5% of uniform "
                 "samples; 36% diverge on some draw: [docs/findings.md](../docs/findings.md)), so a gain vector "
                 "with better noisy neighbours wins.")
    return text


def per_scenario_rows(record: dict, tuner: str, index: int) -> dict:
    """{seed: validated row} of `tuner` run from scratch on held-out scenario `index`."""
    label = record["paper"][index]["scenario"]
    return {p["seed"]: p["row"] for p in record["per_scenario"] if p["tuner"] == tuner and p["row"]["scenario"] == label}


def per_scenario_line(record: dict, tuners, tuner_budget: int) -> str:
    """The amortized policy against each per-scenario tuner: on how many held-out scenarios it is
    better, tied or worse beyond twice the combined validation SE (paired by seed)."""
    parts = []
    for tuner in tuners:
        counts = {"better": 0, "tied": 0, "worse": 0}
        for index in range(len(record["paper"])):
            runs = per_scenario_rows(record, tuner, index)
            pairs = [(run["rows"][index], runs[run["seed"]]) for run in record["amortized"] if run["seed"] in runs]
            if not pairs:
                continue
            se = float(np.median([np.hypot(policy["val_se"], tuned["val_se"]) for policy, tuned in pairs]))
            verdict = beats([policy["val_cost"] for policy, _ in pairs], [tuned["val_cost"] for _, tuned in pairs], se)
            outcome = "better" if verdict.startswith("yes") else "worse" if verdict.startswith("no, worse") else "tied"
            counts[outcome] += 1
        parts.append(f"{tuner} ({tuner_budget} evaluations per scenario): better on {counts['better']}, "
                     f"tied on {counts['tied']}, worse on {counts['worse']}")
    return ("Against tuning from scratch per scenario, the policy (1 evaluation per scenario) is, "
            "beyond twice the combined SE, against " + "; against ".join(parts) + ".")


def write_report(record: dict, out: Path, png_name: str) -> Path:
    args = record["args"]
    held_out = held_out_scenarios(args["scenario"])
    lines = ["# RL on FlexJointClearance-v0: amortized tuner and gain scheduler", "",
             f"Written by `python scripts/rl_study.py --seeds {args['seeds']}` ({args['algo'].upper()}, "
             f"task `{args['scenario']}`, {args['eval_draws']} held-out validation draws per scenario). "
             "Every figure: median [IQR] over the seeds of the mean J over the held-out draws "
             "(J = 1 is untuned, lower is better).", ""]
    lines += ["## Amortized tuner on held-out scenarios", "",
              f"Policy trained over clearance {RANDOMIZE['clearance_mm']} mm (per joint) and payload "
              f"{RANDOMIZE['payload_kg']} kg, a fixed sample of {args.get('amortized_draws', '?')} training "
              f"scenarios, for {record['amortized'][0]['summary']['timesteps']} steps; the best single constant gets "
              f"{args['constant_budget']} evaluations of the mean training J over the four scenarios, the "
              f"per-scenario tuners {args['tuner_budget']} evaluations each (one evaluation = the scenario's "
              "training draws). The best single constant is whichever trains best of CMA-ES's incumbent, the "
              "no-PID gains (0, 0, 0) and the paper's (10, 23, 25) (two more evaluations); per seed it was: "
              + ", ".join(c["tuned"].get("source", "tuner") for c in record["constants"]["amortized"]) + ".", "",
              "| scenario | amortized policy (1 evaluation) | best single constant "
              f"({args['constant_budget']} evaluations, once) | "
              + " | ".join(f"{t} per scenario ({args['tuner_budget']} evaluations each)"
                           for t in args["per_scenario_tuners"]) + " | paper gains | policy beats constant? |",
              "|---" * (5 + len(args["per_scenario_tuners"])) + "|"]
    verdicts = []
    for index, scenario in enumerate(held_out):
        policy = [run["rows"][index]["val_cost"] for run in record["amortized"]]
        constant = [c["rows"][index]["val_cost"] for c in record["constants"]["amortized"]]
        verdicts.append(beats(policy, constant, combined_se(record["amortized"], record["constants"]["amortized"],
                                                            index)))
        tuners = [fmt([row["val_cost"] for row in per_scenario_rows(record, tuner, index).values()])
                  for tuner in args["per_scenario_tuners"]]
        label = f"c = {scenario['clearance_mm']} mm, m = {scenario['payload_kg']} kg"
        lines.append(f"| {label} | {fmt(policy)} | {fmt(constant)} | " + " | ".join(tuners)
                     + f" | {record['paper'][index]['val_cost']:.4f} | {verdicts[-1]} |")
    wins = sum(verdict.startswith("yes") for verdict in verdicts)
    if any(c["tuned"].get("source") == "no-pid" and row["val_cost"] < 1.0
           for c in record["constants"]["amortized"] for row in c["rows"]):
        lines += ["", "The no-PID gains score under 1 on a scenario where some untuned draws settle within 5% of "
                  "the post-impact window: the cost floors the settling baseline there "
                  "([docs/control-and-cost.md](../docs/control-and-cost.md))."]
    lines += ["", f"**Outcome**: the amortized policy beats the best single constant gains beyond twice the "
              f"combined validation SE on {wins} of {len(held_out)} held-out scenarios. "
              + per_scenario_line(record, args["per_scenario_tuners"], args["tuner_budget"])]
    lines += ["", why_line(record, "amortized", args["constant_budget"]), "",
              wall_time_line(record["amortized"], "amortized policy"), ""]
    lines += ["## Gain scheduler", "",
              f"Gains change every {args['segment_s']} s; trained {record['scheduler'][0]['summary']['timesteps']} steps on the "
              f"training draws of `{args['scenario']}`.", "",
              "| policy | held-out J | beats the best constant? |", "|---|---|---|"]
    policy = [run["rows"][0]["val_cost"] for run in record["scheduler"]]
    constant = [c["rows"][0]["val_cost"] for c in record["constants"]["scheduler"]]
    se = combined_se(record["scheduler"], record["constants"]["scheduler"], 0)
    verdict = beats(policy, constant, se)
    lines += [f"| scheduler | {fmt(policy)} | {verdict} |",
              f"| best constant gains (CMA-ES, {args['constant_budget']} evals, or no-PID or paper: "
              + ", ".join(c["tuned"].get("source", "tuner") for c in record["constants"]["scheduler"])
              + f") | {fmt(constant)} | |", "",
              f"**Outcome**: time-varying gain scheduling {'beats' if verdict.startswith('yes') else 'does not beat'} "
              "the best fixed PID on this arm beyond twice the combined validation SE.", "",
              why_line(record, "scheduler", args["constant_budget"]), "",
              wall_time_line(record["scheduler"], "scheduler"), ""]
    lines += ["## Budgeted RL tuner", ""] + bench_lines(Path(args.get("bench") or DEFAULT_BENCH))
    lines += ["", "## Learning curves", "",
              "Mean validated J (the amortized policy trains on the reward −log J, the scheduler on −J) of the "
              f"deterministic policy on the first "
              f"{args['curve_draws']} held-out draws, every {args['eval_every']:,} steps: the line is the median and "
              f"the band the IQR over the {args['seeds']} seeds; dashed, the best constant gains on the same draws.",
              "", f"![learning curves]({png_name})", ""]
    path = out / "rl.md"
    path.write_text("\n".join(lines))
    return path


def plot_curves(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 4))
    for axis, key, title in ((axes[0], "amortized", "amortized tuner (held-out scenarios)"),
                             (axes[1], "scheduler", "gain scheduler (held-out draws)")):
        curves = [run["summary"]["learning_curve"] for run in record[key]]
        if not curves or not all(curves):
            continue
        length = min(len(curve) for curve in curves)
        steps = np.array([point["timesteps"] for point in curves[0][:length]])
        values = np.array([[point["val_cost"] for point in curve[:length]] for curve in curves])
        low, median, high = np.percentile(values, [25, 50, 75], axis=0)
        axis.plot(steps, median, label=f"policy, median of {len(curves)} seeds")
        axis.fill_between(steps, low, high, alpha=0.3, label="IQR")
        axis.axhline(float(np.median(record["curve_reference"][key])), color="k", linestyle="--",
                     label="best constant gains")
        axis.set(xlabel="timesteps", ylabel="mean validated J", title=title)
        axis.legend()
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--algo", default="ppo", choices=("ppo", "sac", "td3"))
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--amortized-timesteps", type=int, default=3_584,
                        help="28 PPO rollouts of 8 x 16 steps: about 26 min on 2 cores, under the 30 min limit")
    parser.add_argument("--amortized-draws", type=int, default=256,
                        help="training scenarios of the amortized policy (a fixed sample of the ranges)")
    parser.add_argument("--scheduler-timesteps", type=int, default=50_000)
    parser.add_argument("--segment-s", type=float, default=0.1)
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--tuner-budget", type=int, default=25,
                        help="evaluations of each per-scenario tuner run (the fj-bench `paper` plan's budget)")
    parser.add_argument("--constant-budget", type=int, default=50,
                        help="evaluations of CMA-ES for the best constant gains (once per seed)")
    parser.add_argument("--per-scenario-tuners", default="afsa-adaptive,cmaes,tpe",
                        help="tuners run from scratch per held-out scenario (tpe: the best baseline median "
                             "in fj-bench's paper plan at its budget of 25)")
    parser.add_argument("--eval-draws", type=int, default=64)
    parser.add_argument("--curve-draws", type=int, default=8)
    parser.add_argument("--eval-every", type=int, default=1000)
    parser.add_argument("--out", default=str(ROOT / "results"))
    parser.add_argument("--work", default=str(ROOT / "runs" / "rl-study"),
                        help="per-run artefacts: models, logs, rows (large, not committed)")
    parser.add_argument("--units", default=None,
                        help="finished units' JSON, the resume point (default: <--out>/rl_units)")
    parser.add_argument("--bench", default=None,
                        help="fj-bench folder whose tables give the budgeted RL tuner's rows "
                             "(default: results/bench/paper)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--train", default=",".join(TRAINING_KINDS),
                        help="comma-separated training units to run (amortized, scheduler; default both); "
                             "with fewer, the study stops before the report")
    parser.add_argument("--skip-training", action="store_true",
                        help="run only the tuning and scoring units (their wall time is no result, so they "
                             "may share the machine) and stop before the report; same as --train ''")
    parser.add_argument("--toy", action="store_true", help="tiny sizes on `short`: checks the pipeline only")
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    if args.toy:
        args.seeds, args.scenario, args.amortized_timesteps, args.scheduler_timesteps = 2, "short", 64, 64
        args.n_envs, args.tuner_budget, args.eval_draws, args.curve_draws, args.eval_every = 4, 4, 2, 2, 32
        args.constant_budget, args.amortized_draws = 4, 8
    args.per_scenario_tuners = [name for name in args.per_scenario_tuners.split(",") if name]
    args.train = [] if args.skip_training else [kind for kind in args.train.split(",") if kind]
    unknown = sorted(set(args.train) - set(TRAINING_KINDS))
    if unknown:
        build_parser().error(f"--train: unknown training unit {unknown[0]!r}; choose from {', '.join(TRAINING_KINDS)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    args.units = args.units or str(out / "rl_units")
    from baselines.rl.evaluate import SHIPPED_AMORTIZED_POLICY
    args.ship_to = None if args.toy else str(SHIPPED_AMORTIZED_POLICY)
    started = time.perf_counter()
    record = run_study(args)
    if record is None:
        print("rl_study: the chosen units are done; rerun without --train or --skip-training for the rest "
              "and the report")
        return 0
    png = out / "rl_learning_curves.png"
    plot_curves(record, png)
    report = write_report(record, out, png.name)
    print(f"wrote {report} and {png} in {(time.perf_counter() - started) / 60:.1f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
