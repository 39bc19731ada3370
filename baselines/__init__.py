"""Baseline tuners, each registered in ``optimizers.registry`` under its name.

=============  ======================================  ===========================
name           algorithm                               implementation
=============  ======================================  ===========================
pso            particle swarm, Clerc constriction      own (``baselines.pso``)
de             differential evolution                  scipy (``baselines.de``)
cmaes          CMA-ES with restarts                    pycma (``baselines.cmaes``)
nelder-mead    Nelder-Mead simplex with restarts       scipy (``baselines.nelder_mead``)
random         uniform random search                   own (``baselines.random_search``)
tpe            tree-structured Parzen estimator        optuna (``baselines.tpe``)
bo-gp          GP Bayesian optimisation, qLogNEI       BoTorch (``baselines.bo_gp``)
ngopt          Nevergrad's algorithm selector NGOpt    nevergrad (``baselines.ngopt``)
=============  ======================================  ===========================

``bo-gp`` and ``ngopt`` need the ``strong`` extra and are registered through their own
entry points (pyproject.toml), not by this package's import.

The task's gain box and the paper's gains are ``fj_gym.constants``; the fixed reference
points scored beside every tuner (no PID, the paper's gains) are ``fj_gym.bench.plans.REFERENCES``;
the Ziegler-Nichols autotune, a one-shot procedure
on this arm's closed loop, is ``fj_gym.tuning.ziegler_nichols``.
"""

from . import cmaes, de, nelder_mead, pso, random_search, tpe  # noqa: F401  (registers them)
