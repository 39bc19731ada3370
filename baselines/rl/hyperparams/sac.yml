# SAC on FlexJointClearance-v0, rl-zoo3 format; see ppo.yml for the two keys and the command:
#   python -m rl_zoo3.train --algo sac --env FlexJointClearance-v0 --gym-packages fj_gym \
#       -conf baselines/rl/hyperparams/sac.yml --seed 0 -f logs/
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
  n_timesteps: !!float 4e3
  policy: MlpPolicy
  learning_starts: 256
  buffer_size: 100000
  batch_size: 128
  train_freq: 1
  gradient_steps: 2
  learning_rate: !!float 3e-4
  gamma: 0.99
  tau: 0.005
  policy_kwargs: "dict(net_arch=[64, 64])"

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
  learning_starts: 1000
  buffer_size: 100000
  batch_size: 256
  train_freq: 1
  gradient_steps: 2
  learning_rate: !!float 3e-4
  gamma: 0.98
  tau: 0.005
  policy_kwargs: "dict(net_arch=[64, 64])"
