"""RL as a budgeted ask/tell tuner: `ppo-tuner` (and, as a bench plugin, `sac-tuner`, `td3-tuner`).

The tuner sees what every other tuner sees: a box and the cost of each point it proposes. So
the RL problem is a bandit with one constant observation: an SB3 agent whose action (in
[−1, 1]^d, mapped affinely onto the box) is the gain vector and whose reward is −cost (floored at
`reward_floor`; J itself is bounded, a finished run at J_CAP = 3 and a diverged one at most 4).

How ask/tell drives SB3: `model.learn` runs in a helper thread on `BanditVecEnv`, a VecEnv
whose `step_wait` hands the agent's batch of `n_envs` actions to `ask()` and waits for
`tell()` to bring back their costs. The two threads take turns (never run together), so a run
is as deterministic as SB3 itself with the same seed.

Budget: **every env step is one evaluation**. `ask()` never hands out more points than the
budget has left (the last training batch is cut short), so the tuner never asks for more than
`budget` points; `minimize_problem` and the problem stay the authority on what is charged
(a repeated point is a free cache hit, so charged ≤ asked ≤ budget).

What it reports:

* `result.best_x` (what `fj-bench` scores, like every tuner's): the best point met during
  training, **including** the deterministic policy's final proposal, because
* with `final_policy_evaluation=True` (default) the last evaluation of the budget is reserved
  for the deterministic policy's action after training; that point and its training cost are
  `policy_x` and `policy_cost` (in the tuner's coordinates: the unit box in `fj-bench`), and
  `reported_points()` returns it as ``{"policy": policy_x}``, so `fj-bench` validates it on the
  same held-out draws as the incumbent (row fields `policy_val_cost`, `policy_val_se`).

torch and stable-baselines3 are imported when a tuner is built, not when this module registers it.
"""
from __future__ import annotations

import queue
import threading

import numpy as np

from optimizers.interfaces import AskTellTuner
from optimizers.registry import register
from optimizers.checks import positive_int

#: per-algorithm defaults for budgets of tens to a few thousand evaluations (batch = n_envs points)
DEFAULT_HYPERPARAMS = {
    "ppo": {"n_steps": 4, "batch_size": 16, "n_epochs": 10, "learning_rate": 1e-3, "ent_coef": 0.0,
            "gamma": 0.0, "policy_kwargs": {"net_arch": [32, 32], "log_std_init": -0.5}},
    "sac": {"learning_starts": 16, "batch_size": 32, "train_freq": 1, "gradient_steps": 4, "learning_rate": 1e-3,
            "buffer_size": 10000, "gamma": 0.0, "policy_kwargs": {"net_arch": [32, 32]}},
    "td3": {"learning_starts": 16, "batch_size": 32, "train_freq": 1, "gradient_steps": 4, "learning_rate": 1e-3,
            "buffer_size": 10000, "gamma": 0.0, "noise_std": 0.2, "policy_kwargs": {"net_arch": [32, 32]}},
}
#: PPO's first update comes by budget / this many evaluations (its rollout n_envs × n_steps)
FIRST_UPDATE_FRACTION = 4
#: PPO's default batch (`n_envs` points) and rollout (`n_steps` batches) at budgets >= 128
PPO_N_ENVS, PPO_N_STEPS = 8, DEFAULT_HYPERPARAMS["ppo"]["n_steps"]
#: the smallest rollout SB3's PPO trains on (its advantage normalisation needs two samples)
PPO_MIN_ROLLOUT = 2
#: seconds `close()` waits for the learner thread to leave SB3
JOIN_TIMEOUT_S = 30.0


class _StopLearning(Exception):
    """Raised inside the learner thread's env step to end `model.learn` when the tuner closes."""


def _bandit_vec_env_class():
    from gymnasium import spaces
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv

    class BanditVecEnv(VecEnv):
        """`n_envs` one-step episodes with the constant observation [1]; rewards come from the tuner."""

        def __init__(self, n_envs: int, dim: int, exchange):
            self.render_mode = None
            self.exchange = exchange
            super().__init__(n_envs, spaces.Box(-1.0, 1.0, (1,), np.float32), spaces.Box(-1.0, 1.0, (dim,), np.float32))
            self._actions = None

        def _observations(self):
            return np.ones((self.num_envs, 1), dtype=np.float32)

        def reset(self):
            self._reset_seeds()
            self._reset_options()
            return self._observations()

        def step_async(self, actions):
            self._actions = np.asarray(actions, dtype=float).reshape(self.num_envs, -1)

        def step_wait(self):
            rewards = self.exchange(self._actions)
            infos = [{"terminal_observation": np.ones(1, dtype=np.float32), "TimeLimit.truncated": False}
                     for _ in range(self.num_envs)]
            return self._observations(), rewards.astype(np.float32), np.ones(self.num_envs, dtype=bool), infos

        def close(self):
            pass

        def get_attr(self, attr_name, indices=None):
            if attr_name == "render_mode":
                return [None for _ in self._get_indices(indices)]
            raise AttributeError(attr_name)

        def set_attr(self, attr_name, value, indices=None):
            raise AttributeError(attr_name)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            raise AttributeError(method_name)

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False for _ in self._get_indices(indices)]

    return BanditVecEnv


