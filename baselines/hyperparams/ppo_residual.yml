# PPO for `fluidgrip train --algo ppo --action-mode residual --hyperparams
# baselines/hyperparams/ppo_residual.yml`: as ppo.yml, but the policy starts close to a zero
# residual (log_std_init -1.5: an exploration noise of 0.22 of the action range, times the
# residual scale), so the first episodes are the Petri net's.
FluidGrip-v4:
  n_envs: 4
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  policy_kwargs: "{'log_std_init': -1.5}"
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
