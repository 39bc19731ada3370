"""scripts/integrator_failures.py reruns the isolated penalised draws of a bench folder."""
from __future__ import annotations

import json

import pytest
from conftest import load_script
from fj_gym.task.metrics import diverged_cost


@pytest.fixture(scope="module")
def script():
    return load_script("integrator_failures")


def test_bad_arguments_exit_2_naming_them(script, tmp_path, capsys):
    with pytest.raises(SystemExit) as raised:
        script.main(["--bench", str(tmp_path)])
    assert raised.value.code == 2 and "--bench" in capsys.readouterr().err
    (tmp_path / "runs.jsonl").write_text("")
    with pytest.raises(SystemExit) as raised:
        script.main(["--bench", str(tmp_path)])
    assert raised.value.code == 2 and "no tuner rows" in capsys.readouterr().err
    with pytest.raises(SystemExit) as raised:
        script.main(["--max-draws", "0"])
    assert raised.value.code == 2 and "--max-draws" in capsys.readouterr().err


def test_a_penalised_draw_is_rerun_and_counted(script, tmp_path):
    # Row 0 says its draw 1 cost the penalty; no PID finishes there, so the rerun does not reproduce it.
    costs = [1.0] * 128
    costs[1] = diverged_cost(0.5)
    rows = [{"kind": "tuner", "tuner": "t", "seed": 0, "budget": 1, "scenario": "short", "error": None,
             "best_gains": [0.0, 0.0, 0.0], "val_costs": costs},
            {"kind": "tuner", "tuner": "t", "seed": 1, "budget": 1, "scenario": "short", "error": None,
             "best_gains": [0.0, 0.0, 0.0], "val_costs": [1.0] * 128}]
    (tmp_path / "runs.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
    out = tmp_path / "failures.md"
    assert script.main(["--bench", str(tmp_path), "--out", str(out)]) == 0
    text = out.read_text()
    assert "Of the bench's 2 tuner rows, 1 have" in text
    assert ("reproduces the penalty on 0 (the loop names 0 of them an integrator failure; its failure path "
            "finished 0 of them); **1 of 1 finish**") in text
    assert "Draws involved (index: count): 1: 1." in text
    assert f"| t | 0 | 1 | {(127 + diverged_cost(0.5)) / 128:.3f} |" in text  # the bench mean
