"""`fj-bench paper --quick`: every file of the paper comparison is written; bad input exits 2."""
from __future__ import annotations

import json

import pytest

from fj_gym.bench.cli import main
from fj_gym.bench.paper import default_gains, parse_gains
from fj_gym.bench.paper_heldout import FORMS, GAIN_LABELS
from fj_gym.bench.paper_long import LONG_TUNERS

EXPECTED_FILES = (
    "README.md",
    "fig3_deviation_before_control.png",
    "fig10_deviation_after_control.png",
    "fig3_fig10_deviation.csv",
    "fig9_spring_torque.png",
    "fig9_amplitudes.csv",
    "table2_modes.csv",
    "table4_deformation.csv",
    "fig7_afsa_convergence.png",
    "fig7_afsa_convergence.csv",
    "paper_results.json",
)


def test_paper_quick_writes_every_file(tmp_path, capsys):
    out = tmp_path / "paper"
    assert main(["paper", "--quick", "--out", str(out), "--gains", "10,23,25"]) == 0
    for name in EXPECTED_FILES:
        path = out / name
        assert path.is_file() and path.stat().st_size > 0, name
    listed = capsys.readouterr().out.split()
    assert sorted(listed) == sorted(str(out / name) for name in EXPECTED_FILES)
    readme = (out / "README.md").read_text()
    command = f"fj-bench paper --out {out} --gains 10,23,25 --quick"
    assert command in readme
    for name in EXPECTED_FILES:
        if name.endswith(".csv"):
            assert (out / name).read_text().startswith(f"# rebuild: {command}\n"), name
    for section in ("Fig 3", "Fig 9", "Fig 10", "Table 2", "Table 4", "Fig 7"):
        assert f"## {section}" in readme or f"and {section}" in readme, section
    assert "(10.00, 23.00, 25.00)" in readme
    amplitudes = (out / "fig9_amplitudes.csv").read_text().splitlines()
    assert len(amplitudes) == 2 + 6  # rebuild line, header, joints 1-6
    # the claims table heads the page; both forms, three clearances, every gain vector held out
    assert readme.splitlines()[2] == "## Claims of the paper against this model"
    results = json.loads((out / "paper_results.json").read_text())
    cells = {(c["form"], c["gains"], c["clearance_mm"]) for c in results["heldout"]["cells"]}
    assert cells == {(f, g, c) for f in FORMS for g in GAIN_LABELS for c in (0.1, 0.25, 0.5)}
    assert {(r["tuner"], r["form"]) for r in results["long"]} == {(t, f) for t in LONG_TUNERS for f in FORMS}
    assert all(c["metrics"]["cost"]["n"] == 2 for c in results["heldout"]["cells"])
    assert sorted(p.name for p in (out / "long").iterdir()) == sorted(f"{t}-{f}.jsonl" for t in LONG_TUNERS for f in FORMS)


@pytest.mark.parametrize("argv, needle", [
    (["paper", "--gains", "1,2"], "--gains"),
    (["paper", "--gains", "a,b,c"], "--gains"),
    (["paper", "--gains", "1,2,nan"], "--gains"),
    (["paper", "--afsa-budget", "0"], "--afsa-budget"),
    (["paper", "--afsa-tries", "-1"], "--afsa-tries"),
    (["paper", "--heldout-draws", "0"], "--heldout-draws"),
    (["paper", "--afsa-objective", "both"], "--afsa-objective"),
])
def test_paper_bad_input_is_one_line_and_exit_2(argv, needle, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]


def test_paper_unwritable_out(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["paper", "--out", str(blocker / "sub")]) == 2
    assert "--out" in capsys.readouterr().err


def test_default_gains_read_the_study_best_row(tmp_path):
    study = tmp_path / "problem_study.md"
    study.write_text("| gains (Kp, Ki, Kd) | training J |\n|---|---|\n"
                     "| no PID (zero gains) | 1 |\n| best (refined) (12.50, -3.25, 7.00) | 0.91 |\n")
    gains, source = default_gains(study)
    assert gains == (12.5, -3.25, 7.0) and "best (refined)" in source
    gains, source = default_gains(tmp_path / "missing.md")
    assert gains == (10.0, 23.0, 25.0) and "no \"best (refined)\" row" in source
    assert parse_gains(" 1, 2.5 ,-3") == (1.0, 2.5, -3.0)
