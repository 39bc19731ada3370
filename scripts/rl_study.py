"""RL study (issue 31): does a policy that starts at the best constant gains end better than them?

Writes `results/rl.md`, `results/rl_learning_curves.png` and `results/rl_units/` (with `--out
results`, the default). Every unit (a tuning run, a training seed, a scoring) is kept as a small
JSON in `--units` when it ends, so rerunning the command resumes, also on a fresh checkout.

The question, on four held-out scenarios (`HELD_OUT`, never trained on), each scored on the
first `--eval-draws` draws of its validation set:

1. **Baselines** an RL result must beat: *untuned* (J = 1 by the cost's normalisation); the
   *strong best constant*, `--constant-tuner` (default CMA-ES) with `--constant-budget` (200)
   evaluations of the mean training J over the training mix (clearance 0-0.5 mm, payload 0-5 kg),
   one run per seed, its incumbent (or the no-PID or paper gains, `FIXED_CANDIDATES`, where they
   train better); the *lookup*, gains tuned (`--lookup-budget` each) at every point of a
   clearance × payload grid (`LOOKUP_CLEARANCES_MM` × `LOOKUP_PAYLOADS_KG`) and interpolated
   (`baselines.rl.lookup`); the *oracle*, gains tuned on each held-out scenario itself
   (`--oracle-budget`). Every search starts at the untuned gains (CMA-ES's `x0`, with a step of
   `START_SIGMA0` box widths; its restarts start at random). Each grid point and oracle also
   scores every gain vector the study already knows on its own training draws and keeps the best
   (`best_known_candidates`: the fixed candidates and every seed's strong constant; the oracle
   also the lookup's gains at its scenario), so neither ends worse, where it trains, than a
   constant.
2. **Training that cannot end below its start**: each policy starts at its seed's best constant
   (`baselines.rl.initial_policy`), with an exploration scale and a learning rate chosen by a
   sweep (`--sigmas` × `--lr-scales`, one seed, `--sweep-timesteps`; ties among runs that all kept
   their start broken by the curve's mean, `sweep_order`), keeps its best model on selection scenarios
   (`SELECTION`, disjoint from the held-out ones, on validation draws from `SELECTION_FIRST_DRAW`
   on, disjoint from the scored draws) that every learning-curve point, t = 0 included, is
   scored on; PPO and SAC (`--algos`), `--seeds` each. The training mix draws one clearance for
   every joint (`MIX_CLEARANCE_MM`) and a payload (`MIX_PAYLOAD_KG`): scenarios of the shape of
   the held-out ones, the lookup's grid points and the oracle's.
3. **Seed-aware statistics** (rliable-style, Agarwal et al. 2021): IQM over seeds with a
   percentile-bootstrap 95% CI; each verdict from the CI of the paired per-seed difference
   policy − baseline (better / worse where the CI excludes 0, else a tie).
4. **The gain scheduler** (gains every `--segment-s`), trained on `paper`'s training draws from
   the constant it starts at, against untuned and the constant with the same statistics; its
   best model is kept on validation draws the score never uses (from `SELECTION_FIRST_DRAW` on, as
   for the amortized policy), its exploration scale from a sweep of its own (`--scheduler-sigmas`,
   × `--lr-scales`).

Full run (roughly 10-12 h on 2 cores; resumes)::

    NUMBA_NUM_THREADS=2 python scripts/rl_study.py

Toy run (minutes; checks the pipeline, writes to a scratch folder)::

    python scripts/rl_study.py --toy --out /tmp/rl-toy --work /tmp/rl-toy/runs
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from fj_gym.constants import PAPER_GAINS  # noqa: E402 - after the checkout is on the path

#: held-out (clearance [mm] in every joint, payload [kg]) pairs: inside the training ranges, never a training draw
HELD_OUT = ((0.05, 1.0), (0.2, 4.0), (0.35, 0.5), (0.45, 3.0))
#: the pairs a policy's best model is chosen on (disjoint from HELD_OUT)
SELECTION = ((0.1, 2.5), (0.3, 1.5), (0.4, 4.5))
#: the training mix: one clearance [mm] for every joint (drawn as one `clearance_scale` on the
#: scenario's, so each draw keeps the per-joint jitter of a HELD_OUT draw) and the payload [kg]
MIX_CLEARANCE_MM = (0.0, 0.5)
MIX_PAYLOAD_KG = (0.0, 5.0)
LOOKUP_CLEARANCES_MM = (0.0, 0.25, 0.5)
LOOKUP_PAYLOADS_KG = (0.0, 2.5, 5.0)
#: the first validation draw a best model is chosen on (amortized and scheduler): the scores use
#: draws 0 .. --eval-draws - 1 below it, so selection and scoring never share a draw's impact or seed
SELECTION_FIRST_DRAW = 48
UNTUNED_GAINS = (0.0, 0.0, 0.0)
#: fixed candidates that every tuned baseline (constant, lookup point, oracle) is also scored with on its
#: training draws, the best kept: CMA-ES from a random start can end in the saturated part of the cost,
#: J ~ 3.2 (measured: 2 of 4 oracle and 3 of 9 lookup searches at seed 0, 100-200 evaluations)
FIXED_CANDIDATES = {"no-pid": UNTUNED_GAINS, "paper": PAPER_GAINS}
#: CMA-ES's first step size from the untuned start, a fraction of the box width. pycma's 1/4 is for
#: a start with no knowledge; the box is mostly worse than untuned (97.5% of uniform samples) and J
#: moves 30x across Ki's range, so a quarter-box step mostly samples the saturated cost. Chosen on
#: the strong constant's own training J (200 evaluations; not on a scored draw): from no PID, 0.25
#: gave 0.890 (seed 0) and 1.019 (seed 3, worse than no PID), 0.1 gave 0.950 (seed 3) and 0.875 (seed 4)
START_SIGMA0 = 0.1
#: training draws of one evaluation of a constant on the whole mix (twice the bench's 8: the mix is broad)
MIX_TRAIN_SIZE = 16
#: the training seed of the exploration sweep (not one of the study's seeds 0..N-1)
SWEEP_SEED = 100
#: the algorithm whose seed-0 policies ship with the package, and the folder of each kind under `--ship-to`
SHIPPED_ALGO = "ppo"
SHIPPED = {"amortized": "ppo-amortized", "scheduler": "ppo-scheduler"}
DEFAULT_SHIP_TO = ROOT / "baselines" / "rl" / "policies"


def scenarios(scenario: str, pairs) -> list[dict]:
    return [{"scenario": scenario, "clearance_mm": c, "payload_kg": p} for c, p in pairs]


def scheduler_scored(args) -> dict:
    """The scheduler's scored scenario: `--scenario` in scheduling mode (its validation draws)."""
    return {"scenario": args.scenario, "segment_s": args.segment_s, "mode": "scheduling"}


