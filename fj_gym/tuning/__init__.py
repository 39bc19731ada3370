"""Tuning the PID gains: `TuningProblem`, what every tuner scores gains through, and the
Ziegler–Nichols autotune."""
