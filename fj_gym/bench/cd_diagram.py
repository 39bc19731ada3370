"""Critical-difference diagrams (Demšar 2006) of one bench table, from a :class:`stats.TableComparison`.

The axis is the mean rank (1 = lowest validated cost, on the left). Each tuner hangs from its mean
rank, the better half labelled on the left, the other half on the right. A thick bar joins each
clique: tuners adjacent in rank of which no pair differs after Holm (the pairwise tests of the
table, not a rank-difference rule). Above the axis, for the Friedman design, a bar of the Nemenyi
critical difference shows how far apart two mean ranks must be for that test.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

from . import stats


def file_name(scenario: str, budget: int) -> str:
    """The diagram's file name for one table, e.g. ``cd_paper_100.png``; a task file's problem
    (``task:/path/to/ur5.toml``) is named by the file's stem (``cd_task-ur5_25.png``), and any other
    character outside [A-Za-z0-9._-] becomes ``-``, so the name is one valid file name."""
    kind, colon, path = scenario.partition(":")
    name = f"{kind}-{Path(path).stem}" if colon and path else scenario
    return f"cd_{re.sub(r'[^A-Za-z0-9._-]+', '-', name)}_{budget}.png"


def plot_critical_difference(comparison: stats.TableComparison, path) -> Path:
    """Draw the diagram of ``comparison`` into ``path`` (PNG) and return the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = comparison.tuners
    k = max(len(names), 2)
    half = (len(names) + 1) // 2
    rows_below = max(half, len(names) - half)
    bottom = 0.6 + 0.5 * rows_below + 0.18 * len(comparison.cliques)
    height = 1.3 + 0.3 * rows_below
    figure, axis = plt.subplots(figsize=(7.5, height))
    axis.set_xlim(0.4 - 0.25 * k, k + 0.6 + 0.25 * k)
    axis.set_ylim(bottom, -1.4)
    axis.axis("off")
    axis.plot([1, k], [0, 0], color="black", linewidth=1)
    for rank in range(1, k + 1):
        axis.plot([rank, rank], [0, -0.15], color="black", linewidth=1)
        axis.text(rank, -0.25, str(rank), ha="center", va="bottom", fontsize=8)
    for index, name in enumerate(names):
        rank = comparison.mean_ranks[name]
        left = index < half
        level = 0.6 + 0.5 * (index if left else len(names) - 1 - index)
        end = 0.3 - 0.25 * k if left else k + 0.7 + 0.25 * k
        axis.plot([rank, rank, end], [0, level, level], color="black", linewidth=0.8)
        axis.text(end, level - 0.05, f"{name} ({rank:.2f})", ha="left" if left else "right", va="bottom",
                  fontsize=8)
    for index, clique in enumerate(comparison.cliques):
        ranks = [comparison.mean_ranks[name] for name in clique]
        level = 0.25 + 0.18 * index
        axis.plot([min(ranks) - 0.05, max(ranks) + 0.05], [level, level], color="black", linewidth=3,
                  solid_capstyle="butt")
    if math.isfinite(comparison.nemenyi_cd):
        axis.plot([1, 1 + comparison.nemenyi_cd], [-0.9, -0.9], color="black", linewidth=1.5)
        axis.text(1 + comparison.nemenyi_cd / 2, -1.0, f"Nemenyi CD = {comparison.nemenyi_cd:.2f}",
                  ha="center", va="bottom", fontsize=8)
    axis.set_title(f"{comparison.scenario}, budget {comparison.budget}: mean rank over "
                   f"{max(comparison.seeds.values(), default=0)} seeds ({comparison.omnibus_test} "
                   f"p = {comparison.omnibus_p:.2g}); bars: no pair differs after Holm", fontsize=8)
    figure.tight_layout()
    path = Path(path)
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path
