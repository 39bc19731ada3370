"""Acceptance "Robustness": with ±20% error in the nominal masses and friction on,
the adaptive controller beats the same controller with adaptation switched off,
measured by the RMS tracking error over the same run."""
import numpy as np
import pytest

from fj_gym.analysis.robustness import ModelError, adaptive_vs_frozen, nominal_reference
from fj_gym.task.scenario import make_scenario, reference

# 5 s, 0.25 mm clearance in every joint, 200 N impact at 3 s; the plant's journal
# stick–slip friction (μ_s = 0.08, μ_d = 0.05) and motor viscous friction are on.
PAPER = make_scenario("paper")
pytestmark = pytest.mark.slow  # 5 s `paper` episodes, adaptive and frozen


def test_model_error_reaches_the_controller_only():
    error = ModelError(mass_scale=1.2)
    nominal = error.nominal_arm(PAPER)
    plant = PAPER.arm()
    np.testing.assert_allclose(nominal.mass, 1.2 * plant.mass)
    np.testing.assert_array_equal(nominal.inertia, plant.inertia)
    assert np.all(nominal.clearance == 0) and np.all(plant.clearance > 0)
    assert plant.mu_static > 0 and plant.mu_dynamic > 0 and np.all(plant.motor_viscous > 0)
    # τ_pre comes from the same (wrong) nominal model the controller uses.
    ref, wrong = reference(PAPER), nominal_reference(PAPER, nominal)
    assert np.array_equal(ref.x_d, wrong.x_d) and not np.allclose(ref.tau_pre, wrong.tau_pre)


@pytest.mark.parametrize("mass_scale", [0.8, 1.2])
def test_adaptation_beats_frozen_networks_under_mass_error(mass_scale):
    result = adaptive_vs_frozen(PAPER, ModelError(mass_scale=mass_scale))
    assert not result["adaptive_diverged"] and not result["frozen_diverged"]
    # Measured (results/robustness.md): 0.64 vs 7.56 mrad at x0.8, 0.51 vs 5.57 mrad at x1.2.
    # Changing the clearance (0-0.5 mm) or the impact peak moves each by < 0.1 mrad, so a
    # factor of 4 is far outside run-to-run sensitivity.
    assert result["adaptive_rms"] < 0.25 * result["frozen_rms"]
    # The networks stay bounded (σ-modification).
    assert result["adaptive_max_w1"] < 10.0 and result["adaptive_max_w2"] < 10.0
