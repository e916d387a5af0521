# RecurrentPPO in the residual mode: rppo.yml, starting close to a zero residual (as
# ppo_residual.yml).
FluidGrip-v4: &hyperparams
  n_envs: 4
  n_timesteps: !!float 5e5
  policy: 'MlpLstmPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  policy_kwargs: "{'lstm_hidden_size': 64, 'log_std_init': -1.5}"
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
