# RL Zoo format, keyed by env id (see ppo.yml).
FluidGrip-v4: &hyperparams
  n_envs: 1
  n_timesteps: !!float 5e4
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  learning_rate: !!float 1e-3
  buffer_size: 100000
  batch_size: 256
  learning_starts: 1000
  gamma: 0.99
  train_freq: 1
  gradient_steps: 1
  noise_type: 'normal'
  noise_std: 0.1
  env_kwargs:
    scenario: random
# the same for FluidGrip-v5, v6 and v7 (the spaces and the reward are v4's; 35 samples an
# episode are well inside the horizon of gamma 0.99)
FluidGrip-v5: *hyperparams
FluidGrip-v6: *hyperparams
FluidGrip-v7: *hyperparams