def mix_env(args) -> dict:
    """The amortized policy's training mix: a fixed sample of `mix_scenario`'s ranges."""
    return {**mix_scenario(args), "scenario_set": "train", "set_size": args.amortized_draws}


def mix_scenario(args) -> dict:
    """The training mix as a TuningProblem's env: its training set draws MIX_TRAIN_SIZE scenarios of the ranges."""
    from fj_gym.task.scenario import make_scenario

    clearance = make_scenario(args.scenario).clearance_mm
    if not (np.ptp(clearance) == 0 and clearance[0] > 0):
        raise SystemExit(f"rl_study: --scenario {args.scenario!r} needs one nonzero clearance in every joint "
                         f"(the mix scales it), got {clearance.tolist()} mm")
    scale = [bound / float(clearance[0]) for bound in MIX_CLEARANCE_MM]
    return {"scenario": args.scenario, "randomize": {"clearance_scale": scale, "payload_kg": list(MIX_PAYLOAD_KG)}}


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


def tune_constant(env_list: list[dict], tuner: str, budget: int, seed: int, also: dict | None = None,
                  train_size: int | None = None, start=UNTUNED_GAINS) -> dict:
    """Best gains of `tuner` on the mean training-set J of `env_list` in `budget` evaluations, its
    search started at the gains `start` where the tuner takes a start (`x0`, as CMA-ES does); `also`
    ({name: gains}) are fixed candidates scored on the same training draws (one evaluation each), and
    the best of all is returned with its name under "source" ("tuner" for the incumbent)."""
    import fj_gym
    import optimizers
    from fj_gym.bench.plans import NATIVE_COORDINATE_TUNERS
    from fj_gym.bench.problem_adapter import UnitBoxProblem

    also = dict(also or {})
    problems = [fj_gym.TuningProblem(kwargs, budget=budget, seed=seed, train_size=train_size) for kwargs in env_list]
    try:
        problem = problems[0] if len(problems) == 1 else MixtureProblem(problems, budget)
        unit_problem = UnitBoxProblem(problem, native=tuner in NATIVE_COORDINATE_TUNERS)
        instance = optimizers.make(tuner, bounds=unit_problem.bounds, seed=seed, budget=budget,
                                   **start_settings(tuner, unit_problem, start))
        started = time.perf_counter()
        optimizers.minimize_problem(instance, unit_problem)
        gains, train_cost = unit_problem.incumbent_at(unit_problem.charged)
        best = {"source": "tuner", "gains": np.asarray(gains, dtype=float).tolist(), "train_cost": float(train_cost)}
        evaluations = int(problem.evaluations)
        if also:
            fixed = [fj_gym.TuningProblem(kwargs, budget=len(also), seed=seed, train_size=train_size)
                     for kwargs in env_list]
            problems += fixed
            costs = MixtureProblem(fixed, len(also)).evaluate(np.array(list(also.values()), dtype=float))[0]
            evaluations += len(also)
            for name, cost in zip(also, costs):
                if cost < best["train_cost"]:
                    best = {"source": name, "gains": [float(g) for g in also[name]], "train_cost": float(cost)}
        return {**best, "evaluations": evaluations, "wall_s": time.perf_counter() - started}
    finally:
        for inner in problems:
            inner.close()


def start_settings(tuner: str, unit_problem, start) -> dict:
    """The settings that start `tuner`'s search at the gains `start` (None: its own default start):
    `x0`, and `sigma0 = START_SIGMA0` with it, for the tuners that take them (CMA-ES); {} for others."""
    from optimizers.registry import setting_names

    names = setting_names(tuner)
    if start is None or "x0" not in names:
        return {}
    settings = {"x0": unit_problem.to_unit(start)[0]}
    if "sigma0" in names:
        settings["sigma0"] = START_SIGMA0
    return settings


# ----------------------------------------------------------------- units
def cached_unit(units: Path, name: str, compute):
    """`compute()`'s JSON result, kept in `units/<name>.json` (written atomically): a rerun skips it."""
    path = units / f"{name}.json"
    if path.exists():
        return json.loads(path.read_text())
    value = json.loads(json.dumps(compute(), default=str))
    failed = sorted({row["error"] for row in _rows_of(value) if row.get("error")})
    if failed:  # never kept: a rerun computes it again instead of failing in the report
        raise RuntimeError(f"rl_study: unit {name} has failed evaluations: {'; '.join(failed)}")
    write_atomically(path, json.dumps(value, separators=(",", ":")) + "\n")
    record_cpu(units, name)
    return value


