"""scripts/rl_study.py: units kept and resumed, settings and commit checked, seed-aware verdicts, the report."""
import argparse
import json

import numpy as np
import pytest

from conftest import load_script


@pytest.fixture(scope="module")
def rl_study():
    return load_script("rl_study")


def test_a_finished_unit_is_not_computed_again(rl_study, tmp_path):
    calls = []

    def compute():
        calls.append(1)
        return {"value": 1.5}

    first = rl_study.cached_unit(tmp_path, "unit", compute)
    second = rl_study.cached_unit(tmp_path, "unit", compute)
    assert first == second == {"value": 1.5}
    assert len(calls) == 1
    assert not list(tmp_path.glob("*.tmp")) and (tmp_path / "unit.json").exists()


def test_a_units_folder_refuses_other_settings_and_another_commit(rl_study, tmp_path):
    args = rl_study.parse_args([])
    rl_study.check_unit_settings(tmp_path, args, "a" * 40)
    rl_study.check_unit_settings(tmp_path, args, "a" * 40)  # same settings: resumes
    changed = argparse.Namespace(**dict(vars(args), constant_budget=args.constant_budget + 1))
    with pytest.raises(SystemExit, match="constant_budget"):
        rl_study.check_unit_settings(tmp_path, changed, "a" * 40)
    with pytest.raises(SystemExit, match="git_commit"):
        rl_study.check_unit_settings(tmp_path, args, "b" * 40)


@pytest.mark.parametrize("argv, message", [
    (["--algos", "dqn"], "--algos: expected some of ppo, sac, td3"),
    (["--sigmas", "0.1,x"], "--sigmas: expected comma-separated numbers"),
    (["--sigmas", "0"], "--sigmas: expected positive numbers"),
    (["--constant-budget", "0"], "--constant-budget: expected an integer >= 1"),
    (["--scheduler-sigmas", "0.05,-1"], "--scheduler-sigmas: expected positive numbers"),
    (["--lr-scales", "1,0"], "--lr-scales: expected positive numbers"),
    (["--eval-draws", "49"], "--eval-draws: at most 48 (the selection draws start there)")])
def test_bad_arguments_are_named(rl_study, capsys, argv, message):
    with pytest.raises(SystemExit) as exit_info:
        rl_study.parse_args(argv)
    assert exit_info.value.code == 2 and message in capsys.readouterr().err


def test_the_verdict_comes_from_the_paired_per_seed_difference(rl_study):
    baseline = np.array([1.0, 1.1, 0.9, 1.05, 0.95])  # seeds differ a lot, the difference does not
    assert rl_study.paired_verdict(baseline - 0.02, baseline)["verdict"] == "better"
    assert rl_study.paired_verdict(baseline + 0.02, baseline)["verdict"] == "worse"
    noisy = baseline + np.array([0.05, -0.04, 0.03, -0.05, 0.01])
    assert rl_study.paired_verdict(noisy, baseline)["verdict"] == "tie"


def _rows(cost, n=4):
    return [{"scenario": f"scenario {i}", "val_cost": cost, "val_se": 0.01} for i in range(n)]


def synthetic_record(rl_study, policy_cost: float) -> dict:
    """A finished study's record with made-up costs: the constant 0.95, lookup 0.93, oracle 0.9."""
    args = vars(rl_study.parse_args(["--seeds", "5", "--algos", "ppo", "--sigmas", "0.1,0.3"]))
    curve = [{"timesteps": step, "val_cost": 0.95 if step == 0 else policy_cost} for step in (0, 512, 1024, 1536)]

    def summary(best):
        return {"timesteps": 1024, "train_wall_s": 100.0, "learning_curve": curve, "best_selection_cost": best,
                "best_timesteps": 512, "throughput": {"env_steps_per_s": 10.24, "episodes_per_s": 10.24}}

    constants = [{"seed": s, "tuned": {"source": "tuner", "gains": [1.0, 2.0, 3.0]}, "rows": _rows(0.95 + 0.01 * s)}
                 for s in range(5)]
    runs = [{"algo": "ppo", "kind": kind, "seed": s, "sigma": 0.1, "learning_rate": 3e-4,
             "summary": summary(policy_cost),
             "rows": _rows(policy_cost + 0.01 * s, 4 if kind == "amortized" else 1),
             "start_rows": _rows(0.95 + 0.01 * s, 4 if kind == "amortized" else 1)}
            for kind in ("amortized", "scheduler") for s in range(5)]
    return {"args": args, "runs": runs, "cpus": {"untuned": "znver4", "amortized-ppo-0": "znver4"},
            "baselines": {"untuned": _rows(1.0), "constant": constants,
                          "lookup": {"rows": _rows(0.93), "grid": [[{"source": "tuner"}, {"source": "no-pid"}]] * 2},
                          "oracle": [{"row": row, "tuned": {"source": "constant-1"}} for row in _rows(0.9)]},
            "sweep": {"ppo (amortized)": [{"sigma": 0.1, "learning_rate": 3e-4, "summary": summary(policy_cost)},
                                          {"sigma": 0.3, "learning_rate": 3e-4,
                                           "summary": summary(policy_cost + 0.1)}]},
            "scheduler_untuned": {"rows": _rows(1.02, 1)},
            "scheduler_constant": [{"rows": _rows(0.95 + 0.01 * s, 1)} for s in range(5)]}


