"""The arm-dependent controller constants (fj_gym.analysis.controller_constants): the rule returns
the paper arm's defaults on `paper` and scales each constant by its measure on another task.
Simulates: two 5 s `paper` runs and one 1 s `short` run (about 4 s warm)."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from fj_gym.analysis.controller_constants import DERIVED, derive_controller_constants
from fj_gym.control.backstepping import DIAG_Z1, DIAG_Z2, ControllerGains
from fj_gym.task.episode import run_scenario
from fj_gym.task.scenario import make_scenario, reference


@pytest.fixture(scope="module")
def paper():
    return derive_controller_constants("paper")


def test_the_rule_gives_the_defaults_on_the_paper_task(paper):
    defaults = ControllerGains()
    assert paper.values == {name: getattr(defaults, name) for name in DERIVED}
    assert paper.measures == paper.anchor_measures


def test_each_constant_scales_with_its_own_measure(paper):
    short = make_scenario("short").replace(amplitudes_rad=make_scenario("short").amplitudes_rad * 1.7)
    derived = derive_controller_constants(short)
    ref = reference(short)
    measured = {"v_ref": np.abs(ref.xd_dot).max(), "a_ref": np.abs(ref.xd_ddot).max(),
                "pid_limit": np.abs(ref.tau_pre).max()}
    gains = derived.gains()
    # the untuned run that measures the barrier margins has the derived reference scales and limit
    untuned = run_scenario(short, None, replace(ControllerGains(), **{n: derived.values[n] for n in DERIVED[:3]}))
    measured.update(b1=untuned.diagnostics[:, DIAG_Z1].max(), b2=untuned.diagnostics[:, DIAG_Z2].max())
    defaults = ControllerGains()
    for name in DERIVED:
        assert derived.measures[name] == pytest.approx(measured[name], rel=1e-12), name
        expected = getattr(defaults, name) * measured[name] / paper.anchor_measures[name]
        assert derived.values[name] == pytest.approx(expected, rel=0.05), name  # 2 significant digits
        assert getattr(gains, name) == derived.values[name]
    # the larger amplitudes move the reference's peaks, so the rule does not return the defaults
    assert derived.values["v_ref"] != defaults.v_ref and derived.values["a_ref"] != defaults.a_ref


def test_a_motion_that_does_not_move_is_refused():
    still = make_scenario("short").replace(amplitudes_rad=np.zeros(6))
    with pytest.raises(ValueError, match="^scenario: 'short' has no positive peak for v_ref"):
        derive_controller_constants(still)