def record_cpu(units: Path, name: str) -> None:
    """Note in `units/cpus.json` the CPU that unit ``name`` was computed on (units may run in different
    sessions, on different machines: `fj_gym.bench.runner.host_cpu` says why that matters)."""
    from fj_gym.bench.runner import host_cpu

    path = units / "cpus.json"
    cpus = json.loads(path.read_text()) if path.exists() else {}
    cpus[name] = host_cpu()
    write_atomically(path, json.dumps(cpus, indent=1, sort_keys=True) + "\n")


def write_atomically(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    scratch = path.with_suffix(".tmp")
    scratch.write_text(text)
    scratch.replace(path)


def _rows_of(value):
    """Every evaluation row (a dict with "val_cost" or "error") inside a unit's JSON value."""
    if isinstance(value, dict):
        if "val_cost" in value or "error" in value:
            yield value
        for item in value.values():
            yield from _rows_of(item)
    elif isinstance(value, list):
        for item in value:
            yield from _rows_of(item)


#: the settings a finished unit depends on; a `--units` folder holds units of one setting only
UNIT_SETTINGS = ("scenario", "amortized_timesteps", "amortized_draws", "scheduler_timesteps", "segment_s", "n_envs",
                 "constant_tuner", "constant_budget", "lookup_budget", "oracle_budget", "eval_draws",
                 "selection_draws", "eval_every", "sigmas", "sweep_timesteps", "scheduler_sigmas",
                 "scheduler_sweep_timesteps", "scheduler_eval_every", "lr_scales")


def check_unit_settings(units: Path, args, commit: str | None) -> None:
    """Record the unit settings and the code's ``commit`` in `units/settings.json`; refuse a folder made
    with other settings, or by another commit (its units would mix code versions)."""
    settings = {name: getattr(args, name) for name in UNIT_SETTINGS}
    settings["git_commit"] = commit
    path = units / "settings.json"
    if path.exists():
        stored = json.loads(path.read_text())
        changed = sorted(name for name in settings if stored.get(name) != settings[name])
        if changed:
            raise SystemExit(f"rl_study: --units {units} holds units made with other {', '.join(changed)}; "
                             "pass those settings again, check out that commit, or use a fresh --units")
    write_atomically(path, json.dumps(settings, indent=1) + "\n")


def machine_record(n_envs: int) -> dict:
    """The CPU a training unit ran on (units may run in different sessions)."""
    import os

    cpu = {}
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "cpu MHz") and key.strip() not in cpu:
                cpu[key.strip()] = value.strip()
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "n_envs": n_envs}


# ----------------------------------------------------------------- the study
def best_known_candidates(constants: list[dict]) -> dict:
    """FIXED_CANDIDATES and every seed's strong constant (each distinct gain vector once), the fixed
    candidates of the lookup's grid points and the oracles: neither may keep worse gains, on its own
    training draws, than one the study already knows."""
    known = dict(FIXED_CANDIDATES)
    for unit in constants:
        gains = tuple(float(g) for g in unit["tuned"]["gains"])
        if gains not in {tuple(map(float, g)) for g in known.values()}:
            known[f"constant-{unit['seed']}"] = gains
    return known


def baselines(args, units: Path) -> dict:
    """Untuned, the strong constant per seed, the lookup and the oracle, each scored on HELD_OUT."""
    from baselines.rl.evaluate import ConstantGains, evaluate_predictor
    from baselines.rl.lookup import LookupGains

    held_out = scenarios(args.scenario, HELD_OUT)
    draws = range(args.eval_draws)

    def score(predictor, scenario_list=held_out):
        return evaluate_predictor(predictor, scenario_list, draws=draws, kind="reference")

    record = {"untuned": cached_unit(units, "untuned", lambda: score(ConstantGains(UNTUNED_GAINS, "untuned")))}

    def constant(seed):
        tuned = tune_constant([mix_scenario(args)], args.constant_tuner, args.constant_budget, seed,
                              also=FIXED_CANDIDATES, train_size=MIX_TRAIN_SIZE)
        return {"seed": seed, "tuned": tuned, "rows": score(ConstantGains(tuple(tuned["gains"]), "best-constant"))}

    record["constant"] = [cached_unit(units, f"constant-{seed}", lambda: constant(seed)) for seed in range(args.seeds)]
    known = best_known_candidates(record["constant"])
    grid = [[cached_unit(units, f"lookup-{i}-{j}", lambda: tune_constant(
        scenarios(args.scenario, [(c, p)]), args.constant_tuner, args.lookup_budget, 0, also=known))
        for j, p in enumerate(LOOKUP_PAYLOADS_KG)] for i, c in enumerate(LOOKUP_CLEARANCES_MM)]
    lookup = LookupGains(LOOKUP_CLEARANCES_MM, LOOKUP_PAYLOADS_KG, tuple(tuple(tuple(g["gains"]) for g in row)
                                                                       for row in grid))
    record["lookup"] = {"grid": grid, "rows": cached_unit(units, "lookup-scores", lambda: score(lookup))}

    def oracle(index):
        scenario = held_out[index]
        candidates = {**known, "lookup": tuple(lookup.gains_at(*HELD_OUT[index])[0])}
        tuned = tune_constant([scenario], args.constant_tuner, args.oracle_budget, 0, also=candidates)
        return {"tuned": tuned, "row": score(ConstantGains(tuple(tuned["gains"]), "oracle"), [scenario])[0]}

    record["oracle"] = [cached_unit(units, f"oracle-{index}", lambda: oracle(index)) for index in range(len(held_out))]
    return record