class RLTuner(AskTellTuner):
    """An SB3 agent as an ask/tell tuner (see the module docstring).

    Parameters
    ----------
    n_envs : int or None
        Points per ask (the agent's vector-env width): one batch of the problem's vector env.
        None: 8 (PPO: fewer at a small budget, see `ppo_rollout`).
    hyperparams : dict or None
        SB3 constructor keywords over DEFAULT_HYPERPARAMS[algorithm] (`noise_std` for TD3's
        Gaussian action noise, in [−1, 1] action units).
    reward_floor : float
        Rewards are max(−cost, reward_floor) (costs in the problem's units; J = 1 is untuned).
    final_policy_evaluation : bool
        Spend the budget's last evaluation on the deterministic policy's action (`policy_x`).
    """

    algorithm = "ppo"

    def __init__(self, bounds, seed, budget=None, *, n_envs: int | None = None, hyperparams: dict | None = None,
                 reward_floor: float = -10.0, final_policy_evaluation: bool = True):
        super().__init__(bounds, seed, budget)
        if self.budget is None:
            raise ValueError("budget: an RL tuner sizes its training by its budget; give one")
        self.n_envs = PPO_N_ENVS if n_envs is None else positive_int("n_envs", n_envs)
        self.reward_floor = float(reward_floor)
        if not np.isfinite(self.reward_floor):
            raise ValueError(f"reward_floor: expected a finite number, got {reward_floor!r}")
        self.final_policy_evaluation = bool(final_policy_evaluation)
        self.hyperparams = dict(DEFAULT_HYPERPARAMS[self.algorithm])
        if self.algorithm == "ppo" and n_envs is None and "n_steps" not in (hyperparams or {}):
            self.n_envs, rollout = ppo_rollout(self.budget)
            self.hyperparams.update(rollout)
        self.hyperparams.update(hyperparams or {})
        self.policy_x: np.ndarray | None = None
        self.policy_cost: float | None = None
        self.asked = 0  # points handed out by ask(): each is one env step, one evaluation
        self._to_tuner: queue.Queue = queue.Queue()
        self._to_learner: queue.Queue = queue.Queue()
        self._thread: threading.Thread | None = None
        self._phase = "training"  # training -> policy -> done
        self._batch_is_full = False
        self._learner_running = False  # True from handing the learner rewards until it asks again
        self._waiting_actions: np.ndarray | None = None  # the batch the blocked learner waits on
        self.model = self._build_model()

    # ------------------------------------------------------------ the agent
    def _build_model(self):
        import stable_baselines3

        from .train import algorithm_kwargs

        settings = dict(self.hyperparams)
        noise_std = settings.pop("noise_std", None)
        zoo_entry = dict(settings, **({"noise_type": "normal", "noise_std": noise_std} if noise_std else {}))
        kwargs = algorithm_kwargs(self.algorithm, zoo_entry, self.dim)
        venv = _bandit_vec_env_class()(self.n_envs, self.dim, self._exchange)
        algorithm = getattr(stable_baselines3, self.algorithm.upper())
        return algorithm("MlpPolicy", venv, seed=self.seed, device="cpu", verbose=0, **kwargs)

    def _exchange(self, actions: np.ndarray) -> np.ndarray:
        """Learner side: give the actions to ask(), wait for the rewards from tell()."""
        self._to_tuner.put(("actions", actions))
        message = self._to_learner.get()
        if message is None:
            raise _StopLearning
        return message

    def _learn(self) -> None:
        try:
            # learn() never reaches this many steps: the tuner stops it when the budget is spent.
            self.model.learn(total_timesteps=max(self.budget, self.n_envs) * 4)
        except _StopLearning:
            return
        except BaseException as exc:  # noqa: BLE001 - re-raised in the tuner's thread by ask()
            self._to_tuner.put(("error", exc))
            return
        self._to_tuner.put(("finished", None))

    def _to_box(self, actions: np.ndarray) -> np.ndarray:
        unit = 0.5 * (np.clip(actions, -1.0, 1.0) + 1.0)
        return self.clip_to_box(self.lower + unit * self.width)

    def _policy_action(self) -> np.ndarray:
        action, _ = self.model.predict(np.ones((1, 1), dtype=np.float32), deterministic=True)
        return self._to_box(np.asarray(action, dtype=float).reshape(1, -1))

    # --------------------------------------------------------- ask and tell
    def _ask(self) -> np.ndarray:
        reserved = 1 if self.final_policy_evaluation else 0
        training_left = self.budget - self.asked - reserved
        if self._phase == "training":
            if self._thread is None:
                self._thread = threading.Thread(target=self._learn, name=f"{self.name}-learner", daemon=True)
                self._learner_running = True
                self._thread.start()
            if self._learner_running:
                # Wait until the learner blocks in its next env step: only then is the model idle.
                kind, payload = self._to_tuner.get()
                self._learner_running = False
                if kind == "error":
                    raise payload
                if kind == "actions":
                    self._waiting_actions = payload
                else:
                    self._phase = "policy"  # learn() finished by itself
            if self._phase == "training" and training_left > 0:
                keep = min(self.n_envs, training_left)
                self._batch_is_full = keep == self.n_envs
                self.asked += keep
                return self._to_box(self._waiting_actions[:keep])
            self._phase = "policy"
        if self._phase == "policy" and self.final_policy_evaluation and self.asked < self.budget:
            self._phase = "policy-asked"
            self.policy_x = self._policy_action()[0]
            self.asked += 1
            return self.policy_x[None, :]
        self._phase = "done"
        return np.empty((0, self.dim))

    def _tell(self, X: np.ndarray, costs: np.ndarray) -> None:
        if self._phase == "policy-asked":
            self.policy_cost = float(costs[0])
            self._phase = "done"
            return
        if self._batch_is_full:
            rewards = np.maximum(-self.with_failures_replaced(costs), self.reward_floor)
            self._waiting_actions = None
            self._learner_running = True
            self._to_learner.put(rewards)
        else:
            self._phase = "policy"  # a cut-short last batch ends training: the agent never sees it

    def reported_points(self) -> dict[str, np.ndarray]:
        """{'policy': policy_x} once the final policy's point was evaluated (fj-bench validates it)."""
        return {} if self.policy_x is None else {"policy": self.policy_x.copy()}

    def _stop(self) -> dict:
        return {"policy_evaluated": True} if self._phase == "done" and self.policy_x is not None else {}

    def close(self) -> None:
        """Stop the learner thread (it leaves SB3 through an exception at its next env step)."""
        thread, self._thread = self._thread, None
        if thread is not None and thread.is_alive():
            self._to_learner.put(None)
            thread.join(JOIN_TIMEOUT_S)


