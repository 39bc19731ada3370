"""scripts/integrator_scan.py and scripts/accuracy_contract.py, run small."""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import load_script

from fj_gym.sim.stepping import StepControl, named_step_control


@pytest.fixture(scope="module")
def scan():
    return load_script("integrator_scan")


@pytest.fixture(scope="module")
def contract():
    return load_script("accuracy_contract")


def test_the_scan_counts_every_pair_by_how_it_ended_and_resumes(scan, tmp_path):
    out = tmp_path / "scan.md"
    argv = ["--uniform", "2", "--per-joint", "1", "--incumbent-draws", "0", "--draws", "4", "--out", str(out),
            "--no-progress", "--bench", str(tmp_path)]
    assert scan.main(argv) == 0
    rows = [json.loads(line) for line in out.with_suffix(".jsonl").read_text().splitlines()]
    assert [row["kind"] for row in rows] == ["uniform", "uniform", "per-joint"]
    assert all(0 <= row["draw"] < 4 for row in rows) and len(rows[2]["gains"]) == 18
    text = out.read_text()
    total = sum(int(line.split("|")[-2]) for line in text.splitlines()
                if line.startswith("| ") and not line.startswith("| how"))
    assert total == 3 and "**Integrator failures: " in text
    # A rerun finds every pair done and writes the same rows.
    before = out.with_suffix(".jsonl").read_text()
    assert scan.main(argv) == 0 and out.with_suffix(".jsonl").read_text() == before


def test_scan_bad_arguments_exit_2_naming_them(scan, capsys):
    for argv, name in ((["--uniform", "-1"], "--uniform"), (["--draws", "0"], "--draws")):
        with pytest.raises(SystemExit) as raised:
            scan.main(argv)
        assert raised.value.code == 2 and name in capsys.readouterr().err


def test_contract_verdict_checks_means_correlation_and_ranking(contract):
    rng = np.random.default_rng(0)
    names = list(contract.GAIN_VECTORS)
    reference = {name: 0.9 + 0.1 * k + 0.02 * rng.standard_normal(32) for k, name in enumerate(names)}
    close = {name: costs + 0.001 * rng.standard_normal(32) for name, costs in reference.items()}
    check = contract.verdict(close, reference)
    assert check["holds"] and check["r"] > 0.99 and check["same_ranking"]
    shifted = dict(close)
    shifted[names[0]] = close[names[0]] + 0.05  # beyond 1% and beyond 2 SE of a 32-draw mean
    assert not contract.verdict(shifted, reference)["holds"]
    swapped = dict(close)
    swapped[names[1]], swapped[names[2]] = close[names[2]], close[names[1]]
    assert not contract.verdict(swapped, reference)["same_ranking"]
    # Two vectors the reference does not tell apart (equal means): either order is the same ranking.
    tied_reference = dict(reference)
    tied_reference[names[2]] = reference[names[1]] + 0.001 * rng.standard_normal(32)
    tied = dict(close)
    tied[names[1]], tied[names[2]] = tied_reference[names[1]] + 0.004, tied_reference[names[2]] - 0.004
    assert contract.verdict(tied, tied_reference)["same_ranking"]


def test_step_controls_parse_from_text_and_bad_ones_exit_2(contract, capsys):
    name, step = named_step_control("coarse=base_step:2.5e-4,newton_tol:1e-6,max_level:7", 1e-3)
    assert name == "coarse" and step == StepControl(base_step=2.5e-4, newton_tol=1e-6, max_level=7)
    for text, message in (("nofields", "NAME=field"), ("x=bogus:1", "'bogus'"), ("x=base_step:3e-4", "multiple"),
                          ("x=max_level:seven", "not a number"), ("x=max_level:7.5", "not an integer")):
        with pytest.raises(SystemExit) as raised:
            contract.main(["--candidate", text])
        assert raised.value.code == 2 and message in capsys.readouterr().err
    with pytest.raises(SystemExit) as raised:
        contract.main(["--draws", "2"])
    assert raised.value.code == 2 and "--draws" in capsys.readouterr().err


def test_step_speed_runs_and_reports_ratios_against_the_default(tmp_path):
    speed = load_script("step_speed")
    out = tmp_path / "speed.md"
    assert speed.main(["--rounds", "1", "--candidate", "coarse=base_step:2.5e-4", "--out", str(out)]) == 0
    rows = [line for line in out.read_text().splitlines() if line.startswith("| default") or
            line.startswith("| coarse")]
    assert len(rows) == 2 and "| 1.00× |" in rows[0]