def train_unit(args, algo: str, kind: str, seed: int, start_gains, sigma: float, timesteps: int, out: Path,
               learning_rate: float) -> dict:
    """One training run from `start_gains` with exploration `sigma` and the optimiser's `learning_rate`;
    its best model (on the selection scenarios) scored on the held-out ones."""
    from baselines.rl.evaluate import ConstantGains, NormalizedPolicy, evaluate_predictor
    from baselines.rl.train import TrainConfig, train

    shutil.rmtree(out, ignore_errors=True)  # a run the last, interrupted study left unfinished
    if kind == "amortized":
        env_kwargs, mode, eval_every = mix_env(args), "tuning", args.eval_every
        selection = scenarios(args.scenario, SELECTION)
        scored = scenarios(args.scenario, HELD_OUT)
    else:
        env_kwargs = {"scenario": args.scenario, "scenario_set": "train", "segment_s": args.segment_s}
        mode, selection = "scheduling", [{"scenario": args.scenario, "segment_s": args.segment_s}]
        eval_every = args.scheduler_eval_every
        scored = [scheduler_scored(args)]
    config = TrainConfig(algo=algo, mode=mode, out=str(out), seed=seed, timesteps=timesteps, n_envs=args.n_envs,
                         env_kwargs=env_kwargs, eval_scenarios=selection, eval_draws=args.selection_draws,
                         eval_first_draw=SELECTION_FIRST_DRAW, eval_every=eval_every, start_gains=tuple(start_gains),
                         start_sigma=sigma, keep_best=True, progress=not args.no_progress,
                         hyperparams_overrides={"learning_rate": learning_rate})
    machine = machine_record(args.n_envs)
    summary = train(config)
    policy = NormalizedPolicy.load(out, which="best")
    rows = evaluate_predictor(policy, scored, seeds=(seed,), draws=range(args.eval_draws))
    # the start, scored here as well: policy and start then share the process and the CPU, so their paired
    # difference is the training's, with no CPU noise in it (the baseline units may have run elsewhere)
    start_rows = evaluate_predictor(ConstantGains(tuple(start_gains), "start"), scored, seeds=(seed,),
                                    draws=range(args.eval_draws), kind="reference")
    if seed == 0 and algo == SHIPPED_ALGO:
        # kept beside the runs now (the run folder need not outlive the session), copied into the
        # package at the end (`--ship-to`): writing tracked files mid-study would dirty the tree
        ship_policy(out, rows, Path(args.work) / "shipped" / SHIPPED[kind], kind)
    return {"algo": algo, "kind": kind, "seed": seed, "sigma": sigma, "learning_rate": learning_rate,
            "start_gains": list(start_gains),
            "summary": summary, "rows": rows, "start_rows": start_rows, "machine": machine}


def run_study(args) -> dict:
    """Every unit, in the order they run (each kept and resumed by `cached_unit`); the report's record."""
    from fj_gym.bench.runner import provenance

    work, units = Path(args.work), Path(args.units)
    source = provenance()
    if source.git_dirty and not args.toy:
        raise SystemExit("rl_study: the working tree has uncommitted changes; commit first (every unit names one "
                         "clean commit)")
    check_unit_settings(units, args, source.git_commit)
    work.mkdir(parents=True, exist_ok=True)
    record = {"args": vars(args), "baselines": baselines(args, units), "sweep": {}, "runs": []}
    starts = {"amortized": [c["tuned"]["gains"] for c in record["baselines"]["constant"]]}
    if "scheduler" in args.kinds:
        record["scheduler_untuned"] = cached_unit(units, "scheduler-untuned", lambda: scheduler_untuned(args))
        record["scheduler_constant"] = [cached_unit(units, f"scheduler-constant-{seed}",
                                                    lambda: scheduler_constant(args, seed)) for seed in range(args.seeds)]
        starts["scheduler"] = [c["tuned"]["gains"] for c in record["scheduler_constant"]]
    for algo in args.algos:
        for kind in args.kinds:
            if kind == "scheduler" and algo not in args.scheduler_algos:
                continue
            chosen = exploration_sweep(args, record, algo, kind, starts[kind][0], units, work)
            timesteps = args.amortized_timesteps if kind == "amortized" else args.scheduler_timesteps
            for seed in range(args.seeds):
                record["runs"].append(cached_unit(units, f"{kind}-{algo}-{seed}", lambda: train_unit(
                    args, algo, kind, seed, starts[kind][seed], chosen["sigma"], timesteps,
                    work / f"{kind}-{algo}-{seed}", chosen["learning_rate"])))
    cpus = units / "cpus.json"
    record["cpus"] = json.loads(cpus.read_text()) if cpus.exists() else {}
    return record


def base_learning_rate(algo: str, kind: str) -> float:
    """The optimiser's learning rate in the algorithm's YAML for that kind (baselines/rl/hyperparams)."""
    from baselines.rl.train import load_hyperparams

    return float(load_hyperparams(algo, "tuning" if kind == "amortized" else "scheduling")["learning_rate"])


def sweep_order(run: dict) -> tuple:
    """Best selection J first; then, where several runs kept their start (t = 0, the same J), the mean
    selection J of the curve after t = 0: the setting whose training moves the policy least far from
    where it is good."""
    curve = run["summary"]["learning_curve"]
    after_start = [point["val_cost"] for point in curve[1:]] or [curve[0]["val_cost"]]
    return run["summary"]["best_selection_cost"], float(np.mean(after_start))


