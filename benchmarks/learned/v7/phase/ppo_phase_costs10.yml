# A variant of baselines/hyperparams/ppo_phase_scratch.yml: the costs at a tenth of the env's
# weights instead of 0 (benchmarks/learned/v7/phase/README.md).
# PPO for `fluidgrip train --algo ppo --action-mode phase` from a random start (no --dagger):
# the reward alone teaches the phase per finger. At the start the five phases are equally
# likely each sample, and such a policy reaches the grasp bonus in about one episode of five,
# but its deviation and movement costs (about -15 an episode) teach it first to keep the
# fingers still, where it stays (return -0.3, success 0; benchmarks/learned/v7/phase/). So it
# trains on the env's positive terms alone (grasp, hold, release: reward shaping by weights,
# the costs 0); benchmarks score it with the env's own reward. An entropy bonus of 0.01 keeps
# the phases explored; 8 envs x 256 steps an update, 10 epochs at lr 3e-4.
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
    reward_weights: {'deviation': 0.005, 'valve': 0.001, 'pump': 0.005, 'movement': 1.0}
# the same for FluidGrip-v5, v6 and v7 (the spaces and the reward are v4's)
FluidGrip-v5: *hyperparams
FluidGrip-v6: *hyperparams
FluidGrip-v7: *hyperparams
