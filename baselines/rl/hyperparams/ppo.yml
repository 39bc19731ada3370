# PPO on FlexJointClearance-v0, rl-zoo3 format (https://github.com/DLR-RM/rl-baselines3-zoo).
#
# rl_zoo3 reads only the key named by --env:
#   python -m rl_zoo3.train --algo ppo --env FlexJointClearance-v0 --gym-packages fj_gym \
#       -conf baselines/rl/hyperparams/ppo.yml --seed 0 -f logs/
# `fj-train` reads the same key in tuning mode and "FlexJointClearance-v0/scheduling" in
# scheduling mode (rl_zoo3 never looks at that key).
#
# Tuning mode, amortized: a contextual bandit (one step = one 5 s closed-loop episode) over
# scenarios whose optimum moves: clearance 0-0.5 mm in every joint and a 0-5 kg payload, a fixed
# sample of 256 draws (the training scenario set with those ranges; the held-out scenarios are
# never among them). The observation carries the scenario's descriptor and its no-PID response,
# so the policy can propose gains per scenario in one evaluation. 3,584 steps (28 rollouts);
# wall times on 2 cores in results/rl.md.
# Reward -log J (LogCostReward): exploration meets J ~ 10-30, which a floor on -J would flatten.
FlexJointClearance-v0:
  env_kwargs:
    scenario: paper
    normalize_actions: true
    randomize: {clearance_mm: [0.0, 0.5], payload_kg: [0.0, 5.0]}
    # a fixed sample of 256 draws of those ranges: each draw's two no-PID baselines are
    # simulated once, not at every reset
    scenario_set: train
    set_size: 256
  # reward -log J: bounded (diverged -6.9) and not flat over the J ~ 10-30 that exploration meets
  vec_env_wrapper:
    - baselines.rl.vec_env.LogCostReward
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_envs: 8
  n_timesteps: 3584
  policy: MlpPolicy
  n_steps: 16
  batch_size: 64
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-1.0)"

# Scheduling mode: the gains change every 100 ms segment (50 decisions per 5 s episode); each
# step pays its segment's share of J's ripple term and the last the rest of J, so the return is
# -J, undiscounted (gamma 1: the objective is J itself; the observation carries the time).
# Trained on the 8 draws of the training scenario set, scored on the 64 held-out draws. 50k steps = 1000 episodes, about 5 min on 2 cores.
FlexJointClearance-v0/scheduling:
  env_kwargs:
    scenario: paper
    mode: scheduling
    segment_s: 0.1
    scenario_set: train
    normalize_actions: true
  vec_env_wrapper:
    - baselines.rl.vec_env.RewardFloor:
        floor: -10.0
  normalize: "{'norm_obs': True, 'norm_reward': True}"
  n_envs: 8
  n_timesteps: !!float 5e4
  policy: MlpPolicy
  n_steps: 64
  batch_size: 128
  n_epochs: 10
  gamma: 1.0
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  ent_coef: 0.0
  clip_range: 0.2
  # exploration sigma ~0.05 (log_std_init -3): gains redrawn every segment at sigma 0.1 already
  # reach J = 32, at 0.37 every episode diverges (results/random_schedules.md)
  policy_kwargs: "dict(net_arch=[64, 64], log_std_init=-3.0)"