def exploration_sweep(args, record: dict, algo: str, kind: str, start_gains, units: Path, work: Path) -> dict:
    """One training run (seed SWEEP_SEED, from seed 0's start) per σ and learning-rate scale of the
    kind's sweep, kept in record["sweep"]; the run first in `sweep_order`. The scheduler sweeps its own,
    smaller scales: a per-segment σ of 0.1 already costs tens of J in one episode
    (baselines/rl/hyperparams/ppo.yml). The learning rate is swept because Adam's step does not shrink
    with a noisy gradient: at the YAML's rate the policy's mean walks away from the start."""
    sigmas, timesteps = ((args.sigmas, args.sweep_timesteps) if kind == "amortized"
                         else (args.scheduler_sigmas, args.scheduler_sweep_timesteps))
    label = algo if kind == "amortized" else f"scheduler-{algo}"  # the amortized units keep their names
    base = base_learning_rate(algo, kind)
    sweep = []
    for sigma in sigmas:
        for learning_rate in (float(f"{base * scale:.6g}") for scale in args.lr_scales):
            name = f"sweep-{label}-{sigma:g}-lr{learning_rate:g}"
            sweep.append(cached_unit(units, name, lambda: train_unit(
                args, algo, kind, SWEEP_SEED, start_gains, sigma, timesteps, work / name, learning_rate)))
    record["sweep"][f"{algo} ({kind})"] = sweep
    return min(sweep, key=sweep_order)


def scheduler_constant(args, seed: int) -> dict:
    """The best constant of the scheduler's own scenario (same tuner and budget), scored like the scheduler."""
    from baselines.rl.evaluate import ConstantGains, evaluate_predictor

    tuned = tune_constant([{"scenario": args.scenario}], args.constant_tuner, args.constant_budget, seed,
                          also=FIXED_CANDIDATES)
    rows = evaluate_predictor(ConstantGains(tuple(tuned["gains"]), "best-constant"), [scheduler_scored(args)],
                              draws=range(args.eval_draws), kind="reference")
    return {"seed": seed, "tuned": tuned, "rows": rows}


def scheduler_untuned(args) -> dict:
    """No PID, scored like the scheduler: measured, not assumed 1 (barrier violations add to J)."""
    from baselines.rl.evaluate import ConstantGains, evaluate_predictor

    return {"rows": evaluate_predictor(ConstantGains(UNTUNED_GAINS, "untuned"), [scheduler_scored(args)],
                                       draws=range(args.eval_draws), kind="reference")}


def ship_policy(run_dir: Path, rows: list[dict], target: Path, kind: str) -> None:
    """Copy a run's best model (training seed 0, fixed in advance, not the best seed) and its
    observation statistics to ``target``, with a README of its held-out scores."""
    shutil.rmtree(target, ignore_errors=True)
    target.mkdir(parents=True)
    shutil.copy2(run_dir / "best_model.zip", target / "model.zip")
    if (run_dir / "best_vecnormalize.pkl").exists():
        shutil.copy2(run_dir / "best_vecnormalize.pkl", target / "vecnormalize.pkl")
    shutil.copy2(run_dir / "summary.json", target / "summary.json")
    lines = [f"# Shipped {SHIPPED_ALGO.upper()} policy: {kind}", "",
             "Rebuilt by `NUMBA_NUM_THREADS=2 python scripts/rl_study.py` (training seed 0, fixed in advance; its "
             "best model on the selection scenarios; the other seeds are in results/rl.md). Load and evaluate: "
             "docs/rl.md.", "", "| held-out scenario | J (mean over draws) | SE |", "|---|---|---|"]
    lines += [f"| {row['scenario']} | {row['val_cost']:.4f} | {row['val_se']:.4f} |" for row in rows]
    (target / "README.md").write_text("\n".join(lines) + "\n")


# ------------------------------------------------------------------ statistics
def seed_costs(rows_per_seed) -> np.ndarray:
    """Per seed, the mean over its scenarios' rows of the validated J."""
    return np.array([np.mean([row["val_cost"] for row in rows]) for rows in rows_per_seed], dtype=float)


def paired_verdict(policy: np.ndarray, baseline: np.ndarray) -> dict:
    """The mean paired difference policy − baseline over seeds, its bootstrap CI and the verdict."""
    from fj_gym.bench import stats

    difference = np.asarray(policy, float) - np.asarray(baseline, float)
    low, high = stats.bootstrap_ci(difference, np.mean)
    verdict = "better" if high < 0 else "worse" if low > 0 else "tie"
    return {"difference": float(difference.mean()), "ci": (low, high), "verdict": verdict}


def iqm_ci(values) -> str:
    from fj_gym.bench import stats

    low, high = stats.bootstrap_ci(values, stats.iqm)
    return f"{float(stats.iqm(values)):.4f} [{low:.4f}, {high:.4f}]"


def learning_curves(runs) -> tuple:
    """(timesteps, (seeds, points) selection J) of runs whose curves share their timesteps (t = 0 first)."""
    curves = [run["summary"]["learning_curve"] for run in runs]
    length = min(len(curve) for curve in curves)
    steps = np.array([point["timesteps"] for point in curves[0][:length]])
    return steps, np.array([[point["val_cost"] for point in curve[:length]] for curve in curves])


def flatness_line(runs) -> str:
    """Has the learning curve flattened? The per-seed change of selection J over the second half of
    training, its mean and bootstrap CI over seeds: a CI that holds 0 is flat within the noise."""
    from fj_gym.bench import stats

    steps, values = learning_curves(runs)
    if len(steps) < 3:
        return "Learning curve: too few points to tell whether it flattened."
    half = int(np.argmin(np.abs(steps - steps[-1] / 2)))
    change = values[:, -1] - values[:, half]
    low, high = stats.bootstrap_ci(change, np.mean)
    state = ("flat within the noise" if low <= 0 <= high else "still falling: more steps could lower it"
             if high < 0 else "rising: the kept best model is earlier")
    return (f"Learning curve (selection J, IQM over seeds): {stats.iqm(values[:, 0]):.4f} at t = 0, "
            f"{stats.iqm(values[:, half]):.4f} at {steps[half]:,} steps, {stats.iqm(values[:, -1]):.4f} at "
            f"{steps[-1]:,}; over the second half J moves by {change.mean():+.4f} [{low:+.4f}, {high:+.4f}]: {state}.")


