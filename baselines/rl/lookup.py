"""`LookupGains`: per-scenario tuned gains on a grid of (clearance, payload), interpolated.

The baseline an amortized policy has to beat to be worth shipping (issue 31): tune the gains
once per grid point, then, for a scenario, read its clearance and payload off the tuning-mode
observation (its descriptor: `fj_gym.envs.features.descriptor`, the joints' clearances [mm]
first, then the payload [kg]) and interpolate the tuned gains bilinearly
(`scipy.interpolate.RegularGridInterpolator`); outside the grid the nearest edge holds. The
clearance of a scenario is the mean over its joints (the grid's points have one clearance in
every joint).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fj_gym.constants import N_JOINTS, PID_HIGH, PID_LOW

#: index of the payload [kg] in the tuning observation, after the joints' clearances [mm]
PAYLOAD_INDEX = N_JOINTS


@dataclass(frozen=True)
class LookupGains:
    """A predictor (``predict(obs)`` → normalised actions) from gains tuned on a grid.

    clearances_mm: (m,) ascending; payloads_kg: (n,) ascending; gains: (m, n, 3) [Kp, Ki, Kd] in the
    paper's box, tuned at each (clearance, payload)."""

    clearances_mm: tuple
    payloads_kg: tuple
    gains: tuple
    name: str = "lookup"

    def __post_init__(self):
        clearances, payloads = np.asarray(self.clearances_mm, float), np.asarray(self.payloads_kg, float)
        gains = np.asarray(self.gains, float)
        for label, axis in (("clearances_mm", clearances), ("payloads_kg", payloads)):
            if axis.ndim != 1 or axis.size < 2 or np.any(np.diff(axis) <= 0) or not np.all(np.isfinite(axis)):
                raise ValueError(f"{label}: expected at least 2 finite ascending values, got {axis.tolist()}")
        if gains.shape != (clearances.size, payloads.size, 3) or not np.all(np.isfinite(gains)):
            raise ValueError(f"gains: expected finite values of shape ({clearances.size}, {payloads.size}, 3), "
                             f"got shape {gains.shape}")

    def gains_at(self, clearance_mm, payload_kg) -> np.ndarray:
        """Interpolated [Kp, Ki, Kd] (k, 3) at k (clearance [mm], payload [kg]) points, clipped to the grid."""
        from scipy.interpolate import RegularGridInterpolator

        clearances, payloads = np.asarray(self.clearances_mm, float), np.asarray(self.payloads_kg, float)
        interpolate = RegularGridInterpolator((clearances, payloads), np.asarray(self.gains, float))
        points = np.column_stack([np.clip(np.atleast_1d(clearance_mm), clearances[0], clearances[-1]),
                                  np.clip(np.atleast_1d(payload_kg), payloads[0], payloads[-1])])
        return interpolate(points)

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        observation = np.atleast_2d(np.asarray(observation, dtype=float))
        gains = self.gains_at(observation[:, :N_JOINTS].mean(axis=1), observation[:, PAYLOAD_INDEX])
        normalized = 2.0 * (gains - PID_LOW) / (PID_HIGH - PID_LOW) - 1.0
        return normalized.astype(np.float32), state
