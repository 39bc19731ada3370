"""Noise-aware Gaussian-process Bayesian optimisation through BoTorch.

Sources
-------
* Balandat et al. (2020), "BoTorch: a framework for efficient Monte-Carlo
  Bayesian optimization", NeurIPS: ``SingleTaskGP``, ``optimize_acqf``.
* Letham, Karrer, Ottoni & Bakshy (2019), "Constrained Bayesian optimization
  with noisy experiments", Bayesian Analysis 14(2):495-519: noisy expected
  improvement (qNEI); Ament et al. (2023), "Unexpected improvements to
  expected improvement for Bayesian optimization", NeurIPS: its log form
  (``qLogNoisyExpectedImprovement``), which does not vanish numerically.

Settings and why
----------------
* Search runs in the unit cube, x = lower + u * width, the coordinates the GP
  and BoTorch's acquisition optimiser expect.
* Initial design: ``n_initial`` scrambled Sobol points; by default
  min(2 d + 1, max(2, budget // 5)), capped at the budget (2 d + 1 without a
  budget). The budget rule keeps four fifths of any budget for the model's
  proposals: budget 25 in 3-D starts with 5 points, budget 200 in 18-D with 37.
* Model: ``SingleTaskGP`` with BoTorch's defaults (Matern-5/2 ARD kernel,
  dimension-scaled log-normal length-scale prior, a Gaussian likelihood whose
  noise is *inferred*, outcomes standardised), fitted by ``fit_gpytorch_mll``.
  The training cost is the mean J over a few random draws, so it is noisy and
  rough; an inferred noise level lets the GP smooth it instead of
  interpolating every draw's luck.
* Costs enter the GP as -bilog(cost), bilog(y) = sign(y) log(1 + |y|)
  (``cost_transform='bilog'``, Eriksson & Poloczek 2021's output warping):
  a penalised diverged draw makes J span orders of magnitude, which a
  stationary GP on raw costs fits badly; the map is monotone, so it changes
  no ranking. ``cost_transform='none'`` fits -cost itself.
* Proposals: ``batch_size`` points per ask() maximising
  qLogNoisyExpectedImprovement (baseline: every evaluated point, pruned),
  with ``mc_samples`` quasi-Monte-Carlo samples, by ``optimize_acqf`` with
  ``num_restarts`` L-BFGS-B starts picked from ``raw_samples`` random ones:
  small numbers, so an iteration takes about a second or less in 3-D and a
  few seconds at most in 18-D (docs/tuners.md gives the measurements).
  The last batch is cut to what the budget has left.
* A proposal that repeats an evaluated point (or another in its batch) is
  replaced by the next Sobol point: a caching problem would answer it from
  its cache, with no new information.
* Failed evaluations (+inf) enter the model as
  ``AskTellTuner.with_failures_replaced`` (worse than every cost seen). A
  model fit or acquisition optimisation that fails numerically
  (``ModelFittingError``, a non-PSD kernel) gives that batch from the Sobol
  sequence instead; ``fallback_batches`` counts such batches.
* Incumbent: the best-observed point is ``result`` (as for every tuner);
  ``reported_points()['recommended']`` is the evaluated point of the lowest
  posterior mean cost, the noise-aware choice, which fj-bench validates beside it.
* Determinism and speed: double precision on the CPU, one torch thread while
  the tuner works (restored after): matrices of a few hundred rows gain
  nothing from intra-op threads, which only contend with the bench's
  workers for the cores (a fit took 0.2 s on one thread and up to 5 s on
  two, measured on the shared 2-core machine), and a fixed thread count fixes the
  order of every sum. The Sobol scrambling seed and each iteration's torch
  seed are drawn from the tuner's generator, and torch's global random state
  is restored after each use (``fork_rng``), so a run is bit-reproducible for
  its seed and leaves other torch users alone.
"""

from __future__ import annotations

import contextlib
import warnings

import numpy as np

from optimizers.budget import budget_free_from
from optimizers.checks import one_of, positive_int
from optimizers.interfaces import AskTellTuner
from optimizers.points import point_keys
from optimizers.registry import register

from .optional import require

#: cost_transform choices: how a cost enters the GP (see "Settings and why")
COST_TRANSFORMS = ("bilog", "none")
#: Sobol points tried in place of one repeated proposal before the box counts as exhausted (a box
#: of a few floats, all told, has no new point, and the search would otherwise loop for ever).
MAX_REPEAT_REDRAWS = 64