def throughput(runs) -> str:
    """Median training throughput: env steps and closed-loop episodes per second of training wall
    (`fj-train`'s summary: the learning curve's scoring left out)."""
    steps = [run["summary"]["throughput"]["env_steps_per_s"] for run in runs]
    episodes = [run["summary"]["throughput"]["episodes_per_s"] for run in runs]
    return f"{np.median(steps):.2f} env steps/s, {np.median(episodes):.2f} episodes/s"


# ------------------------------------------------------------------ reporting
def verdict_cell(policy, baseline) -> str:
    result = paired_verdict(policy, baseline)
    low, high = result["ci"]
    return f"{result['verdict']}, Δ {result['difference']:+.4f} [{low:+.4f}, {high:+.4f}]"


def baseline_lines(record: dict, args) -> list:
    base = record["baselines"]
    lines = ["## Baselines on the held-out scenarios", "",
             f"Mean J over the first {args['eval_draws']} validation draws of each scenario (± SE over draws; the "
             "constant: IQM over seeds [95% CI]).", "",
             "| scenario | untuned | strong constant | lookup | oracle |", "|---|---|---|---|---|"]
    for index, pair in enumerate(HELD_OUT):
        untuned = base["untuned"][index]
        constant = [c["rows"][index]["val_cost"] for c in base["constant"]]
        lookup, oracle = base["lookup"]["rows"][index], base["oracle"][index]["row"]
        lines.append(f"| c = {pair[0]} mm, m = {pair[1]} kg | {untuned['val_cost']:.4f} | {iqm_ci(constant)} "
                     f"| {lookup['val_cost']:.4f} ± {lookup['val_se']:.4f} | {oracle['val_cost']:.4f} ± "
                     f"{oracle['val_se']:.4f} |")
    def kept(units):
        return ", ".join(unit["source"] for unit in units)

    grid = [point for row in base["lookup"]["grid"] for point in row]
    lines += ["", f"Strong constant: {args['constant_tuner']}, {args['constant_budget']} evaluations of the mean "
              f"training J over the training mix, per seed (kept: {kept(c['tuned'] for c in base['constant'])}); "
              f"lookup: {args['constant_tuner']} with {args['lookup_budget']} evaluations at each of the "
              f"{len(LOOKUP_CLEARANCES_MM)} × {len(LOOKUP_PAYLOADS_KG)} grid points (clearance "
              f"{LOOKUP_CLEARANCES_MM} mm × payload {LOOKUP_PAYLOADS_KG} kg), interpolated (kept: {kept(grid)}); "
              f"oracle: {args['oracle_budget']} evaluations on each held-out scenario's own training draws (kept: "
              f"{kept(o['tuned'] for o in base['oracle'])}). Every search starts at the untuned gains; each grid "
              "point and oracle keeps the best, on its training draws, of its incumbent and every gain vector "
              "already known (no PID, the paper's, each seed's constant; the oracle also the lookup's).", ""]
    return lines


def policy_lines(record: dict, args, algo: str) -> list:
    base = record["baselines"]
    runs = sorted((r for r in record["runs"] if r["algo"] == algo and r["kind"] == "amortized"),
                  key=lambda r: r["seed"])
    if not runs:
        return []
    policy = seed_costs([run["rows"] for run in runs])
    constant = seed_costs([run["start_rows"] for run in runs])  # scored in the run's own process
    fixed = {name: np.full(len(runs), np.mean([row["val_cost"] for row in rows]))
             for name, rows in (("untuned", base["untuned"]), ("lookup", base["lookup"]["rows"]),
                                ("oracle", [o["row"] for o in base["oracle"]]))}
    below_start = sum(p > c for p, c in zip(policy, constant))
    return [f"## Amortized {algo.upper()} policy", "",
            f"{len(runs)} seeds, {runs[0]['summary']['timesteps']:,} steps each, from its seed's strong constant "
            f"with exploration σ = {runs[0]['sigma']:g} and learning rate {runs[0]['learning_rate']:g} (the sweep "
            "below); its best model on the selection scenarios "
            f"scored on the held-out ones. Mean J over the four held-out scenarios: IQM over seeds {iqm_ci(policy)}.", "",
            "| against | per-seed paired difference (policy − baseline): verdict, mean [95% CI] |", "|---|---|",
            f"| (a) untuned | {verdict_cell(policy, fixed['untuned'])} |",
            f"| (b) strong constant (its own start) | {verdict_cell(policy, constant)} |",
            f"| (c) lookup | {verdict_cell(policy, fixed['lookup'])} |",
            f"| (d) oracle (distance) | {verdict_cell(policy, fixed['oracle'])} |", "",
            "(b) is the run's start scored in the run's own process, on the same draws and CPU. "
            f"Seeds that end worse than their start on the held-out scenarios: {below_start} of {len(runs)}. "
            f"Training throughput: {throughput(runs)}.", "", flatness_line(runs), ""]


