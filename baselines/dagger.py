"""DAgger from the Petri net into an SB3 policy, before RL fine-tuning (`fluidgrip train --dagger`).

Ross, Gordon and Bagnell's DAgger (AISTATS 2011): round 0 clones the expert on its own episodes;
in each further round the learner acts, the expert labels every observation the learner visits,
and the policy is fitted again on everything labelled so far. The expert is the Petri net for the
action mode (`EXPERTS`): it reads only the observation, so it labels the learner's own states.
Then the critic is fitted to the discounted returns of the learner's last episodes, so that
PPO's first advantages are not those of a random value function.

The `imitation` library has this algorithm, but its releases pin gymnasium ~0.29 and
stable-baselines3 ~2.2, which exclude this project's gymnasium 1.x and SB3 2.x; so it is written
here on SB3's policy API (`evaluate_actions`, `predict_values`), on the training VecEnv.
"""

from __future__ import annotations

import time

import numpy as np

EXPERTS = ("phase", "reference")  # action modes with a Petri net that speaks their actions
FIT_STEPS = 1000     # Adam steps a round (and for the critic): ~20 passes over 50 episodes
BATCH = 256
LEARNING_RATE = 1e-3
ENT_WEIGHT = 1e-3    # imitation's BC default: keeps the cloned distribution from collapsing


def check_dagger(action_mode: str, frame_stack: int) -> None:
    """ValueError where no Petri net speaks the run's actions or reads its observation."""
    if action_mode not in EXPERTS:
        raise ValueError(f"--dagger needs --action-mode in {EXPERTS} (the residual mode's "
                         f"zero action is the Petri net already), got {action_mode!r}")
    if frame_stack != 1:
        raise ValueError(f"--dagger needs --frame-stack 1 (the Petri net reads one "
                         f"observation), got {frame_stack}")


def expert_for(env, action_mode: str):
    """The Petri net that speaks `action_mode`'s actions, for the unwrapped FluidGrip `env`."""
    from fluidgrip_env.policies import PetriNetCoordination, PetriNetPhases

    check_dagger(action_mode, 1)
    return (PetriNetPhases if action_mode == "phase" else PetriNetCoordination)(env)


def rollout(venv, act, expert, episodes: int) -> dict:
    """At least `episodes` finished episodes on `venv` (SB3 VecNormalize or plain VecEnv),
    with actions from act(obs_normalised, obs_raw, expert_action); every observation with the
    expert's label, the rewards and the ends of the steps (in env order, step by step)."""
    normalised = hasattr(venv, "get_original_obs")
    obs = venv.reset()
    raw = venv.get_original_obs() if normalised else obs
    start = np.ones(venv.num_envs, bool)
    rec = {"obs": [], "label": [], "reward": [], "done": []}
    finished = 0
    while finished < episodes:
        label, _ = expert.predict(raw, episode_start=start)
        action = act(obs, raw, label)
        rec["obs"].append(raw.copy())
        rec["label"].append(np.asarray(label).copy())
        obs, reward, done, _ = venv.step(action)
        raw = venv.get_original_obs() if normalised else obs
        rec["reward"].append(reward.copy())
        rec["done"].append(done.copy())
        start = done
        finished += int(done.sum())
    return {k: np.stack(v) for k, v in rec.items()}


def agreement_of(mine: np.ndarray, label: np.ndarray) -> float:
    """Discrete actions: the fraction of samples where the learner picks the expert's action
    (every finger's phase). Continuous ones: 1 - the mean absolute difference / 2 (the actions
    lie in [-1, 1])."""
    if np.issubdtype(np.asarray(label).dtype, np.integer):
        match = np.asarray(mine) == label
        return float(np.mean(match.all(axis=-1) if match.ndim > 1 else match))
    return float(1.0 - np.mean(np.abs(np.asarray(mine) - label)) / 2.0)


