"""Start a policy at chosen gains: its deterministic action is one fixed action for every observation.

A fresh SB3 policy's mean action is near the centre of the action space, which on the
paper's gain box is the no-PID point or close to it, and its exploration noise is whatever the
algorithm's default is. A study that asks "does RL improve on the best constant gains?" has to
start the policy *at* those gains, so that training can only be judged against where it began
(issue 31). `start_at_action` does that for PPO, SAC and TD3:

| algorithm | mean action | set to the target by | exploration scale `sigma` |
|---|---|---|---|
| PPO | `action_net(latent)` | weights 0, bias = target | the state-independent `log_std` = log sigma |
| SAC | `tanh(mu(latent))` | weights 0, bias = atanh(target) | `log_std(latent)`: weights 0, bias = log sigma (before tanh) |
| TD3 | `tanh(last Linear(latent))` | weights 0, bias = atanh(target) (target actor too) | its action noise, set by the caller |

Zero weights leave the gradient with respect to them nonzero (it is the latent features times
the upstream gradient), so the policy still learns to depend on the observation. Actions are in
the normalised space [-1, 1]^d of ``normalize_actions=True``; `action_for_gains` maps gains onto it
(the env's affine map, inverted). A target on the boundary is moved inside by ``EDGE`` for the
tanh-squashed algorithms (atanh(±1) is infinite).
"""
from __future__ import annotations

import math

import numpy as np

#: how far inside ±1 a tanh-squashed target is kept
EDGE = 1e-3


def action_for_gains(gains, low, high) -> np.ndarray:
    """The normalised action in [-1, 1]^d whose gains are ``gains`` in the box [low, high] (clipped)."""
    gains, low, high = (np.asarray(v, dtype=float) for v in (gains, low, high))
    if gains.shape != low.shape or low.shape != high.shape:
        raise ValueError(f"gains: expected shape {low.shape} like the box, got {gains.shape}")
    if not np.all(np.isfinite(gains)):
        raise ValueError(f"gains: expected finite values, got {gains.tolist()}")
    return np.clip(2.0 * (gains - low) / (high - low) - 1.0, -1.0, 1.0)


def start_at_action(model, action, sigma: float | None = None) -> None:
    """Make ``model``'s deterministic action ``action`` (normalised, shape (d,)) for every observation,
    and, where the algorithm has one in its policy, its exploration scale ``sigma`` (> 0; None keeps it).

    ValueError naming the argument for a wrong shape, a value outside [-1, 1], a bad sigma or an
    unknown algorithm."""
    import torch
    from stable_baselines3 import PPO, SAC, TD3

    action = np.asarray(action, dtype=float)
    d = int(np.prod(model.action_space.shape))
    if action.shape != (d,) or not np.all(np.isfinite(action)) or np.any(np.abs(action) > 1.0):
        raise ValueError(f"action: expected {d} finite values in [-1, 1], got {action.tolist()}")
    if sigma is not None and not (isinstance(sigma, (int, float)) and math.isfinite(sigma) and sigma > 0):
        raise ValueError(f"sigma: expected a finite number > 0, got {sigma!r}")
    squashed = np.arctanh(np.clip(action, -1.0 + EDGE, 1.0 - EDGE))
    with torch.no_grad():
        if isinstance(model, PPO):
            _set_affine(model.policy.action_net, action)
            if sigma is not None:
                model.policy.log_std.fill_(math.log(sigma))
        elif isinstance(model, SAC):
            _set_affine(model.actor.mu, squashed)
            if sigma is not None:
                _set_affine(model.actor.log_std, np.full(d, math.log(sigma)))
        elif isinstance(model, TD3):
            _set_affine(_last_linear(model.actor.mu), squashed)
            model.actor_target.load_state_dict(model.actor.state_dict())
        else:
            raise ValueError(f"model: expected a PPO, SAC or TD3 model, got {type(model).__name__}")


def _set_affine(layer, bias) -> None:
    import torch

    layer.weight.zero_()
    layer.bias.copy_(torch.as_tensor(np.asarray(bias), dtype=layer.bias.dtype))


def _last_linear(module):
    import torch

    linears = [m for m in module.modules() if isinstance(m, torch.nn.Linear)]
    return linears[-1]