@pytest.mark.parametrize("policy_cost, against_constant, against_lookup", [
    (0.85, "better", "better"), (0.94, "better", "worse"), (1.1, "worse", "worse")])
def test_the_report_answers_each_baseline_from_the_paired_ci(rl_study, tmp_path, policy_cost, against_constant,
                                                              against_lookup):
    record = synthetic_record(rl_study, policy_cost)
    text = rl_study.write_report(record, tmp_path, "curves.png").read_text()
    assert f"| (b) strong constant (its own start) | {against_constant}, " in text
    assert f"| (c) lookup | {against_lookup}, " in text
    assert "| (a) untuned | better, " in text or policy_cost > 1.0
    worse_seeds = 5 if policy_cost > 0.95 else 0
    assert f"Seeds that end worse than their start on the held-out scenarios: {worse_seeds} of 5" in text
    assert "| ppo (amortized) | **0.1** | **0.0003** |" in text and "| ppo (amortized) | 0.3 | 0.0003 |" in text
    assert "## Gain scheduler" in text and "env steps/s" in text and "learning rate 0.0003" in text
    assert "no setting of the sweep found a model better than its start" not in text
    assert "over the second half J moves by" in text
    assert "Every unit ran on one kind of CPU: znver4 (2 units)." in text
    assert "interpolated (kept: tuner, no-pid, tuner, no-pid)" in text and "(kept: constant-1, constant-1" in text
    rl_study.plot_curves(record, tmp_path / "curves.png")
    assert (tmp_path / "curves.png").stat().st_size > 0


def test_units_of_two_cpus_are_flagged(rl_study):
    assert "**Mixed CPUs**: the units ran on 2 kinds of CPU: znver3 (1 units), znver4 (2 units)" in "\n".join(
        rl_study.cpu_lines({"untuned": "znver4", "constant-0": "znver3", "amortized-ppo-0": "znver4"}))


def test_a_kept_unit_notes_its_cpu(rl_study, tmp_path):
    from fj_gym.bench.runner import host_cpu

    rl_study.cached_unit(tmp_path, "unit", lambda: {"value": 1.0})
    assert json.loads((tmp_path / "cpus.json").read_text()) == {"unit": host_cpu()}


def test_a_unit_with_a_failed_evaluation_is_not_kept(rl_study, tmp_path):
    def compute():
        return {"rows": [{"val_cost": 0.9}, {"scenario": "x", "error": "ValueError: boom"}]}

    with pytest.raises(RuntimeError, match="unit bad has failed evaluations: ValueError: boom"):
        rl_study.cached_unit(tmp_path, "bad", compute)
    assert not (tmp_path / "bad.json").exists()


def test_the_mix_draws_one_clearance_for_every_joint_of_the_held_out_range(rl_study):
    from fj_gym.task.scenario import make_scenario
    from fj_gym.task.scenario_sets import scenario_set

    args = rl_study.parse_args([])
    mix = rl_study.mix_scenario(args)
    draws = scenario_set(make_scenario(args.scenario), "train", 64, ranges=mix["randomize"])
    means = np.array([d.clearance_mm.mean() for d in draws])
    spread = np.array([d.clearance_mm.max() / max(d.clearance_mm.min(), 1e-12) for d in draws])
    low, high = rl_study.MIX_CLEARANCE_MM
    assert np.all(spread <= 1.2 / 0.8 + 1e-9)  # one clearance, times the set's +-20% per-joint jitter
    clearances = [pair[0] for pair in rl_study.HELD_OUT + rl_study.SELECTION]
    assert means.min() < min(clearances) and means.max() > max(clearances)  # the mix covers them
    assert 0.8 * low <= means.min() and means.max() <= 1.2 * high


def test_selection_and_scored_draws_never_meet(rl_study):
    args = rl_study.parse_args([])
    assert args.eval_draws <= rl_study.SELECTION_FIRST_DRAW


