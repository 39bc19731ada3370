"""The claims table of results/paper/README.md (`fj_gym.bench.paper_claims`) is generated from the
results file alone and follows its numbers (issue 30). Synthetic results: no simulation."""
from __future__ import annotations

import numpy as np
import pytest

from fj_gym.bench.paper_claims import CHECKS, CLAIMS, NOT_ATTEMPTED, REPRODUCED, claims_table, findings
from fj_gym.bench.paper_heldout import FORMS, GAIN_LABELS, summarise

CLEARANCES = (0.1, 0.25, 0.5)


def _rows(ripple_nmm, tool_rms_mm, settling_s, draws=4):
    rng = np.random.default_rng(0)
    return [{"cost": 1.0 + 0.01 * rng.standard_normal(), "ripple_Nmm": ripple_nmm * (1 + 0.01 * rng.random(6)),
             "vibration_Nmm": np.full(6, ripple_nmm), "settling_s": np.full(6, settling_s),
             "settling_max_s": settling_s, "settled_within_1s": float(settling_s <= 1.0),
             "tool_rms_mm": tool_rms_mm * (1 + 0.01 * rng.random()), "tool_max_xyz_mm": np.full(3, tool_rms_mm),
             "deflection_mrad": np.full(6, 5.0), "eccentricity_mm": np.full(6, 0.25), "diverged": 0.0}
            for _ in range(draws)]


def results(pid_ripple_nmm: float) -> dict:
    """No PID: 28,883 N·mm in every joint; with PID `pid_ripple_nmm`; tool deviation ∝ c."""
    cells = []
    for form in FORMS:
        for label in GAIN_LABELS:
            ripple = 28883.0 if label == GAIN_LABELS[0] else pid_ripple_nmm
            for c in CLEARANCES:
                cells.append({"form": form, "gains": label, "clearance_mm": c,
                              "metrics": summarise(_rows(ripple, 5.0 * c, 0.4))})
    long = [{"tuner": "afsa", "form": form, "best_gains": [10.5, 22.0, 24.0], "evaluations": 5000,
             "validated": (0.9, 0.01), "paper_validated": (1.2, 0.01)} for form in FORMS]
    return {"heldout": {"n_draws": 4, "clearances_mm": list(CLEARANCES), "cells": cells},
            "modes": {"paper_hz": [1.95, 1.95, 8.61, 32.39, 54.77, 81.41], "default_hz": [4.3, 16, 20, 39, 43, 49],
                      "calibrated_hz": [1.9, 3.1, 8.6, 32.4, 54.8, 81.4], "calibrated_stiffness_range": "4.7e3-9.2e4"},
            "long": long}


def test_every_claim_has_a_check_or_a_reason_and_a_row():
    for claim in CLAIMS:
        assert claim.check in CHECKS if claim.check else claim.why, claim.claim
        assert claim.paper_value and claim.source
    table = claims_table(results(20.0))
    assert len([line for line in table.splitlines() if line.startswith("| ") and line[2].isdigit()]) == len(CLAIMS)


@pytest.mark.parametrize("pid_ripple, verdict", [(0.05, REPRODUCED), (20000.0, "differs")])
def test_the_verdicts_follow_the_results(pid_ripple, verdict):
    found = {claim.check: f for claim, f in findings(results(pid_ripple))}
    for check in ("after_control_12_as_Nmm", "after_control_345_as_Nmm", "minimum_amplitude"):
        assert found[check].verdict == verdict, check
    assert found["amplitude_reduced"].verdict == REPRODUCED  # lower than 28,883 either way
    assert found["grows_with_clearance"].verdict == REPRODUCED
    assert found["afsa_converges"].verdict == REPRODUCED  # within 10% of each box width of (10, 23, 25)


def test_the_fig9_unit_reading_is_stated_as_a_reading():
    found = {claim.check: (claim, f) for claim, f in findings(results(20.0))}
    as_written, as_read = found["before_control_as_Nmm"], found["before_control_as_Nm"]
    assert as_written[1].verdict == REPRODUCED  # 28,883 N·mm > 30 N·mm
    assert as_read[1].verdict == "differs" and as_read[1].paper_form.startswith("29.")  # ~29 N·m < 30 N·m, by 2 SE
    assert "a reading" in as_read[1].why and "a reading" not in as_written[1].why
    assert all(f.verdict == NOT_ATTEMPTED for claim, f in findings(results(20.0)) if claim.check is None)
