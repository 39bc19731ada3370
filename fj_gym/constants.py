"""Numbers that several layers share, defined here and nowhere else: the joint
count, the PID gain box, the paper's gains, the clearance sweep and the
open-loop demo scenario (also the `fj-perf` and step-convergence scenario).
Arrays are read-only; tests/test_constants.py fails on a second definition."""
from __future__ import annotations

import numpy as np


def _frozen(values) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.flags.writeable = False
    return array


#: joints of the arm (and of every per-joint vector)
N_JOINTS = 6

#: The paper's search box for the PID gains [Kp, Ki, Kd] (SPEC §3.3), shared by the joints;
#: per joint (18-D) it is tiled N_JOINTS times. Kp [-], Ki [1/s], Kd [s] before the κ scales.
PID_LOW = _frozen([-20.0, -30.0, -30.0])
PID_HIGH = _frozen([20.0, 30.0, 30.0])
#: The same box as (3, 2) rows [low, high] of Kp, Ki, Kd (the tuners' ``bounds`` form).
PID_BOUNDS = _frozen(np.column_stack([PID_LOW, PID_HIGH]))

#: The paper's tuned [Kp, Ki, Kd], shared by the six joints.
PAPER_GAINS = (10.0, 23.0, 25.0)

#: Radial clearances of the clearance sweep [mm], the same in every joint: the task's
#: `clearance-<c>` scenarios, the bench's `clearance-sweep` plan; 0 is the ideal joint,
#: the others are the paper's Fig 3 / Fig 10 clearances.
SWEEP_CLEARANCES_MM = (0.0, 0.1, 0.25, 0.5)

# Open-loop demo: seated at DEMO_POSE [rad], the holding voltages plus
# DEMO_VOLTAGE_STEP [V] (spins joint 1, loading its journal radially), and a
# tool impact (start [s], duration [s], peak [N], direction).
DEMO_POSE = _frozen([0.3, -0.5, 0.8, 0.2, 0.5, 0.1])
DEMO_VOLTAGE_STEP = _frozen([3.0, -3.0, 3.0, 2.0, 2.0, 2.0])
DEMO_IMPACT = (0.1, 0.01, 200.0, (1.0, 0.5, -0.3))
