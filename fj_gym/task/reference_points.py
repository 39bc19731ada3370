"""Fixed reference points of the PID tuning task, and the search box (SPEC §6).

These are not tuners: they cost no search, and a benchmark lists them next to
the tuners' results so every number has the two obvious anchors.

=========  ====================  ======================================================
name       PID gains             meaning
=========  ====================  ======================================================
no-pid     None (loop off)       adaptive backstepping alone; the cost J is normalised
                                 by this run (SPEC §4), so its J is the baseline
paper      (10, 23, 25)          the source paper's tuned [Kp, Ki, Kd], shared by all
                                 six joints
=========  ====================  ======================================================

``pid_gains`` is what ``fj_gym.task.episode.run_scenario`` / ``evaluate``
take: None runs without the PID loop; a (3,) array is shared by the joints.
Zero gains with the loop on give the same trajectory as None (u_PID = 0).

``PID_BOUNDS`` is the paper's search box for [Kp, Ki, Kd] (sec. 4): Kp in
[-20, 20], Ki in [-30, 30], Kd in [-30, 30]; ``PID_BOUNDS_18`` the same box per
joint (rows joint 1 Kp, Ki, Kd, joint 2 Kp, ... as ``pid_gains`` of shape (18,)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PID_BOUNDS = np.array([[-20.0, 20.0], [-30.0, 30.0], [-30.0, 30.0]])
PID_BOUNDS.flags.writeable = False
PID_BOUNDS_18 = np.tile(PID_BOUNDS, (6, 1))
PID_BOUNDS_18.flags.writeable = False

PAPER_GAINS = (10.0, 23.0, 25.0)


@dataclass(frozen=True)
class ReferencePoint:
    """A named, fixed setting of the PID loop: ``pid_gains`` None (loop off) or a (3,) tuple."""

    name: str
    pid_gains: tuple | None
    description: str

    def gains_array(self) -> np.ndarray | None:
        """The gains as a float array (3,), or None for the loop off."""
        return None if self.pid_gains is None else np.array(self.pid_gains, dtype=float)


REFERENCES: dict[str, ReferencePoint] = {
    "no-pid": ReferencePoint("no-pid", None, "adaptive backstepping without the PID torque loop"),
    "paper": ReferencePoint("paper", PAPER_GAINS, "the source paper's gains (Kp, Ki, Kd) = (10, 23, 25)"),
}


def reference(name: str) -> ReferencePoint:
    """The reference point called ``name`` ('no-pid' or 'paper')."""
    try:
        return REFERENCES[name]
    except KeyError:
        raise ValueError(f"unknown reference {name!r}; available: {sorted(REFERENCES)}") from None


def references() -> list[ReferencePoint]:
    """Every reference point, in a fixed order (no-pid, paper)."""
    return list(REFERENCES.values())
