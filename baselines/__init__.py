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
=============  ======================================  ===========================

Not registered (not ask/tell tuners), imported on their own:

* ``baselines.references``: the fixed reference points "no PID" and "paper
  gains (10, 23, 25)", and the paper's gain box ``PID_BOUNDS``;
* ``baselines.ziegler_nichols``: the classical control baseline, a per-joint
  Ziegler-Nichols ultimate-sensitivity autotune of the torque loop through the
  closed-loop API (one-shot; its cost is the number of closed-loop runs).
"""

from . import cmaes, de, nelder_mead, pso, random_search, tpe  # noqa: F401  (registers them)
