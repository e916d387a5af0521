# PPO for `fluidgrip train --algo ppo --action-mode phase`, meant after `--dagger` (the policy
# starts as a clone of the Petri net): the residual mode's cautious updates (8192 env-steps an
# update, 5 epochs at lr 1e-4, clip 0.1, a KL stop), so that the first noisy updates do not
# carry the cloned policy away from the Petri net's return it starts at.
FluidGrip-v4: &hyperparams
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_steps: 1024
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-4
  clip_range: 0.1
  target_kl: 0.02
  ent_coef: 0.0
  env_kwargs:
    scenario: random
# the same for FluidGrip-v5, v6 and v7 (the spaces and the reward are v4's; 35 samples an
# episode are well inside the horizon of gamma 0.99)
FluidGrip-v5: *hyperparams
FluidGrip-v6: *hyperparams
FluidGrip-v7: *hyperparams
