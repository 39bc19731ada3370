"""Cross-check against an independent integrator: a 0.2 s open-loop run with
clearance contact, generalized-α (default step control) against scipy's Radau
IIA at rtol 1e-9 with contact events. Joint angles agree within 1e-5 rad."""
import numpy as np
import pytest

from fj_gym.constants import DEMO_VOLTAGE_STEP
from fj_gym.presets import paper_arm
from fj_gym.radau.radau import simulate_radau
from fj_gym.sim import seated_state, simulate_open_loop

pytestmark = pytest.mark.slow


def test_generalized_alpha_matches_radau(pose):
    arm = paper_arm()
    _, _, hold_voltage, _ = seated_state(arm, pose)
    # The step spins joint 1, whose vertical journal then impacts its bearing.
    voltage = hold_voltage + DEMO_VOLTAGE_STEP
    system, radau_state = simulate_radau(arm, 0.2, voltage=voltage, q0=pose, rtol=1e-9, atol=1e-12)
    traj = simulate_open_loop(arm, 0.2, voltage=voltage, q0=pose)
    assert not traj.failed
    assert traj.contact_events[0] >= 3, "the scenario must contain clearance impacts"
    assert np.abs(traj.q[-1] - pose).min() > 0.02, "every joint must move"
    reference = radau_state(traj.t)
    q_reference = reference[:, system.parameters.rev_index]
    assert np.abs(q_reference - traj.q).max() < 1e-5
    # Eccentricity of the impacting journal agrees to well below the clearance.
    iu, iw = system.parameters.ecc_index[0]
    assert np.abs(reference[:, [iu, iw]] - traj.eccentricity[:, 0, :]).max() < 0.05 * arm.clearance[0]
