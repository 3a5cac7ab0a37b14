"""rl-baselines3-zoo, unmodified, trains the registered ids with the project's own
hyperparameter files, and the loader scores what it saved.

The entries rl-zoo3 reads (keyed by the bare env id: the default action mode, residual)
hold only keys zoo understands; the zero-initialised start is zoo's ``callback`` key.
"""

from __future__ import annotations

import os
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml
from balance_env.agents import load_agent, models
from balance_env.agents.callbacks import ZeroInitCallback
from balance_env.agents.hparams import HYPERPARAMS_DIR, ZERO_INIT_CALLBACK, load_hyperparams

from balance_env import STAND_ID, WALK_ID

pytest.importorskip("rl_zoo3", reason="rl-baselines3-zoo is the zoo extra (pip install 'balance_env[zoo]')")

#: Keys rl-zoo3 takes out of an entry before it passes the rest to the algorithm.
ZOO_KEYS = {"n_timesteps", "n_envs", "normalize", "env_kwargs", "callback", "policy"}
SUB_ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_zoo_entries_hold_only_what_zoo_and_the_algorithm_take(algo):
    with open(HYPERPARAMS_DIR / f"{algo}.yml") as f:
        table = yaml.safe_load(f)
    algo_args = {k for k in models.allowed_hyperparams(algo)[0]} - set(models.RUN_KEYS)
    for env_id in (STAND_ID, WALK_ID):
        entry = table[env_id]
        assert set(entry) <= algo_args | ZOO_KEYS, set(entry) - algo_args - ZOO_KEYS
        assert entry["callback"] == ZERO_INIT_CALLBACK
        assert not any(isinstance(v, str) for v in entry["policy_kwargs"].values())  # zoo passes them as they are
        hp = load_hyperparams(algo, env_id, "residual")  # train.py reads the same entry
        assert hp["zero_init"] is True and "callback" not in hp


def test_zero_init_callback_is_the_pure_method():
    from stable_baselines3 import PPO

    env = gym.make(STAND_ID, episode_duration=0.1)
    try:
        model = PPO("MlpPolicy", env, n_steps=64, batch_size=64, seed=0,
                    policy_kwargs={"log_std_init": -2.0, "net_arch": [16]})
        assert torch.any(model.policy.action_net.weight != 0)
        cb = ZeroInitCallback()
        cb.init_callback(model)
        cb.on_training_start({}, {})
        assert torch.all(model.policy.action_net.weight == 0) and torch.all(model.policy.action_net.bias == 0)
        assert torch.all(model.policy.log_std == -2.0)
        obs = np.random.default_rng(0).normal(0, 3, (8, *env.observation_space.shape)).astype(np.float32)
        assert np.all(model.predict(obs, deterministic=True)[0] == 0)
    finally:
        env.close()


@pytest.mark.slow
@pytest.mark.parametrize("env_id", [STAND_ID, WALK_ID])
def test_zoo_trains_the_registered_ids(env_id, tmp_path):
    conf = HYPERPARAMS_DIR / "ppo.yml"
    before = conf.read_bytes()
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id, "--gym-packages", "balance_env",
           "-conf", str(conf), "-n", "2048", "--eval-freq", "-1", "--log-folder", str(tmp_path), "--seed", "0"]
    proc = subprocess.run(cmd, cwd=tmp_path, env=SUB_ENV, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert conf.read_bytes() == before
    (run,) = (tmp_path / "ppo").iterdir()
    name = env_id.replace("/", "-")
    model = run / f"{name}.zip"
    assert model.is_file()
    assert ZERO_INIT_CALLBACK in (run / name / "config.yml").read_text()  # zoo used the callback
    # the loader reads zoo's run folder: env id, action mode (the default), its VecNormalize statistics
    agent = load_agent(f"ppo:{model}")
    assert (agent.env_id, agent.action_mode, agent.config) == (env_id, "residual", None)
    assert agent.vecnormalize is not None and agent.model.num_timesteps >= 2048
    env = agent.make_env()
    try:
        obs, _ = env.reset(seed=3)
        assert agent.predict(obs).shape == env.action_space.shape
    finally:
        env.close()