def test_the_flatness_line_tells_a_falling_curve_from_a_flat_one(rl_study):
    def runs(slope):
        return [{"summary": {"learning_curve": [{"timesteps": t, "val_cost": 1.0 + slope * t / 1000 + 0.001 * seed}
                                                for t in range(0, 4096 + 1, 512)]}} for seed in range(5)]

    assert "still falling" in rl_study.flatness_line(runs(-0.01))
    assert "flat within the noise" in rl_study.flatness_line(runs(0.0))


def test_every_tuned_baseline_is_also_scored_at_every_gain_vector_the_study_already_knows(rl_study, tmp_path,
                                                                                          monkeypatch):
    import baselines.rl.evaluate as evaluate

    calls = []

    def tune_constant(env_list, tuner, budget, seed, also=None, train_size=None):
        calls.append(also)
        gains = [-1.0 - seed, 0.5, 10.0] if len(calls) == 1 else [0.0, 0.0, 0.0]  # seed 0 finds, seed 1 keeps no PID
        return {"source": "tuner", "gains": gains, "train_cost": 0.9, "evaluations": budget, "wall_s": 0.0}

    monkeypatch.setattr(rl_study, "tune_constant", tune_constant)
    monkeypatch.setattr(evaluate, "evaluate_predictor", lambda predictor, scenarios, **kwargs: [
        {"scenario": str(s), "val_cost": 1.0, "val_se": 0.0} for s in scenarios])
    args = rl_study.parse_args(["--seeds", "2"])
    rl_study.baselines(args, tmp_path)
    lookup_points = len(rl_study.LOOKUP_CLEARANCES_MM) * len(rl_study.LOOKUP_PAYLOADS_KG)
    assert len(calls) == 2 + lookup_points + len(rl_study.HELD_OUT)  # constants, grid points, oracles
    constants, grid, oracles = calls[:2], calls[2:2 + lookup_points], calls[2 + lookup_points:]
    assert all(also == rl_study.FIXED_CANDIDATES for also in constants)
    known = {**rl_study.FIXED_CANDIDATES, "constant-0": (-1.0, 0.5, 10.0)}  # seed 1's no PID is there already
    assert all(also == known for also in grid)
    for also in oracles:  # and the lookup's gains at the oracle's scenario (every grid point: no PID here)
        assert also == {**known, "lookup": (0.0, 0.0, 0.0)}


def test_the_constant_searches_start_at_the_untuned_gains(rl_study, monkeypatch):
    import optimizers

    made = []
    real_make = optimizers.make
    monkeypatch.setattr(optimizers, "make", lambda *a, **k: made.append(k) or real_make(*a, **k))
    tuned = rl_study.tune_constant([{"scenario": "short"}], "cmaes", 2, 0)
    assert tuned["evaluations"] == 2
    assert made[0]["x0"].tolist() == [0.5, 0.5, 0.5]  # no PID, the centre of the paper's box, in unit coordinates
    assert made[0]["sigma0"] == rl_study.START_SIGMA0
    assert rl_study.start_settings("random", None, rl_study.UNTUNED_GAINS) == {}


def _sweep_run(sigma, curve_costs, best_at=0):
    curve = [{"timesteps": 512 * i, "val_cost": cost} for i, cost in enumerate(curve_costs)]
    return {"sigma": sigma, "learning_rate": 3e-4,
            "summary": {"learning_curve": curve, "best_timesteps": 512 * best_at,
                        "best_selection_cost": curve_costs[best_at]}}


def test_the_sweep_picks_the_best_model_then_the_curve_that_stays_closest(rl_study):
    improving = _sweep_run(0.3, [0.9, 1.2, 0.85], best_at=2)
    kept_a, kept_b = _sweep_run(0.05, [0.9, 1.1, 1.05]), _sweep_run(0.02, [0.9, 0.95, 0.92])
    assert min([kept_a, improving, kept_b], key=rl_study.sweep_order) is improving
    assert min([kept_a, kept_b], key=rl_study.sweep_order) is kept_b  # ties broken by the curve, not list order


def test_the_report_says_when_no_setting_of_the_sweep_left_its_start(rl_study, tmp_path):
    record = synthetic_record(rl_study, 1.1)
    record["sweep"] = {"ppo (amortized)": [_sweep_run(0.05, [0.9, 1.1, 1.05]), _sweep_run(0.02, [0.9, 0.95, 0.92])]}
    text = rl_study.write_report(record, tmp_path, "curves.png").read_text()
    assert "ppo (amortized): **no setting of the sweep found a model better than its start**" in text
    assert "| ppo (amortized) | **0.02** | **0.0003** | 0.9000 | 0 | 0.9000 | 0.9350 |" in text
