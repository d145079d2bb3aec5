"""Writes the Stable-Baselines3 policy fixtures of tests/mirl_policy.rs.

A PPO and a SAC MlpPolicy (SB3 2.9.2, torch 2.15.0, untrained, seeded) for an observation of
OBS values and ACT muscles, exported to TorchScript as SB3's export guide does
(docs/guide/export.rst: a module whose forward calls the policy, deterministic, traced with
torch.jit.trace), with the actions SB3's own `predict` gives for a few observations: those are
what musclebench must reproduce from the .pt files.

    python -m venv v && v/bin/pip install torch==2.15.0 stable-baselines3==2.9.2
    v/bin/python benches/peers/sb3_policy.py OBS ACT tests/data/sb3
"""

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import stable_baselines3
import torch as th
from stable_baselines3 import PPO, SAC


class Spaces(gym.Env):
    """Only the spaces: the policies are exported untrained, so no dynamics are needed."""

    def __init__(self, obs, act):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs,), np.float32)
        self.action_space = gym.spaces.Box(0.0, 1.0, (act,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action):
        return np.zeros(self.observation_space.shape, np.float32), 0.0, True, False, {}


class OnnxableSB3Policy(th.nn.Module):
    """SB3's export guide: PPO's policy returns (actions, values, log_prob)."""

    def __init__(self, policy):
        super().__init__()
        self.policy = policy

    def forward(self, observation):
        return self.policy(observation, deterministic=True)


class OnnxableSB3Actor(th.nn.Module):
    """SB3's export guide for SAC: the actor alone, tanh-squashed actions in [-1, 1]."""

    def __init__(self, actor):
        super().__init__()
        self.actor = actor

    def forward(self, observation):
        return self.actor(observation, deterministic=True)


def main():
    obs, act, out = int(sys.argv[1]), int(sys.argv[2]), Path(sys.argv[3])
    out.mkdir(parents=True, exist_ok=True)
    env = Spaces(obs, act)
    kwargs = dict(policy_kwargs=dict(net_arch=[32, 32]), device="cpu")
    models = {"ppo": PPO("MlpPolicy", env, seed=1, **kwargs), "sac": SAC("MlpPolicy", env, seed=2, **kwargs)}
    rng = np.random.default_rng(3)
    observations = rng.normal(0.0, 1.0, (4, obs)).astype(np.float32)
    expected = {
        "stable_baselines3": stable_baselines3.__version__,
        "torch": th.__version__,
        "obs_size": obs,
        "action_size": act,
        "observations": observations.tolist(),
    }
    dummy = th.zeros(1, obs)
    for name, model in models.items():
        module = OnnxableSB3Policy(model.policy) if name == "ppo" else OnnxableSB3Actor(model.policy.actor)
        traced = th.jit.trace(module.eval(), dummy)
        traced.save(str(out / f"{name}.pt"))
        actions, _ = model.predict(observations, deterministic=True)
        expected[f"{name}_predict"] = np.asarray(actions, np.float64).tolist()
    (out / "expected.json").write_text(json.dumps(expected) + "\n")


if __name__ == "__main__":
    main()