def initial_design_size(dim: int, budget: int | None) -> int:
    """Sobol points before the first model: min(2 d + 1, max(2, budget // 5)), at most the budget."""
    if budget is None:
        return 2 * dim + 1
    return min(2 * dim + 1, max(2, budget // 5), budget)


@register("bo-gp")
class GaussianProcessBO(AskTellTuner):
    """BoTorch SingleTaskGP (inferred noise) + qLogNoisyExpectedImprovement after a Sobol design.

    Parameters
    ----------
    batch_size : int >= 1
        Points proposed per ask() once the model runs (1: sequential BO).
    n_initial : int >= 1 or None
        Sobol points before the first model (None: `initial_design_size`).
    num_restarts : int >= 1
        L-BFGS-B starts of the acquisition optimiser (4).
    raw_samples : int >= 1
        Random points from which those starts are picked (128).
    mc_samples : int >= 1
        Quasi-Monte-Carlo samples of the acquisition value (128).
    cost_transform : {'bilog', 'none'}
        How a cost enters the GP (see the module docstring).
    """

    requires = ("botorch",)  # the `strong` extra; plans of "every tuner" skip it without

    @classmethod
    def anytime_from(cls, dim: int) -> int:
        """From the budget at which the initial design is its full 2 d + 1 points (``initial_design_size``)."""
        return budget_free_from(2 * dim + 1)

    def __init__(self, bounds, seed, budget=None, *, batch_size: int = 1, n_initial: int | None = None,
                 num_restarts: int = 4, raw_samples: int = 128, mc_samples: int = 128,
                 cost_transform: str = "bilog"):
        super().__init__(bounds, seed, budget)
        self.batch_size = positive_int("batch_size", batch_size)
        self.n_initial = (initial_design_size(self.dim, self.budget) if n_initial is None
                          else positive_int("n_initial", n_initial))
        self.num_restarts = positive_int("num_restarts", num_restarts)
        self.raw_samples = positive_int("raw_samples", raw_samples)
        self.mc_samples = positive_int("mc_samples", mc_samples)
        self.cost_transform = one_of("cost_transform", cost_transform, COST_TRANSFORMS)
        torch = require("torch", "torch", "bo-gp")
        require("botorch", "botorch", "bo-gp")  # fail at construction, not at the first model
        self._torch = torch
        self._sobol = torch.quasirandom.SobolEngine(self.dim, scramble=True,
                                                    seed=int(self.rng.integers(2**31 - 1)))
        self._unit_points: list[np.ndarray] = []  # every complete batch told, unit cube
        self._costs: list[np.ndarray] = []
        self._initial_left = self.n_initial
        self._recommended: tuple[int, np.ndarray] | None = None  # (points told, point) cache
        self.fallback_batches = 0
        self._exhausted = False  # no new point found in MAX_REPEAT_REDRAWS tries (see _without_repeats)

    # ------------------------------------------------------------------ ask/tell
    def _ask(self) -> np.ndarray:
        remaining = np.inf if self.budget is None else max(1, self.budget - len(self._told_points))
        if self._initial_left > 0:  # the whole Sobol design is one batch
            size = int(min(self._initial_left, remaining))
            self._initial_left -= size
            return self._to_box(self._sobol_points(size))
        return self._to_box(self._model_batch(int(min(self.batch_size, remaining))))

    def _tell(self, X: np.ndarray, costs: np.ndarray) -> None:
        self._unit_points.append((X - self.lower) / self.width)
        self._costs.append(np.asarray(costs, dtype=float))

    def reported_points(self) -> dict[str, np.ndarray]:
        """``{'recommended': x}``: the evaluated point of the lowest posterior mean cost (none before a model)."""
        told = sum(len(block) for block in self._unit_points)
        if told < 2:
            return {}
        if self._recommended is None or self._recommended[0] != told:
            self._recommended = (told, self._lowest_posterior_mean_point())
        return {"recommended": self._recommended[1].copy()}

    # ----------------------------------------------------------------- the model
    def _sobol_points(self, size: int) -> np.ndarray:
        return self._sobol.draw(size, dtype=self._torch.float64).numpy()

    def _to_box(self, unit: np.ndarray) -> np.ndarray:
        return self.clip_to_box(self.lower + np.clip(unit, 0.0, 1.0) * self.width)

    @contextlib.contextmanager
    def _torch_session(self, seed: int):
        """Seed torch, one thread, warnings off; torch's random state and thread count restored after."""
        torch = self._torch
        threads = torch.get_num_threads()
        with torch.random.fork_rng(devices=[]), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # BoTorch's numerical and input-data warnings
            torch.manual_seed(seed)
            torch.set_num_threads(1)
            try:
                yield
            finally:
                torch.set_num_threads(threads)

    def _training_data(self):
        torch = self._torch
        costs = self.with_failures_replaced(np.concatenate(self._costs))
        if self.cost_transform == "bilog":
            costs = np.sign(costs) * np.log1p(np.abs(costs))
        train_x = torch.as_tensor(np.vstack(self._unit_points), dtype=torch.float64)
        train_y = torch.as_tensor(-costs, dtype=torch.float64).unsqueeze(-1)  # BoTorch maximises
        return train_x, train_y

    def _fitted_model(self, train_x, train_y):
        from botorch.fit import fit_gpytorch_mll
        from botorch.models import SingleTaskGP
        from gpytorch.mlls import ExactMarginalLogLikelihood

        model = SingleTaskGP(train_x, train_y)
        fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
        return model

    def _model_batch(self, size: int) -> np.ndarray:
        """``size`` proposals (unit cube) maximising qLogNEI; Sobol points where the model fails."""
        from botorch.acquisition.logei import qLogNoisyExpectedImprovement
        from botorch.optim import optimize_acqf
        from botorch.sampling import SobolQMCNormalSampler

        torch = self._torch
        seed = int(self.rng.integers(2**31 - 1))
        train_x, train_y = self._training_data()
        with self._torch_session(seed):
            try:
                model = self._fitted_model(train_x, train_y)
                sampler = SobolQMCNormalSampler(sample_shape=torch.Size([self.mc_samples]), seed=seed)
                acquisition = qLogNoisyExpectedImprovement(model, X_baseline=train_x, sampler=sampler,
                                                           prune_baseline=True)
                unit_cube = torch.stack([torch.zeros(self.dim, dtype=torch.float64),
                                         torch.ones(self.dim, dtype=torch.float64)])
                candidates, _ = optimize_acqf(acquisition, bounds=unit_cube, q=size,
                                              num_restarts=self.num_restarts, raw_samples=self.raw_samples,
                                              options={"maxiter": 200})
                unit = candidates.detach().numpy().astype(float)
            except _numerical_errors():
                self.fallback_batches += 1
                return self._sobol_points(size)
        return self._without_repeats(unit)

    def _without_repeats(self, unit: np.ndarray) -> np.ndarray:
        """Replace each proposal that repeats a told point or an earlier row by the next Sobol point;
        after MAX_REPEAT_REDRAWS repeats in a row the row is kept and the tuner stops (`_stop`)."""
        seen = set(self._told_points)
        unit = np.clip(unit, 0.0, 1.0)
        for row, key in enumerate(point_keys(self._to_box(unit))):
            tries = 0
            while key in seen and tries < MAX_REPEAT_REDRAWS:
                unit[row] = self._sobol_points(1)[0]
                key = point_keys(self._to_box(unit[row:row + 1]))[0]
                tries += 1
            self._exhausted = self._exhausted or key in seen
            seen.add(key)
        return unit

    def _stop(self) -> dict:
        return {"no_new_point": MAX_REPEAT_REDRAWS} if self._exhausted else {}

    def _lowest_posterior_mean_point(self) -> np.ndarray:
        """The told point (box units) whose posterior mean cost is lowest; the best observed if the fit fails."""
        torch = self._torch
        train_x, train_y = self._training_data()
        with self._torch_session(self.seed):
            try:
                model = self._fitted_model(train_x, train_y)
                with torch.no_grad():
                    mean = model.posterior(train_x).mean.squeeze(-1).numpy()
                row = int(np.argmax(mean))  # the GP models -cost
            except _numerical_errors():
                row = int(np.argmax(train_y.squeeze(-1).numpy()))
        return self._to_box(train_x[row:row + 1].numpy())[0]


def _numerical_errors() -> tuple:
    """The exceptions of a GP fit or acquisition optimisation that fails numerically."""
    from botorch.exceptions.errors import ModelFittingError
    from linear_operator.utils.errors import NanError, NotPSDError

    return (ModelFittingError, NotPSDError, NanError)