def sweep_lines(record: dict) -> list:
    lines = ["## Exploration sweep", "",
             f"One seed ({SWEEP_SEED}) per σ and learning rate, from seed 0's constant; best selection J (t = 0 is "
             "the start) and the curve's mean selection J after t = 0. The seeds train with the first row in that "
             "order (**bold**).", "",
             "| algorithm | σ | learning rate | best selection J | at step | start (t = 0) | mean J after t = 0 |",
             "|---|---|---|---|---|---|---|"]
    notes = []
    for label, sweep in record["sweep"].items():
        chosen = min(sweep, key=sweep_order)
        for run in sweep:
            summary, mark = run["summary"], "**" if run is chosen else ""
            lines.append(f"| {label} | {mark}{run['sigma']:g}{mark} | {mark}{run['learning_rate']:g}{mark} | "
                         f"{summary['best_selection_cost']:.4f} | {summary['best_timesteps']:,} | "
                         f"{summary['learning_curve'][0]['val_cost']:.4f} | {sweep_order(run)[1]:.4f} |")
        if all(run["summary"]["best_timesteps"] == 0 for run in sweep):
            notes.append(f"{label}: **no setting of the sweep found a model better than its start** on the "
                         "selection draws; the seeds' settings are those whose curve stays closest to the start "
                         "(the mean after t = 0).")
    return lines + [""] + [f"- {note}" for note in notes] + ([""] if notes else [])


def scheduler_lines(record: dict, args) -> list:
    runs = sorted((r for r in record["runs"] if r["kind"] == "scheduler"), key=lambda r: (r["algo"], r["seed"]))
    if not runs:
        return []
    lines = ["## Gain scheduler", "",
             f"Gains every {args['segment_s']} s, trained on `{args['scenario']}`'s training draws from the seed's "
             f"best constant of `{args['scenario']}` ({args['constant_tuner']}, {args['constant_budget']} evaluations); "
             f"best model on validation draws {SELECTION_FIRST_DRAW}-{SELECTION_FIRST_DRAW + args['selection_draws'] - 1}, "
             f"scored on draws 0-{args['eval_draws'] - 1}; exploration σ = {runs[0]['sigma']:g}, learning rate "
             f"{runs[0]['learning_rate']:g} (its sweep above). "
             "Untuned is measured in scheduling mode on the same draws.", "",
             "| algorithm | IQM J [95% CI] | vs untuned | vs its constant (start) | throughput |", "|---|---|---|---|---|"]
    for algo in sorted({r["algo"] for r in runs}):
        mine = [r for r in runs if r["algo"] == algo]
        policy = seed_costs([r["rows"] for r in mine])
        constant = seed_costs([r["start_rows"] for r in mine])  # scored in the run's own process
        untuned = np.full(len(mine), seed_costs([record["scheduler_untuned"]["rows"]])[0])
        lines.append(f"| {algo} | {iqm_ci(policy)} | {verdict_cell(policy, untuned)} | "
                     f"{verdict_cell(policy, constant)} | {throughput(mine)} |")
    for algo in sorted({r["algo"] for r in runs}):
        lines += ["", f"{algo.upper()}: " + flatness_line([r for r in runs if r["algo"] == algo])]
    return lines + [""]


def write_report(record: dict, out: Path, png_name: str) -> Path:
    from fj_gym.bench.runner import provenance

    args = record["args"]
    lines = ["# RL on FlexJointClearance-v0: does a policy beat the gains it starts at?", "",
             f"Rebuilt by `NUMBA_NUM_THREADS=2 python scripts/rl_study.py --seeds {args['seeds']}` (resumes from "
             f"`results/rl_units/`); every unit from commit {provenance().git_commit}. J = 1 is untuned, lower is "
             "better. Verdicts: the 95% percentile-bootstrap CI of the mean per-seed paired difference; a CI that "
             "contains 0 is a tie. IQM: interquartile mean over seeds (rliable).", ""]
    lines += cpu_lines(record.get("cpus", {}))
    lines += baseline_lines(record, args)
    for algo in args["algos"]:
        lines += policy_lines(record, args, algo)
    lines += sweep_lines(record) + scheduler_lines(record, args)
    lines += ["## Shipped policies and the budgeted tuner", "",
              f"Training seed 0 of {SHIPPED_ALGO.upper()} (fixed in advance, not the best seed), its best model: "
              "`baselines/rl/policies/ppo-amortized` and `ppo-scheduler`, each with a README of its held-out scores; "
              "docs/rl.md loads and evaluates them in one line. `ppo-tuner`, RL as a budgeted tuner, is in the fj-bench "
              "tables beside the other tuners (`results/bench/paper/summary.md`).", ""]
    lines += ["## Learning curves", "",
              "Selection J of the deterministic policy from t = 0 (its start, the constant) every "
              f"{args['eval_every']:,} steps: IQM over seeds and the range.", "", f"![learning curves]({png_name})", ""]
    path = out / "rl.md"
    path.write_text("\n".join(lines))
    return path


def cpu_lines(cpus: dict) -> list:
    """Which CPUs the units ran on (`units/cpus.json`); a warning where there are several."""
    counts = Counter(cpus.values())
    listed = ", ".join(f"{cpu} ({count} units)" for cpu, count in sorted(counts.items()))
    if len(counts) <= 1:
        return [f"Every unit ran on one kind of CPU: {listed or 'not recorded'}.", ""]
    return [f"**Mixed CPUs**: the units ran on {len(counts)} kinds of CPU: {listed}. Numba compiles for the host, "
            "and the contact grows last-bit differences into per-draw J differences of up to a few percent. Each "
            "policy's verdict against its start pairs it with the start scored in its own unit (one process, one "
            "CPU); the other baselines come from their own units and carry that noise.", ""]


