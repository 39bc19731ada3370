"""`FlexJointClearance-v0`: tune the PID torque loop of a flexible-joint arm with joint clearance."""
from __future__ import annotations

import numpy as np
import gymnasium as gym
from gymnasium import spaces

from ..constants import N_JOINTS, PID_HIGH, PID_LOW
from ..sim.closed_loop import pid_gain_matrix, run_episodes, trajectory
from ..task.episode import DEFAULT_CONTROLLER_GAINS, DEFAULT_STEP, prepare_baselines, score, start_episode
from ..task.metrics import CostWeights, EpisodeMetrics
from ..task.scenario_sets import DEFAULT_DISTRIBUTION, check_set_name, scenario_set
from ..task.scenario_sets import set_size as set_size_of
from ..task.task_file import load_task
from . import features
from .options import apply_options, check_derived, check_options, controller_gains, numeric_array, resolve_scenario
from .render import draw, to_rgb

MODES = ("tuning", "scheduling")
DEFAULT_SEGMENT_S = 0.05


class FlexJointClearanceEnv(gym.Env):
    r"""
    ## Description

    A 6-DOF flexible-joint arm with radial clearance in every revolute joint
    (Lankarani–Nikravesh contact, stick–slip friction, generalized-α
    integration) follows a multi-joint reference under adaptive backstepping
    control with RBF networks and barrier Lyapunov functions. A discrete PID
    loop on a joint-torque error (T_s = 1 ms) corrects the torque demand; **the
    action is that PID's gain vector**. By default the error is e = τ_d − τ_s
    (τ_d the backstepping's link-side torque demand) and the PID is the scaled
    form κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd Δe/T_s; `pid_form="raw",
    pid_reference="pre"` is the paper's form, κ(Kp e + Ki Σe + Kd Δe) on
    e = τ_pre − τ_s (`fj_gym.control.backstepping`). A tool impact
    (default 200 N for 10 ms at t = 3 s) excites the clearances. The task is to
    choose gains that minimise the torque ripple and the settling time after
    the impact (SPEC §4).

    Two modes:

    * `mode="tuning"` (default): one `step` is one whole closed-loop episode
      with the given gains (`terminated=True` after it). This is the black-box
      problem every tuner (fish swarm, PSO, CMA-ES, RL as a tuner) solves.
    * `mode="scheduling"`: the action sets the gains for the next control
      segment (`segment_s`, default 50 ms); the episode ends at the scenario's
      end. A sequential MDP for RL.

    ## Action Space

    | mode | shape | meaning | bounds |
    |------|-------|---------|--------|
    | shared (default) | `(3,)` | `[Kp, Ki, Kd]` for all joints | Kp ∈ [−20, 20], Ki ∈ [−30, 30], Kd ∈ [−30, 30] |
    | `per_joint=True` | `(18,)` | `[Kp₁, Ki₁, Kd₁, …, Kp₆, Ki₆, Kd₆]` | the same box per joint |
    | `normalize_actions=True` | same | [−1, 1] mapped affinely onto the box | [−1, 1] |

    `float32` Box. Any real numeric dtype is accepted and cast to float64.
    Non-finite values, a wrong shape or a non-numeric dtype raise `ValueError`.
    Values outside the box are clipped into it and `info["action_clipped"]`
    is True. **For stable-baselines3 use `normalize_actions=True`** (SB3
    expects a symmetric [−1, 1] box; `gymnasium.wrappers.RescaleAction` does the
    same from the outside).

    ## Observation Space

    `float32` Box; every entry has finite bounds and is clipped into them (never NaN).

    | index | tuning mode | scheduling mode |
    |-------|-------------|-----------------|
    | 0–5 | clearance per joint [mm], [0, 5] | same |
    | 6 | payload [kg], [0, 10] | same |
    | 7 | impact time / episode length, [0, 1] | same |
    | 8 | impact peak [kN], [0, 2] | same |
    | 9 | friction scale, [0, 5] | same |
    | 10–15 | log₁₀ torque ripple A_j [N·m], [−6, 4] | segment RMS(e_τ,j) / no-PID RMS, [0, 100] |
    | 16–21 | settling time / post-impact window, [0, 1] | segment max\|e_τ,j\| / (2A⁰_j), [0, 100] |
    | 22–27 | log₁₀ RMS tracking error [rad], [−9, 1] | log₁₀ segment RMS tracking error [rad], [−9, 1] |
    | 28 | diverged flag {0, 1} | current gains normalised to [−1, 1] (3 or 18 entries) |
    | last | – | elapsed time / episode length, [0, 1] |

    In tuning mode the observation returned by `reset` carries the response
    features of the scenario's no-PID run, and the one returned by `step` those
    of the run with the chosen gains. In scheduling mode `reset` returns zero
    segment ratios, the lowest log-tracking value (−9) and zero (centre-of-box)
    gains.

    ## Rewards

    * tuning: `reward = −J`, the cost of SPEC §4:
      J = (w_A·ripple + w_T·settling + w_Q·tracking)/W + penalties, each term
      normalised by the same scenario without PID (J = 1 is untuned). A
      finished run's J saturates beyond J_CAP = `weights.cost_cap` (3: three times
      worse than untuned) below J_CAP + ¼; a diverged run costs J_CAP + 1 − ½ (t_diverged / T),
      in [J_CAP + ½, J_CAP + 1] (`fj_gym.task.metrics.diverged_cost`: behind
      every finished run, less the longer it survived), with
      `info["diverged"] = True` and `info["diverged_reason"]` naming the cause
      (an integrator failure as such, not as the controller's).
    * scheduling: `reward = −c_k`, c_k = (w_A/W)(T_seg/T) mean_j RMS_k(e_τ,j)/RMS⁰_j,
      the ripple term of J spread over the segments (W = w_A + w_T + w_Q), and
      the last step (the scenario's end or a divergence) pays the rest of J:
      an episode's return is −J, with J in [J_CAP + ½, J_CAP + 1] for a
      diverged one, as in tuning mode. The final step's `info["episode_metrics"]` holds the whole
      episode's metrics and J (not `info["episode"]`, which Gymnasium's and
      SB3's episode statistics own).

    ## Starting State

    The arm rests at the reference start pose x_d(0) with every journal
    seated at its static Hertz penetration under gravity; the controller's
    RBF weights and PID state are zero. The scenario is set by the constructor
    keywords and `reset(options=...)` (below); with `randomize`, the ranges are
    drawn from the env's `np_random` at each reset.

    ## Episode End

    tuning: after one step (`terminated=True`). scheduling: at the scenario's
    end, or at a divergence (non-finite state, |q − x_d| > 1 rad, a barrier
    breach of 100 ms, exploding adaptation, integrator failure), both with
    `terminated=True`. `truncated` is always False (wrap in `TimeLimit` to cut).

    ## Arguments

    | keyword | default | meaning |
    |---------|---------|---------|
    | `scenario` | `"paper"` | a registered scenario name (`paper`, `short`, `clearance-0` … `clearance-0.5`) or a `Scenario` |
    | `task_file` | `None` | a TOML task file (docs/task-file.md): its arm, scenario, cost weights, gain box, `per_joint`, controller settings (`[controller]`) and the sizes, jitter and ranges of its `train` and `validation` sets replace the defaults; the keywords below still win over it, except `scenario`, which it excludes |
    | `mode` | `"tuning"` | `"tuning"` or `"scheduling"` |
    | `per_joint` | `False` | 18-D per-joint gains instead of 3-D shared gains |
    | `normalize_actions` | `False` | action space [−1, 1] mapped onto the gain box |
    | `segment_s` | `0.05` | scheduling segment [s], a whole number of control ticks |
    | `weights` | `CostWeights()` | cost weights w_A, w_T and penalties |
    | `render_mode` | `None` | `"rgb_array"` or `"human"` |
    | `pid_form` | `None` (`"scaled"`, or the task file's) | the PID's form: `"scaled"` (κ_P Kp e + κ_I Ki T_s Σe + κ_D Kd Δe/T_s) or `"raw"` (the paper's κ(Kp e + Ki Σe + Kd Δe)); `ControllerGains.pid_form` |
    | `pid_reference` | `None` (`"demand"`, or the task file's) | the PID's torque error: `"demand"` (e = τ_d − τ_s) or `"pre"` (the paper's e = τ_pre − τ_s); `ControllerGains.pid_reference` |
    | `clearance_mm`, `payload_kg`, `impact_time_s`, `impact_peak_N`, `impact_duration_s`, `impact_direction`, `friction_scale`, `randomize` | `None` | default scenario options for every reset; `reset(options=...)` takes the same keys for one reset |
    | `scenario_set` | `None` | `"train"` or `"validation"`: each reset takes a draw of that fixed set around the (optioned) scenario, `reset(options={"draw": k})` picks draw k, otherwise one is drawn from `np_random` (see `fj_gym.task.scenario_sets`); with `randomize`, every draw of the set also takes those fields from their ranges (a fixed sample of the ranges, its baselines cached) |
    | `set_size` | `None` | number of draws of the set (default 8 for train, 128 for validation) |

    Reset options: `clearance_mm` (one number or 6, [0, 5] mm), `payload_kg`
    ([0, 10]), `impact_time_s` (in [ramp_s, T − impact_duration_s]: after the
    motion's ramp-in, with the pulse ending by T; `short`: [0.4, 0.99] s,
    `paper`: [0.5, 4.99] s), `impact_peak_N` ([0, 2000]),
    `impact_duration_s` ([1e-3, 0.1]), `impact_direction` (3-vector),
    `friction_scale` ([0, 5]) and `randomize`, a dict `{key: (lo, hi)}` over
    `clearance_mm`, `payload_kg`, `impact_peak_N`, `impact_time_s`,
    `impact_duration_s`, `friction_scale` and `clearance_scale` ([0, 4], one
    factor on every joint's clearance; not with `clearance_mm`). A bad key or value raises
    `ValueError` naming the key; a randomize range is checked whole (both
    ends and the impact-window constraints) when it is given.

    `pid_form` and `pid_reference` are constructor keywords only (a bad value
    raises `ValueError` naming the keyword and its allowed values). Whatever the
    form, J is normalised by the scenario's no-PID run, which does not depend
    on it: every form of a draw is scored against the same baseline.

    ```python
    import gymnasium as gym
    import fj_gym  # registers the env
    env = gym.make("FlexJointClearance-v0", scenario="short")
    obs, info = env.reset(seed=0, options={"clearance_mm": 0.5})
    obs, reward, terminated, truncated, info = env.step([10.0, 23.0, 25.0])
    paper_form = gym.make("FlexJointClearance-v0", scenario="short", pid_form="raw", pid_reference="pre")
    ```

    ## Info

    tuning: every metric of the episode (`cost`, `ripple_Nm`, `ripple_Nmm`,
    `ripple_rms_Nm`, `settling_s`, `never_settled`, `tracking_max_rad`,
    `tracking_rms_rad`, `tool_deviation_max_mm`, `barrier_violations`,
    `peak_contact_force_N`, `contact_events`, `energy_J`, `diverged`,
    `diverged_reason`, `steps`, `max_z1_rad`, `max_z2_rad_s`), plus `gains`
    (the applied box gains), `action_clipped` and `scenario`. Metrics that a
    diverged run cannot have are +inf, never NaN. Wall time is not in `info`
    (it would break determinism).

    scheduling: `segment_cost` (the step's cost, −reward), `segment_rms_Nm`, `time_s`,
    `gains`, `action_clipped`, `diverged`, `diverged_reason`, `scenario`, and on the
    episode's last step `episode_metrics` (the tuning-mode metrics of the whole episode).

    ## Version History

    * v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 4}

    def __init__(self, scenario=None, mode: str = "tuning", per_joint: bool | None = None,
                 normalize_actions: bool = False, segment_s: float = DEFAULT_SEGMENT_S,
                 weights: CostWeights | None = None, render_mode: str | None = None, clearance_mm=None,
                 payload_kg=None, impact_time_s=None, impact_peak_N=None, impact_duration_s=None,
                 impact_direction=None, friction_scale=None, randomize=None, scenario_set=None, set_size=None,
                 pid_form: str | None = None, pid_reference: str | None = None, task_file=None):
        #: the loaded task file (None: the built-in defaults)
        self.task = None if task_file is None else _task(task_file, scenario)
        if self.task is not None:
            scenario, weights = self.task.scenario, weights or self.task.weights
            per_joint = self.task.per_joint if per_joint is None else per_joint
        self._base = resolve_scenario("paper" if scenario is None else scenario)
        per_joint = False if per_joint is None else per_joint
        #: the backstepping controller (the task file's `[controller]`, else the default `ControllerGains`)
        #: in the PID form and error reference given (None: the controller's own)
        self.controller_gains = controller_gains(pid_form, pid_reference,
                                                 DEFAULT_CONTROLLER_GAINS if self.task is None else self.task.controller)
        if scenario_set is not None:
            check_set_name(scenario_set)
        self.scenario_set = scenario_set
        task_set = None if self.task is None or scenario_set is None else self.task.sets[scenario_set]
        if set_size is None and task_set is not None:
            set_size = task_set.size
        self.set_size = None if scenario_set is None else set_size_of(scenario_set, set_size)
        #: the set's jitter around the base and its default randomize ranges (the task file's, if any)
        self._set_distribution = DEFAULT_DISTRIBUTION if task_set is None else task_set.distribution
        self._set_ranges = None if task_set is None else task_set.ranges
        if mode not in MODES:
            raise ValueError(f"mode: expected one of {MODES}, got {mode!r}")
        for name, flag in (("per_joint", per_joint), ("normalize_actions", normalize_actions)):
            if not isinstance(flag, (bool, np.bool_)):
                raise ValueError(f"{name}: expected a bool, got {flag!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode: expected None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r}")
        if weights is not None and not isinstance(weights, CostWeights):
            raise ValueError(f"weights: expected a CostWeights, got {type(weights).__name__}")
        self.mode = mode
        self.per_joint = bool(per_joint)
        self.normalize_actions = bool(normalize_actions)
        self.weights = weights or CostWeights()
        self.render_mode = render_mode
        self.segment_ticks = self._segment_ticks(segment_s)
        self._defaults = check_options({"clearance_mm": clearance_mm, "payload_kg": payload_kg,
                                        "impact_time_s": impact_time_s, "impact_peak_N": impact_peak_N,
                                        "impact_duration_s": impact_duration_s,
                                        "impact_direction": impact_direction, "friction_scale": friction_scale,
                                        "randomize": randomize}, self._base)
        # Cross-field checks of the defaults and whole randomize ranges now, not at some reset.
        check_derived(self._base, self._defaults)
        self.gain_dim = 3 * N_JOINTS if self.per_joint else 3
        # the paper's box (fj_gym.constants) or the task file's, per joint tiled over the joints; copies, writable
        if self.task is not None:
            self.gain_low, self.gain_high = self.task.gain_box(self.per_joint)
        else:
            self.gain_low = np.tile(PID_LOW, N_JOINTS if self.per_joint else 1)
            self.gain_high = np.tile(PID_HIGH, N_JOINTS if self.per_joint else 1)
        if self.normalize_actions:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(self.gain_dim,), dtype=np.float32)
        else:
            self.action_space = spaces.Box(self.gain_low.astype(np.float32), self.gain_high.astype(np.float32),
                                           dtype=np.float32)
        layout = features.tuning_layout() if mode == "tuning" else features.scheduling_layout(self.gain_dim)
        self.observation_names = tuple(entry[0] for entry in layout)
        low, high = features.bounds(layout)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._obs_low, self._obs_high = low, high
        self.scenario = None
        self._baseline = None
        self._episode = None
        self._traj = None
        self._done = True
        self._pid_gains = np.zeros(self.gain_dim)
        self._pending = None
        self._figure = None

    # ------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        scenario = self.begin_reset(seed, options)
        return self.finish_reset(prepare_baselines([scenario], self.controller_gains, DEFAULT_STEP)[0])

    def step(self, action):
        pid_gains, clipped = self.check_action(action)
        episode, pid, tick_end = self.begin_step(pid_gains, clipped)
        run_episodes([episode], pid[None], [True], tick_end)
        return self.finish_step()

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.render_mode == "human":
            import matplotlib.pyplot as plt

            if self._figure is None:
                self._figure = plt.figure(figsize=(9.6, 4.8))
            self._draw(self._figure)
            self._figure.canvas.draw_idle()
            plt.pause(0.001)
            return None
        from .render import _figure

        figure = _figure()
        self._draw(figure)
        return to_rgb(figure)

    def close(self):
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure)
            self._figure = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_figure"] = None
        return state

    # ------------------------------------------------------- action handling
    def check_action(self, action) -> tuple[np.ndarray, bool]:
        """(PID gains in the box (gain_dim,), clipped?) from an action; ValueError on bad input."""
        array = numeric_array(action, "action", (self.gain_dim,))
        if not np.all(np.isfinite(array)):
            raise ValueError(f"action must be finite, got {array.tolist()}")
        if self.normalize_actions:
            clipped = bool(np.any(np.abs(array) > 1.0))
            array = np.clip(array, -1.0, 1.0)
            return self.gain_low + 0.5 * (array + 1.0) * (self.gain_high - self.gain_low), clipped
        clipped = bool(np.any((array < self.gain_low) | (array > self.gain_high)))
        return np.clip(array, self.gain_low, self.gain_high), clipped

    def normalized(self, gains) -> np.ndarray:
        """Gains in the box → [−1, 1]."""
        return 2.0 * (np.asarray(gains, dtype=float) - self.gain_low) / (self.gain_high - self.gain_low) - 1.0

    def _segment_ticks(self, segment_s) -> int:
        try:
            seconds = float(segment_s)
        except (TypeError, ValueError):
            raise ValueError(f"segment_s: expected a number of seconds, got {segment_s!r}") from None
        period = self._base.control_period_s
        ticks = round(seconds / period) if np.isfinite(seconds) else 0
        if not (0 < seconds <= self._base.duration_s) or abs(ticks * period - seconds) > 1e-9 * max(1.0, seconds):
            raise ValueError(f"segment_s: must be a whole number of control periods ({period} s) in "
                             f"(0, {self._base.duration_s}] s, got {segment_s!r}")
        return int(ticks)

    # ------------------------------- reset and step in two halves (the vector env batches the middle)
    def begin_reset(self, seed, options):
        """First half of `reset`: seed, check `options`, pick the scenario and return it.

        Its no-PID baseline (`prepare_baselines`) goes to `finish_reset`.
        """
        super().reset(seed=seed)
        if options is not None and not isinstance(options, dict):
            raise ValueError(f"options: expected a dict, got {type(options).__name__}")
        options = dict(options or {})
        draw = options.pop("draw", None)
        merged = dict(self._defaults)
        merged.update(check_options(options, self._base))
        if self.scenario_set is None:
            if draw is not None:
                raise ValueError("draw: selects a draw of a scenario set; construct the env with scenario_set=...")
            self.scenario = apply_options(self._base, merged, self.np_random)
            return self.scenario
        ranges = merged.pop("randomize", None) or self._set_ranges
        base = apply_options(self._base, merged, None)
        draws = scenario_set(base, self.scenario_set, self.set_size, self._set_distribution, ranges)
        if draw is None:
            draw = int(self.np_random.integers(len(draws)))
        elif isinstance(draw, bool) or not isinstance(draw, (int, np.integer)) or not 0 <= draw < len(draws):
            raise ValueError(f"draw: expected an integer in [0, {len(draws)}), got {draw!r}")
        self.scenario = draws[int(draw)]
        return self.scenario

    def finish_reset(self, baseline):
        """Second half of `reset`, given the scenario's no-PID baseline (None: it diverged).

        Returns (observation, info).
        """
        self._baseline = baseline
        self._traj = None
        self._done = False
        self._pid_gains = np.zeros(self.gain_dim)
        self._cost_so_far = 0.0  # scheduling: the costs paid so far this episode
        if self.mode == "scheduling":
            self._episode = start_episode(self.scenario, self.controller_gains, DEFAULT_STEP)
            observation = self._observation(features.stats_before_any_segment(), np.zeros(self.gain_dim), 0.0)
        else:
            self._episode = None
            observation = self._observation(self._baseline_response())
        info = {"scenario": self.scenario.name, "baseline_diverged": baseline is None,
                "baseline_ripple_Nm": np.full(6, np.inf) if baseline is None else baseline.ripple_Nm.copy()}
        return observation, info

    def begin_step(self, pid_gains, clipped):
        """First half of `step`, on the PID gains from `check_action` (the controller's own gains
        are `self.controller_gains`: the default `ControllerGains` in the chosen PID form).

        Returns (episode, PID matrix (6, 3), tick_end) for `run_episodes`.
        """
        if self.scenario is None:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended; call reset() before step()")
        self._pid_gains = pid_gains
        pid = pid_gain_matrix(pid_gains)
        if self.mode == "tuning":
            self._episode = start_episode(self.scenario, self.controller_gains, DEFAULT_STEP)
            tick_end = self._episode.n_ticks + 1
        else:
            tick_end = self._episode.tick + self.segment_ticks
            if tick_end >= self._episode.n_ticks:
                tick_end = self._episode.n_ticks + 1
        self._pending = (self._episode.rows, clipped)
        return self._episode, pid, tick_end

    def finish_step(self):
        """Second half of `step`, once `run_episodes` ran the episode to tick_end.

        Returns (observation, reward, terminated, truncated, info).
        """
        first_row, clipped = self._pending
        self._pending = None
        if self.mode == "tuning":
            return self._finish_tuning(clipped)
        return self._finish_segment(first_row, clipped)

    # ----------------------------------------------------------- internals
    def _finish_tuning(self, clipped):
        traj = trajectory(self._episode)
        metrics = score(self.scenario, traj, self._baseline, self.weights)
        self._done = True
        # Keep only what render needs: a population of envs would otherwise hold every episode's buffers.
        self._episode = None
        self._traj = traj if self.render_mode is not None else None
        info = metrics_info(metrics)
        info.update(gains=self._pid_gains.copy(), action_clipped=clipped, scenario=self.scenario.name)
        return self._observation(self._response(metrics)), -float(metrics.cost), True, False, info

    def _finish_segment(self, first_row, clipped):
        episode, scenario = self._episode, self.scenario
        state = episode.state
        rows = slice(first_row, episode.rows)
        ticks = state.out_rows[rows]
        error = state.out_tau[rows] - state.tau_pre[ticks]
        tracking = state.out_q[rows] - state.xd[ticks]
        baseline = self._baseline
        rms0 = baseline.rms_Nm if baseline is not None else np.ones(N_JOINTS)
        ripple0 = baseline.ripple_Nm if baseline is not None else np.ones(N_JOINTS)
        rms_ratio, peak_ratio, log_tracking, rms = features.segment_statistics(error, tracking, rms0, ripple0)
        # The last segment runs the final sample n_ticks too (tick ends at n_ticks + 1): time stays <= T.
        elapsed = min(episode.tick, episode.n_ticks) * scenario.control_period_s
        diverged = episode.diverged or baseline is None
        terminated = episode.done or diverged
        if terminated:
            # The last step pays the rest of J: an episode's return is −J, as in tuning mode, so
            # the policy is trained on the figure it is judged by, and diverging never pays.
            traj = trajectory(episode)
            metrics = score(scenario, traj, baseline, self.weights)
            cost = float(metrics.cost) - self._cost_so_far
        else:
            segment = len(ticks) * scenario.control_period_s
            cost = min(features.segment_cost(rms, rms0, segment, scenario.duration_s, self.weights),
                       self.weights.cap * segment / scenario.duration_s)
        self._cost_so_far += cost
        reason = ""
        if episode.diverged:
            reason = f"diverged at t = {episode.diverged_at_s:.3f} s ({episode.diverged_cause})"
        elif baseline is None:
            reason = "the no-PID baseline of this scenario and controller diverged"
        info = {"segment_cost": cost, "segment_rms_Nm": np.where(np.isfinite(rms), rms, np.inf),
                "time_s": float(elapsed), "gains": self._pid_gains.copy(), "action_clipped": clipped,
                "diverged": bool(diverged), "diverged_reason": reason, "scenario": scenario.name}
        if terminated:
            self._done = True
            info["episode_metrics"] = metrics_info(metrics)
            self._episode = None
            self._traj = traj if self.render_mode is not None else None
        stats = features.segment_stats(rms_ratio, peak_ratio, log_tracking)
        observation = self._observation(stats, self.normalized(self._pid_gains), elapsed / scenario.duration_s)
        return observation, -cost, bool(terminated), False, info

    def _baseline_response(self) -> np.ndarray:
        window = self.scenario.duration_s - self.scenario.impact_time_s
        if self._baseline is None:
            return features.response(None, window, np.full(6, np.nan), np.full(6, np.nan), np.full(6, np.nan), True)
        b = self._baseline
        return features.response(None, window, b.ripple_Nm, b.settling_s, b.tracking_rms_rad, False)

    def _response(self, metrics: EpisodeMetrics) -> np.ndarray:
        return features.response(metrics, self.scenario.duration_s - self.scenario.impact_time_s)

    def _observation(self, *parts) -> np.ndarray:
        vector = np.concatenate([features.descriptor(self.scenario), *[np.atleast_1d(p) for p in parts]])
        vector = np.where(np.isfinite(vector), vector, self._obs_high)
        return np.clip(vector.astype(np.float32), self._obs_low, self._obs_high)

    def _draw(self, figure):
        episode, scenario = self._episode, self.scenario or self._base
        if self._traj is not None:
            traj = self._traj
        elif episode is not None and episode.rows:
            traj = trajectory(episode)
        else:
            traj = None
        layout = _nominal_layout(scenario)
        if traj is None or len(traj.t) == 0:
            draw(figure, layout.chain, layout.tool_point, [], np.zeros((0, 6)), np.zeros((0, 6)), scenario.q0,
                 "no run yet")
            return
        title = f"{scenario.name}: gains {np.round(self._pid_gains, 2).tolist()}"
        draw(figure, layout.chain, layout.tool_point, traj.t, traj.spring_torque, traj.tau_pre, traj.q[-1], title)


def _nominal_layout(scenario):
    from ..dynamics.build import build_chain

    return build_chain(scenario.nominal_arm(), ideal=True)


def metrics_info(metrics: EpisodeMetrics) -> dict:
    """An info dict from EpisodeMetrics: numpy arrays and floats, NaN → +inf, no wall time."""
    plain = metrics.to_dict()
    extra = plain.pop("extra", {}) or {}
    extra.pop("wall_s", None)
    plain.update(extra)
    info = {}
    for key, value in plain.items():
        if isinstance(value, list):
            array = np.array([np.inf if v is None else v for v in value])
            info[key] = array
        elif value is None:
            info[key] = float("inf")
        else:
            info[key] = value
    return info


def _task(task_file, scenario):
    """The loaded task file; ValueError led by `task_file` (or `scenario`, which it excludes)."""
    if scenario is not None:
        raise ValueError("scenario: a task file sets the scenario; give scenario or task_file, not both")
    try:
        return load_task(task_file)
    except ValueError as error:
        raise ValueError(f"task_file: {error}") from None
