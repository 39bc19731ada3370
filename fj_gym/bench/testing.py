"""A tuner that raises, for the harness tests: load with FJ_BENCH_PLUGINS=fj_gym.bench.testing.

It lives in the package (not in tests/) so that spawned and Dask workers can
import it by name. It is registered only when this module is imported.
"""
from __future__ import annotations

import numpy as np

from optimizers.interfaces import AskTellTuner
from optimizers.registry import register


@register("raising")
class RaisingTuner(AskTellTuner):
    """Proposes one random batch of ``batch_size`` points, then raises RuntimeError on the next ask."""

    def __init__(self, bounds, seed, budget=None, *, batch_size: int = 5):
        super().__init__(bounds, seed, budget)
        self.batch_size = batch_size
        self.batches = 0

    def _ask(self) -> np.ndarray:
        if self.batches:
            raise RuntimeError("raising tuner: deliberate failure after the first batch")
        self.batches += 1
        return self.lower + self.rng.random((self.batch_size, self.dim)) * self.width

    def _tell(self, X, costs) -> None:
        pass


#: environment variable: a file path; the `dying-once` tuner kills its process if the file is not
#: there yet (and creates it first), so exactly one worker dies in a run
DIE_ONCE_ENV = "FJ_BENCH_DIE_ONCE"


@register("dying-once")
class DyingOnceTuner(AskTellTuner):
    """Random search whose first ask ends its process (``os._exit``) once per DIE_ONCE_ENV marker:
    a pool worker that dies mid-plan (killed, out of memory), for the pool-restart test."""

    def _ask(self) -> np.ndarray:
        import os

        marker = os.environ.get(DIE_ONCE_ENV)
        if marker and not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(1)
        return self.lower + self.rng.random((1, self.dim)) * self.width

    def _tell(self, X, costs) -> None:
        pass
