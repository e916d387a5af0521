# PPO for `fluidgrip train --algo ppo --action-mode phase` from a random start (no --dagger):
# the reward alone teaches the phase per finger. At the start the five phases are equally
# likely each sample; an entropy bonus of 0.01 keeps them explored until the grasp and release
# bonuses have been found. 8 envs x 256 steps (2048 env-steps, ~58 episodes) an update, 10
# epochs at lr 3e-4 (SB3's defaults for a discrete head).
FluidGrip-v4: &hyperparams
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.01
  env_kwargs:
    scenario: random
# the same for FluidGrip-v5, v6 and v7 (the spaces and the reward are v4's)
FluidGrip-v5: *hyperparams
FluidGrip-v6: *hyperparams
FluidGrip-v7: *hyperparams
