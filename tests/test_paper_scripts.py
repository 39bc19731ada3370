"""The issue-30 studies (scripts/pid_form_study.py, error_reference_study.py, table2_calibrated.py,
near_points.py): their fixed inputs and parsing, without simulating (the --quick runs simulate)."""
from __future__ import annotations

import numpy as np
import pytest

from conftest import load_script
from fj_gym.constants import PAPER_GAINS, PID_HIGH, PID_LOW


def test_pid_form_sweeps_move_one_gain_edge_to_edge():
    study = load_script("pid_form_study")
    points = study.sweep_points(PAPER_GAINS, 5)
    assert len(points) == 15
    for index, value, vector in points:
        others = [g for k, g in enumerate(vector) if k != index]
        assert others == [g for k, g in enumerate(PAPER_GAINS) if k != index] and vector[index] == value
    assert {v for i, v, _ in points if i == 2} == set(np.linspace(PID_LOW[2], PID_HIGH[2], 5))


def test_error_reference_vectors_are_47_fixed_points_in_the_box():
    study = load_script("error_reference_study")
    vectors = study.gain_vectors()
    assert len(vectors) == 47 and vectors[0][1] == tuple(PAPER_GAINS)
    assert vectors == study.gain_vectors()  # fixed: seed 47
    drawn = np.array([g for _, g in vectors[2:]])
    assert np.all(drawn >= PID_LOW) and np.all(drawn <= PID_HIGH)


def test_error_reference_reads_the_pre_kappas_of_the_scales_table(tmp_path):
    study = load_script("error_reference_study")
    table = tmp_path / "pid_scales.md"
    table.write_text("| τ_d − τ_s (default) | P | 3 - | 3.1 - | 0.0783 | 0.0783 |\n"
                     "| τ_pre − τ_s (paper) | P | 3.2 - | 3.27 - | 0.5 | – |\n"
                     "| τ_pre − τ_s (paper) | I | 206 1/s | 210 1/s | 1.25 | – |\n"
                     "| τ_pre − τ_s (paper) | D | 0.005 s | 0.0052 s | 8e-05 | – |\n")
    assert study.pre_kappas(table) == (0.5, 1.25, 8e-05)
    table.write_text("no table\n")
    with pytest.raises(ValueError, match="pid_scales.md"):
        study.pre_kappas(table)


def test_table2_script_sets_the_calibrated_modes_beside_the_default(capsys):
    script = load_script("table2_calibrated")
    assert script.main(["--quick"]) == 0
    text = capsys.readouterr().out
    assert "Command: `python scripts/table2_calibrated.py --quick`" in text
    rows = [line for line in text.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == 12  # 6 modes, 6 joints


def test_bad_script_options_exit_2(capsys):
    for name, argv in (("pid_form_study", ["--draws", "0"]), ("pid_form_study", ["--base", "1,2"]),
                       ("error_reference_study", ["--draws", "0"]), ("near_points", ["--cloud", "0"])):
        with pytest.raises(SystemExit) as stop:
            load_script(name).main(argv)
        assert stop.value.code == 2, name
        assert argv[0] in capsys.readouterr().err, name