def returns_to_go(reward: np.ndarray, done: np.ndarray, gamma: float) -> np.ndarray:
    """Discounted returns of every step (T, n_envs); an episode still running at the end is
    cut there (its tail counts 0)."""
    g = np.zeros_like(reward, dtype=np.float64)
    acc = np.zeros(reward.shape[1])
    for t in range(reward.shape[0] - 1, -1, -1):
        acc = reward[t] + gamma * acc * (1.0 - done[t])
        g[t] = acc
    return g


def _fit(policy, obs, target, loss_of, rng, params) -> float:
    """FIT_STEPS Adam steps on minibatches of BATCH, in passes over (obs, target) reshuffled."""
    import torch

    opt = torch.optim.Adam(params, lr=LEARNING_RATE)
    order = np.empty(0, np.int64)
    loss = None
    for _ in range(FIT_STEPS):
        if len(order) < BATCH:
            order = np.concatenate([order, rng.permutation(len(obs))])
        idx, order = order[:BATCH], order[BATCH:]
        loss = loss_of(policy, torch.as_tensor(obs[idx], dtype=torch.float32), target[idx])
        opt.zero_grad()
        loss.backward()
        opt.step()
    return float(loss.detach())


def _bc_loss(policy, o, actions):
    import torch

    _, log_prob, entropy = policy.evaluate_actions(o, torch.as_tensor(actions))
    return -log_prob.mean() - ENT_WEIGHT * entropy.mean()


def _value_loss(policy, o, returns):
    import torch

    return ((policy.predict_values(o).flatten()
             - torch.as_tensor(returns, dtype=torch.float32)) ** 2).mean()


def dagger(model, venv, expert, rounds: int, episodes: int, seed: int = 0) -> dict:
    """Fit `model`'s policy to `expert` by DAgger on `venv` (the model's training VecEnv):
    round 0 the expert acts, rounds 1..rounds the learner; `episodes` per round. Then its
    critic to the last round's returns (gamma: the model's). Returns what it did: env-steps,
    episodes, wall seconds, and per round the learner's agreement with the expert on the
    states it visited (round 0: on the expert's)."""
    rng = np.random.default_rng(seed)
    policy = model.policy
    norm = venv.normalize_obs if hasattr(venv, "normalize_obs") else (lambda o: o)
    t0 = time.perf_counter()
    data_obs, data_label, agreement, steps = [], [], [], 0
    last = None
    # the actor's parameters (SB3: mlp_extractor.policy_net, action_net, log_std), the critic's
    pi_params = [p for n, p in policy.named_parameters() if "value_net" not in n]
    vf_params = [p for n, p in policy.named_parameters() if "value_net" in n]
    for r in range(rounds + 1):
        if r == 0:
            def act(obs, raw, label):
                return label
        else:
            def act(obs, raw, label):
                return model.predict(obs, deterministic=True)[0]
        last = rollout(venv, act, expert, episodes)
        steps += last["obs"].shape[0] * venv.num_envs
        obs = last["obs"].reshape(-1, last["obs"].shape[-1])
        label = last["label"].reshape(-1, *last["label"].shape[2:])
        agreement.append(agreement_of(model.predict(norm(obs), deterministic=True)[0], label))
        data_obs.append(obs)
        data_label.append(label)
        all_obs = norm(np.concatenate(data_obs))
        all_label = np.concatenate(data_label)
        _fit(policy, all_obs, all_label, _bc_loss, rng, pi_params)
    returns = returns_to_go(last["reward"], last["done"], model.gamma)
    vloss = _fit(policy, norm(last["obs"].reshape(-1, last["obs"].shape[-1])),
                 returns.reshape(-1), _value_loss, rng, vf_params)
    return {"rounds": rounds, "episodes_per_round": episodes, "env_steps": int(steps),
            "wall_s": time.perf_counter() - t0, "agreement": agreement,
            "value_loss": vloss, "expert": type(expert).__name__}
