# PPO for `fluidgrip train --algo ppo --action-mode residual`: the policy starts close to a zero
# residual (log_std_init -1.5: an exploration noise of 0.22 of the action range, times the
# residual scale), so the first episodes are the Petri net's, and moves away from it slowly.
# Each update averages over 8192 env-steps (~117 episodes, one random object each), taken in 5
# epochs with lr 1e-4, clip 0.1 and a KL stop, so that noisy updates do not carry the policy
# below the Petri net's return it starts at (the pilots: benchmarks/learned/README.md).
FluidGrip-v4: &hyperparams
  n_envs: 8
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  policy_kwargs: "{'log_std_init': -1.5}"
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
