# RL Zoo format, keyed by env id. RL Zoo reads it (the README gives the command:
# `--conf-file "$(python -m fluidgrip_env.baselines.hyperparams ppo)"`), and so does
# `fluidgrip train --algo ppo`.
FluidGrip-v4: &hyperparams
  n_envs: 4
  n_timesteps: !!float 2e5
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_steps: 256
  batch_size: 256
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  env_kwargs:
    scenario: random
# the same for FluidGrip-v5, v6 and v7 (the spaces and the reward are v4's; 35 samples an
# episode are well inside the horizon of gamma 0.99)
FluidGrip-v5: *hyperparams
FluidGrip-v6: *hyperparams
FluidGrip-v7: *hyperparams