def plot_curves(record: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fj_gym.bench import stats

    kinds = sorted({r["kind"] for r in record["runs"]})
    figure, axes = plt.subplots(1, max(1, len(kinds)), figsize=(5.5 * max(1, len(kinds)), 4), squeeze=False)
    for axis, kind in zip(axes[0], kinds):
        for algo in sorted({r["algo"] for r in record["runs"] if r["kind"] == kind}):
            steps, values = learning_curves([r for r in record["runs"] if r["kind"] == kind and r["algo"] == algo])
            (line,) = axis.plot(steps, stats.iqm(values, axis=0), marker=".", label=f"{algo} (IQM of {len(values)})")
            axis.fill_between(steps, values.min(axis=0), values.max(axis=0), color=line.get_color(), alpha=0.2)
        axis.set(xlabel="timesteps", ylabel="selection J", title=f"{kind} (t = 0: the start)")
        axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--algos", default="ppo,sac", help="comma-separated SB3 algorithms (ppo, sac, td3)")
    parser.add_argument("--scheduler-algos", default="ppo")
    parser.add_argument("--kinds", default="amortized,scheduler")
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--amortized-timesteps", type=int, default=8_192)
    parser.add_argument("--amortized-draws", type=int, default=256)
    parser.add_argument("--scheduler-timesteps", type=int, default=50_000)
    parser.add_argument("--sweep-timesteps", type=int, default=4_096)
    parser.add_argument("--sigmas", default="0.02,0.05,0.15", help="exploration scales of the amortized sweep")
    parser.add_argument("--lr-scales", default="1,0.1",
                        help="learning rates of every sweep, as multiples of the algorithm's YAML rate")
    parser.add_argument("--scheduler-sigmas", default="0.02,0.05,0.1", help="exploration scales of the scheduler's sweep")
    parser.add_argument("--scheduler-sweep-timesteps", type=int, default=16_384)
    parser.add_argument("--segment-s", type=float, default=0.1)
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--constant-tuner", default="cmaes")
    parser.add_argument("--constant-budget", type=int, default=200)
    parser.add_argument("--lookup-budget", type=int, default=100)
    parser.add_argument("--oracle-budget", type=int, default=200)
    parser.add_argument("--eval-draws", type=int, default=48)
    parser.add_argument("--selection-draws", type=int, default=16)
    parser.add_argument("--eval-every", type=int, default=512, help="learning-curve step of the amortized runs")
    parser.add_argument("--scheduler-eval-every", type=int, default=2_048,
                        help="learning-curve step of the scheduler (a point costs --selection-draws episodes)")
    parser.add_argument("--out", default=str(ROOT / "results"))
    parser.add_argument("--work", default=str(ROOT / "runs" / "rl-study"))
    parser.add_argument("--units", default=None, help="finished units' JSON (default: <--out>/rl_units)")
    parser.add_argument("--ship-to", default=str(DEFAULT_SHIP_TO),
                        help="where the shipped policies (PPO seed 0, its best model) are copied at the end")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--toy", action="store_true", help="tiny sizes on `short`: checks the pipeline only")
    return parser


def parse_args(argv=None):
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.toy:
        args.seeds, args.scenario, args.amortized_timesteps, args.scheduler_timesteps = 2, "short", 32, 32
        args.sweep_timesteps, args.n_envs, args.eval_draws, args.selection_draws, args.eval_every = 16, 4, 2, 2, 16
        args.constant_budget, args.lookup_budget, args.oracle_budget, args.amortized_draws = 3, 2, 2, 8
        args.scheduler_sweep_timesteps, args.scheduler_eval_every = 16, 16
    args.algos = [name for name in args.algos.split(",") if name]
    args.scheduler_algos = [name for name in args.scheduler_algos.split(",") if name]
    args.kinds = [name for name in args.kinds.split(",") if name]
    for name in ("sigmas", "scheduler_sigmas", "lr_scales"):
        text = getattr(args, name)
        try:
            values = [float(value) for value in text.split(",") if value]
        except ValueError:
            parser.error(f"--{name.replace('_', '-')}: expected comma-separated numbers, got {text!r}")
        if not values or min(values) <= 0:
            parser.error(f"--{name.replace('_', '-')}: expected positive numbers, got {text!r}")
        setattr(args, name, values)
    for name, values, allowed in (("--algos", args.algos, ("ppo", "sac", "td3")),
                                  ("--scheduler-algos", args.scheduler_algos, ("ppo", "sac", "td3")),
                                  ("--kinds", args.kinds, ("amortized", "scheduler"))):
        unknown = sorted(set(values) - set(allowed))
        if unknown or not values and name != "--scheduler-algos":
            parser.error(f"{name}: expected some of {', '.join(allowed)}, got {','.join(values) or 'none'}")
    for name in ("seeds", "constant_budget", "lookup_budget", "oracle_budget", "eval_draws", "selection_draws",
                 "scheduler_sweep_timesteps", "scheduler_eval_every"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')}: expected an integer >= 1, got {getattr(args, name)}")
    if args.eval_draws > SELECTION_FIRST_DRAW:
        parser.error(f"--eval-draws: at most {SELECTION_FIRST_DRAW} (the selection draws start there), "
                     f"got {args.eval_draws}")
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    args.units = args.units or str(out / "rl_units")
    started = time.perf_counter()
    record = run_study(args)
    png = out / "rl_learning_curves.png"
    plot_curves(record, png)
    report = write_report(record, out, png.name)
    shipped = Path(args.work) / "shipped"
    if not args.toy and shipped.is_dir():
        for folder in sorted(shipped.iterdir()):
            shutil.copytree(folder, Path(args.ship_to) / folder.name, dirs_exist_ok=True)
    print(f"wrote {report} and {png} in {(time.perf_counter() - started) / 60:.1f} min")
    return 0


if __name__ == "__main__":
    sys.exit(main())
