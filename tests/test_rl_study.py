"""scripts/rl_study.py keeps each finished unit and resumes; a folder refuses other settings."""
from __future__ import annotations

import argparse

import pytest
from conftest import load_script


@pytest.fixture(scope="module")
def rl_study():
    return load_script("rl_study")


def test_a_finished_unit_is_not_computed_again(rl_study, tmp_path):
    calls = []

    def compute():
        calls.append(1)
        return {"cost": 0.5, "gains": (1.0, 2.0)}

    first = rl_study.cached_unit(tmp_path, "unit", compute)
    second = rl_study.cached_unit(tmp_path, "unit", compute)
    assert first == second == {"cost": 0.5, "gains": [1.0, 2.0]}
    assert len(calls) == 1
    assert not list(tmp_path.glob("*.tmp")) and (tmp_path / "unit.json").exists()


def test_a_units_folder_refuses_other_settings(rl_study, tmp_path):
    args = rl_study.build_parser().parse_args([])
    rl_study.check_unit_settings(tmp_path, args)
    rl_study.check_unit_settings(tmp_path, args)  # same settings: resumes
    changed = argparse.Namespace(**dict(vars(args), tuner_budget=args.tuner_budget + 1))
    with pytest.raises(SystemExit, match="tuner_budget"):
        rl_study.check_unit_settings(tmp_path, changed)


def synthetic_record(rl_study, policy_cost: float) -> dict:
    """A finished study's record with made-up costs: the policy at `policy_cost`, the constant at 1.0 ± 0.01."""
    args = vars(rl_study.build_parser().parse_args(["--seeds", "5"]))
    args["per_scenario_tuners"] = ["afsa-adaptive", "cmaes"]
    labels = [f"scenario {index}" for index in range(len(rl_study.HELD_OUT))]
    rows = lambda cost: [{"scenario": label, "val_cost": cost, "val_se": 0.01} for label in labels]  # noqa: E731
    curve = [{"timesteps": step, "val_cost": policy_cost} for step in (1000, 2000)]
    summary = {"timesteps": 2000, "train_wall_s": 700.0, "learning_curve_wall_s": 100.0, "learning_curve": curve}
    runs = [{"seed": seed, "summary": summary, "rows": rows(policy_cost + 0.001 * seed)} for seed in range(5)]
    constants = [{"seed": seed, "tuned": {"source": "no-pid"}, "rows": rows(1.0)} for seed in range(5)]
    return {"args": args, "amortized": runs, "scheduler": [dict(run, rows=rows(policy_cost)[:1]) for run in runs],
            "constants": {"amortized": constants, "scheduler": constants},
            "per_scenario": [{"tuner": tuner, "seed": 0, "row": row} for tuner in args["per_scenario_tuners"]
                             for row in rows(0.97)],
            "paper": rows(1.2), "curve_reference": {"amortized": [1.0] * 5, "scheduler": [1.0] * 5}}


@pytest.mark.parametrize("policy_cost, verdict, wins, against_tuners", [
    (0.9, "yes (by", 4, "better on 4, tied on 0, worse on 0"),
    (1.005, "no difference", 0, "better on 0, tied on 0, worse on 4"),
    (0.96, "yes (by", 4, "better on 0, tied on 4, worse on 0"),
    (1.1, "no, worse", 0, "better on 0, tied on 0, worse on 4")])
def test_the_report_states_the_verdict_against_twice_the_se(rl_study, tmp_path, policy_cost, verdict, wins,
                                                            against_tuners):
    record = synthetic_record(rl_study, policy_cost)
    text = rl_study.write_report(record, tmp_path, "curves.png").read_text()
    assert f"on {wins} of 4 held-out scenarios" in text
    assert text.count(verdict) == 5  # four held-out scenarios and the scheduler
    assert "per seed it was: no-pid, no-pid, no-pid, no-pid, no-pid" in text
    assert "median 10.0 min" in text  # training wall without the learning-curve scoring
    assert text.count("**Why**: The best constant is the no-PID gains (0, 0, 0) for all 5 seeds: 50 CMA-ES") == 2
    for tuner in ("afsa-adaptive", "cmaes"):  # the tuners' 0.97 ± 0.01 against the policy, paired by seed
        assert f"against {tuner} (25 evaluations per scenario): {against_tuners}" in text
    assert f"curve goes from {policy_cost:.3g} at 1,000 steps to {policy_cost:.3g} at 2,000, lowest" in text
    assert ("A likely cause, not tested here" in text) == (policy_cost > 1.0)  # only where the policy loses
    assert "band the IQR over the 5 seeds" in text and "![learning curves](curves.png)" in text
    rl_study.plot_curves(record, tmp_path / "curves.png")
    assert (tmp_path / "curves.png").stat().st_size > 0