def ppo_rollout(budget: int) -> tuple[int, dict]:
    """(n_envs, {n_steps, batch_size}) of PPO for ``budget``: the first update (after n_envs × n_steps
    evaluations) comes by budget / FIRST_UPDATE_FRACTION, with the defaults (8 envs × 4 steps,
    batches of 16) from a budget of 128 on. n_steps stays a power of two so that batch_size divides
    the rollout. Below a budget of FIRST_UPDATE_FRACTION × PPO_MIN_ROLLOUT (8) the smallest rollout
    (2) comes later than budget / 4, and the bench does not list ppo-tuner there."""
    rollout = max(PPO_MIN_ROLLOUT, int(budget) // FIRST_UPDATE_FRACTION)
    n_envs = min(PPO_N_ENVS, rollout)
    n_steps = 1
    while 2 * n_steps <= min(PPO_N_STEPS, rollout // n_envs):
        n_steps *= 2
    batch_size = min(DEFAULT_HYPERPARAMS["ppo"]["batch_size"], n_envs * n_steps)
    return n_envs, {"n_steps": n_steps, "batch_size": batch_size}


@register("ppo-tuner")
class PPOTuner(RLTuner):
    """PPO (SB3) as a budgeted tuner: batches of `n_envs` points, an update every `n_steps` batches."""

    algorithm = "ppo"


class SACTuner(RLTuner):
    """SAC (SB3) as a budgeted tuner; registered as `sac-tuner` by `baselines.rl.offpolicy_tuners`."""

    algorithm = "sac"


class TD3Tuner(RLTuner):
    """TD3 (SB3) as a budgeted tuner; registered as `td3-tuner` by `baselines.rl.offpolicy_tuners`."""

    algorithm = "td3"
