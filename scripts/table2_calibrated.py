"""Table 2 with the calibrated joint stiffness beside the default (issue 30).

    python scripts/table2_calibrated.py [--out results/table2_calibrated.md]
    python scripts/table2_calibrated.py --quick     # the task pose only, printed, no file (seconds)

`fj_gym.analysis.modal.modal_analysis` (rigid links on the joint springs, motors locked, linearised
with the gravity stiffness) at the `paper` task's centre pose q0 and at the demo pose, with the
default stiffness and with `calibrate_stiffness` (per-joint k fitted to the paper's six frequencies,
least squares in log frequency, at q0), beside the paper's Table 2. No simulation: seconds.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from fj_gym.analysis.modal import PAPER_TABLE2_HZ, calibrate_stiffness, modal_analysis
from fj_gym.bench.paper import PAPER_TABLE2_DEFORMATION_MM, table2_modes
from fj_gym.bench.runner import provenance
from fj_gym.constants import DEMO_POSE
from fj_gym.task.scenario import make_scenario


def markdown(command: str, quick: bool) -> str:
    scenario = make_scenario("paper")
    arm = scenario.arm()
    task = table2_modes(arm, scenario.q0)
    source = provenance()
    lines = ["# Table 2 with the calibrated joint stiffness", "",
             f"Command: `{command}`, commit {source.git_commit}{' (dirty)' if source.git_dirty else ''}.", "",
             "Motors-locked natural frequencies [Hz] at the `paper` task's centre pose q0"
             + ("" if quick else " and at the demo pose") + "; calibrated: `calibrate_stiffness` fitted at q0 "
             f"(k = {task['calibrated_stiffness_range']}).", "",
             "| mode | default k, q0 | calibrated k, q0 | " + ("" if quick else "default k, demo | calibrated k, demo | ")
             + "paper [Hz] | paper max deformation [mm] |",
             "|---|---|---|" + ("" if quick else "---|---|") + "---|---|"]
    demo = calibrated_demo = None
    if not quick:
        calibrated_arm, _ = calibrate_stiffness(arm, q0=scenario.q0)
        demo = modal_analysis(arm, np.asarray(DEMO_POSE)).frequencies_hz
        calibrated_demo = modal_analysis(calibrated_arm, np.asarray(DEMO_POSE)).frequencies_hz
    for k in range(6):
        row = [f"{k + 1}", f"{task['default_hz'][k]:.2f}", f"{task['calibrated_hz'][k]:.2f}"]
        if not quick:
            row += [f"{demo[k]:.2f}", f"{calibrated_demo[k]:.2f}"]
        row += [f"{PAPER_TABLE2_HZ[k]:.2f}", f"{PAPER_TABLE2_DEFORMATION_MM[k]:.2f}"]
        lines.append("| " + " | ".join(row) + " |")
    lines += ["", "| joint | default k [N·m/rad] | calibrated k [N·m/rad] | ratio |", "|---|---|---|---|"]
    for j, (default, calibrated) in enumerate(zip(task["default_stiffness_Nm_per_rad"],
                                                   task["calibrated_stiffness_Nm_per_rad"])):
        lines.append(f"| {j + 1} | {default:.4g} | {calibrated:.4g} | {calibrated / default:.3g} |")
    worst = max(abs(f / p - 1) for f, p in zip(task["calibrated_hz"], PAPER_TABLE2_HZ))
    lines += ["", f"The calibrated frequencies match the paper's within {100 * worst:.2g}% at q0; the stiffness that "
              "does it lies outside the harmonic-drive range of the default for the base joints (docs/model.md), "
              "so it stays an option (`calibrate_stiffness`), not the default. The paper's \"maximum deformation\" "
              "column is a finite-element mode-shape amplitude with no counterpart for rigid links."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="the task pose only, no file unless --out")
    parser.add_argument("--out", default=None, help="results file (default results/table2_calibrated.md)")
    args = parser.parse_args(argv)
    text = markdown("python scripts/table2_calibrated.py" + (" " + " ".join(argv) if argv else ""), args.quick)
    print(text)
    out = args.out or (None if args.quick else "results/table2_calibrated.md")
    if out:
        Path(out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