def test_the_why_line_names_the_no_pid_seeds_only(rl_study):
    record = synthetic_record(rl_study, 1.1)
    record["constants"]["scheduler"] = [dict(c, tuned={"source": "no-pid" if c["seed"] == 4 else "tuner"})
                                        for c in record["constants"]["scheduler"]]
    line = rl_study.why_line(record, "scheduler", 50)
    assert "for 1 of 5 seeds (on it, 50 CMA-ES evaluations found no constant" in line
    assert "and a tuned one for the others" in line
    record["constants"]["scheduler"] = [dict(c, tuned={"source": "tuner"}) for c in record["constants"]["scheduler"]]
    assert "a tuned one, not the no-PID gains, for all 5 seeds" in rl_study.why_line(record, "scheduler", 50)


def test_the_best_constant_is_never_worse_in_training_than_its_fixed_candidates(rl_study, tiny_scenario):
    tuned = rl_study.tune_constant([{"scenario": tiny_scenario}], "random", 2, 0,
                                   also={"no-pid": (0.0, 0.0, 0.0), "paper": (10.0, 23.0, 25.0)})
    costs = {name: candidate["train_cost"] for name, candidate in tuned["candidates"].items()}
    assert set(costs) == {"tuner", "no-pid", "paper"}
    assert tuned["train_cost"] == min(costs.values()) and tuned["source"] == min(costs, key=costs.get)
    assert tuned["candidates"]["no-pid"]["gains"] == [0.0, 0.0, 0.0]
    assert tuned["evaluations"] == 4


def test_shipping_copies_seed_0_and_writes_its_scores(rl_study, tmp_path):
    run = tmp_path / "amortized-ppo-0"
    run.mkdir()
    for name in ("model.zip", "vecnormalize.pkl", "summary.json"):
        (run / name).write_bytes(name.encode())
    record = synthetic_record(rl_study, 0.95)
    for unit in record["amortized"]:
        for row in unit["rows"]:
            row["best_gains"] = [1.0, 2.0, 3.0]
    target = tmp_path / "shipped"
    rl_study.ship_policy(run, record["amortized"][0]["rows"], target)
    assert (target / "model.zip").read_bytes() == b"model.zip"
    readme = (target / "README.md").read_text()
    assert "training seed 0" in readme and "| scenario 3 | 0.9500 | 0.0100 | (1.00, 2.00, 3.00) |" in readme


def test_wall_times_of_seeds_on_different_machines_are_scaled_by_their_calibration(rl_study):
    def run(seed, wall_min, step_s):
        machine = {"paper_vector_step_s": step_s, "cpu": {"model name": "AMD EPYC"}} if step_s else {}
        return {"seed": seed, "summary": {"train_wall_s": 60.0 * wall_min + 30.0, "learning_curve_wall_s": 30.0},
                "machine": machine}

    line = rl_study.wall_time_line([run(0, 12.0, None), run(1, 10.0, 2.0), run(2, 20.0, 4.0)], "policy")
    assert "median 12.0 min, max 20.0 min" in line
    assert "seed 0 12.0 min (machine not recorded)" in line
    assert "seed 1 10.0 min (calibration step 2.00 s" in line and "seed 2 20.0 min (calibration step 4.00 s" in line
    assert line.count("; 10.0 min scaled)") == 2  # the slower machine's 20 min are 10 min on the faster one


def test_the_report_takes_the_budgeted_tuner_rows_from_the_bench_folder(rl_study, tmp_path):
    import json

    assert "writes them" in rl_study.bench_lines(tmp_path)[0]
    header = "scenario,budget,tuner,kind,runs,median,q1,q3,median_se,verdict"
    (tmp_path / "summary.csv").write_text(f"{header}\npaper,25,no-pid,reference,1,1,1,1,0,better\n"
                                          "paper,25,ppo-tuner,tuner,15,0.997,0.945,1.002,0.0051,n.s.\n")
    rows = [{"plan": "paper", "kind": "tuner", "tuner": "ppo-tuner", "scenario": "paper", "budget": 25, "seed": seed,
             "policy_val_cost": cost} for seed, cost in enumerate((0.9, 1.0, 1.1))]
    (tmp_path / "runs.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
    text = "\n".join(rl_study.bench_lines(tmp_path))
    assert "| paper | 25 | ppo-tuner | 15 | 0.997 [0.945, 1.002] | 0.0051 | n.s. |" in text
    assert "| paper | 25 | *no-pid* |" in text
    assert "median 1 [0.95, 1.05] over 3 runs" in text


def test_the_verdict_counts_the_policy_se_when_the_constant_has_none(rl_study):
    # no PID scores J = 1 on every draw (SE 0): a policy 0.05 better with SE 0.05 is a tie
    policies = [{"rows": [{"val_se": 0.05}]}] * 5
    constants = [{"rows": [{"val_se": 0.0}]}] * 5
    se = rl_study.combined_se(policies, constants, 0)
    assert se == 0.05
    assert rl_study.beats([0.95] * 5, [1.0] * 5, se).startswith("no difference")
    assert rl_study.beats([0.85] * 5, [1.0] * 5, se).startswith("yes")
