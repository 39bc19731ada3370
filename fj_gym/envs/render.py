"""Pictures of an episode: spring torque against τ_pre per joint, and a stick figure of the arm."""
from __future__ import annotations

import numpy as np

from ..constants import N_JOINTS
from ..dynamics.chain import world_poses


def _figure():
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    return Figure(figsize=(9.6, 4.8), dpi=80)


def draw(figure, nominal_chain, tool_point, t, spring_torque, tau_pre, q, title: str) -> None:
    """Left: τ_s (solid) and τ_pre (dashed) of the six joints [N·m]; right: the arm at pose q [m]."""
    figure.clear()
    torque_axes = figure.add_subplot(1, 2, 1)
    colours = [f"C{j}" for j in range(N_JOINTS)]
    for j in range(N_JOINTS):
        if len(t):
            torque_axes.plot(t, spring_torque[:, j], color=colours[j], lw=1.0, label=f"joint {j + 1}")
            torque_axes.plot(t, tau_pre[:, j], color=colours[j], lw=0.8, ls="--")
    torque_axes.set_xlabel("t [s]")
    torque_axes.set_ylabel("τ_s (solid), τ_pre (dashed) [N·m]")
    if len(t):
        torque_axes.legend(fontsize=6, loc="upper right", ncol=2)
    torque_axes.set_title(title, fontsize=9)
    arm_axes = figure.add_subplot(1, 2, 2, projection="3d")
    rotations, origins = world_poses(nominal_chain, np.asarray(q, dtype=float))
    tool = origins[-1] + rotations[-1] @ tool_point
    points = np.vstack([np.zeros(3), origins, tool])
    arm_axes.plot(points[:, 0], points[:, 1], points[:, 2], "-o", color="k", ms=3)
    reach = max(float(np.abs(points).max()), 0.1)
    arm_axes.set_xlim(-reach, reach)
    arm_axes.set_ylim(-reach, reach)
    arm_axes.set_zlim(0.0, 2 * reach)
    arm_axes.set_xlabel("x [m]")
    arm_axes.set_ylabel("y [m]")
    arm_axes.set_zlabel("z [m]")
    arm_axes.set_title("arm at the last recorded pose", fontsize=9)
    figure.tight_layout()


def to_rgb(figure) -> np.ndarray:
    """(H, W, 3) uint8 image of a figure drawn on the Agg canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(figure)
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[:, :, :3].copy()
