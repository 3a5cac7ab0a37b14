"""Issue 20, item 7: loading an agent runs no code from its files.

SB3's ``PPO.load`` unpickles the ``:serialized:`` fields of a model zip's ``data`` JSON
(the policy class, the spaces, the schedules), and a ``vecnormalize.pkl`` is a pickle: a
crafted file ran code when an agent was scored.  By default the loader now reads the JSON
without decoding those fields, the weights with ``weights_only``, and the statistics from
``vecnormalize.npz`` (or a ``.pkl`` through a restricted unpickler); ``trust=True`` /
``BALANCE_ENV_TRUST_AGENT=1`` keeps SB3's loader, with a warning.
"""

import base64
import io
import json
import pathlib
import pickle
import shutil
import warnings
import zipfile

import gymnasium as gym
import numpy as np
import pytest
import torch
from balance_env.agents import bundled_agents, evaluate_agent, files, load_agent, safeload

import balance_env  # noqa: F401
from balance_env.errors import BalanceEnvError

STAND = "balance_env/HOAP1Stand-v2"
BUNDLED = bundled_agents()["stand_residual_ppo"].parent


class _WritesAFile:
    """Unpickling this writes ``path``: what a crafted agent file would do."""

    def __init__(self, path):
        self.path = pathlib.Path(path)

    def __reduce__(self):
        return pathlib.Path.write_text, (self.path, "this ran on load")


def _payload(marker) -> str:
    return base64.b64encode(pickle.dumps(_WritesAFile(marker))).decode()


def _rewrite_zip(src, dst, edit_data=None, replace=None):
    """Copy an SB3 zip, editing its ``data`` JSON and replacing members."""
    with zipfile.ZipFile(src) as z:
        members = {n: z.read(n) for n in z.namelist()}
    if edit_data is not None:
        data = json.loads(members["data"])
        edit_data(data)
        members["data"] = json.dumps(data, indent=4).encode()
    members.update(replace or {})
    with zipfile.ZipFile(dst, "w") as z:
        for n, b in members.items():
            z.writestr(n, b)


def _observations(agent, n=5):
    env = agent.make_env()
    try:
        obs, _ = env.reset(seed=3)
    finally:
        env.close()
    rng = np.random.default_rng(0)
    return [obs] + [np.clip(obs + rng.normal(0.0, 1.0, obs.shape), -10, 10).astype(np.float32) for _ in range(n)]


def _trusted(spec, **kw):
    with pytest.warns(UserWarning, match="runs code from it"):
        return load_agent(spec, trust=True, **kw)


def _same_actions(a, b, observations):
    for o in observations:
        assert np.array_equal(a.predict(o), b.predict(o))
    batch = np.stack(observations)
    assert np.array_equal(a.predict(batch), b.predict(batch))


# ---------------------------------------------------------------------- crafted files
def test_a_crafted_model_zip_runs_nothing_by_default(tmp_path):
    run = tmp_path / "agent"
    shutil.copytree(BUNDLED, run)
    marker = tmp_path / "pwned"

    def poison(data):
        data["policy_kwargs"][":serialized:"] = _payload(marker)
        data["policy_class"][":serialized:"] = _payload(marker)
        data["lr_schedule"][":serialized:"] = _payload(marker)
        data["evil"] = {":type:": "<class 'int'>", ":serialized:": _payload(marker)}

    _rewrite_zip(BUNDLED / "model.zip", run / "model.zip", poison)
    agent = load_agent(f"ppo:{run / 'model.zip'}")
    assert not marker.exists()
    assert isinstance(agent.model, safeload.SafeModel)
    genuine = load_agent("ppo:stand_residual_ppo")
    _same_actions(agent, genuine, _observations(genuine))  # loaded from the file's other parts
    # the payload is live: SB3's own loader runs it (and then fails on what it returned)
    with pytest.warns(UserWarning, match="runs code from it"), pytest.raises(BalanceEnvError):
        load_agent(f"ppo:{run / 'model.zip'}", trust=True)
    assert marker.read_text() == "this ran on load"


def test_a_crafted_vecnormalize_pkl_is_refused(tmp_path):
    run = tmp_path / "agent"
    run.mkdir()
    for f in ("model.zip", "config.yml"):
        shutil.copy(BUNDLED / f, run / f)
    marker = tmp_path / "pwned"
    (run / "vecnormalize.pkl").write_bytes(pickle.dumps(_WritesAFile(marker)))
    with pytest.raises(BalanceEnvError, match=r"vecnormalize.pkl: refused: the pickle refers to pathlib"):
        load_agent(f"ppo:{run / 'model.zip'}")
    from balance_env.benchmark.runner import check_controller

    with pytest.raises(BalanceEnvError, match="refused"):
        check_controller(f"ppo:{run / 'model.zip'}")  # up front, before any episode
    assert not marker.exists()
    # beside an .npz the .pkl is not even opened
    shutil.copy(BUNDLED / "vecnormalize.npz", run / "vecnormalize.npz")
    agent = load_agent(f"ppo:{run / 'model.zip'}")
    assert agent.vecnormalize.source == run / "vecnormalize.npz" and not marker.exists()
    # the payload is live: pickle.load runs it
    with pytest.warns(UserWarning, match="runs code"), pytest.raises(BalanceEnvError):
        safeload.read_vecnormalize_pkl(run / "vecnormalize.pkl", trust=True)
    assert marker.exists()


def test_a_crafted_policy_pth_is_refused(tmp_path):
    marker = tmp_path / "pwned"
    buf = io.BytesIO()
    torch.save({"action_net.weight": _WritesAFile(marker)}, buf)
    bad = tmp_path / "agent"
    bad.mkdir()
    shutil.copy(BUNDLED / "config.yml", bad / "config.yml")
    shutil.copy(BUNDLED / "vecnormalize.npz", bad / "vecnormalize.npz")
    _rewrite_zip(BUNDLED / "model.zip", bad / "model.zip", replace={"policy.pth": buf.getvalue()})
    with pytest.raises(BalanceEnvError, match="policy.pth is not a plain state dict"):
        load_agent(f"ppo:{bad / 'model.zip'}")
    assert not marker.exists()


def test_what_the_safe_loader_does_not_rebuild_is_a_clear_error(tmp_path):
    def edit(**policy_kwargs):
        def f(data):
            data["policy_kwargs"].update(policy_kwargs)
        return f

    for i, (kw, message) in enumerate([
            ({"activation_fn": "<class 'evil.Activation'>"}, "activation_fn .* trust=True"),
            ({"net_arch": {"pi": [16, 16], "vf": [16, 16]}}, "do not fit the policy rebuilt"),
            ({"features_extractor_class": "<class 'evil.Extractor'>"}, "FlattenExtractor only"),
            ({"mystery": "<function evil at 0x0>"}, r"policy_kwargs\['mystery'\] is a Python object")]):
        run = tmp_path / f"agent{i}"
        run.mkdir()
        for f in ("config.yml", "vecnormalize.npz"):
            shutil.copy(BUNDLED / f, run / f)
        _rewrite_zip(BUNDLED / "model.zip", run / "model.zip", edit(**kw))
        with pytest.raises(BalanceEnvError, match=message):
            load_agent(f"ppo:{run / 'model.zip'}")

    def other_class(data):
        data["policy_class"]["__module__"] = "evil"
    run = tmp_path / "agent_class"
    shutil.copytree(BUNDLED, run)
    _rewrite_zip(BUNDLED / "model.zip", run / "model.zip", other_class)
    with pytest.raises(BalanceEnvError, match="policy class .* safe loader rebuilds PPO's MlpPolicy"):
        load_agent(f"ppo:{run / 'model.zip'}")


# ---------------------------------------------------------------------- the bundled agents
@pytest.mark.parametrize("name", sorted(bundled_agents()))
def test_every_bundled_agent_loads_safely_and_acts_as_sb3s_loader(name):
    agent = load_agent(f"ppo:{name}")
    assert isinstance(agent.model, safeload.SafeModel)
    assert agent.vecnormalize.source.name == "vecnormalize.npz"  # converted: arrays, not a pickle
    full = _trusted(f"ppo:{name}")
    assert not isinstance(full.model, safeload.SafeModel)
    _same_actions(agent, full, _observations(agent))
    assert agent.model.num_timesteps == full.model.num_timesteps
    # the .npz holds exactly the statistics of the .pkl
    with open(bundled_agents()[name].parent / "vecnormalize.pkl", "rb") as f:
        vn = pickle.load(f)
    st = agent.vecnormalize
    assert np.array_equal(st.obs_rms.mean, vn.obs_rms.mean) and np.array_equal(st.obs_rms.var, vn.obs_rms.var)
    assert (st.obs_rms.count, st.clip_obs, st.epsilon, st.norm_obs) == \
        (vn.obs_rms.count, vn.clip_obs, vn.epsilon, vn.norm_obs)
    restricted = safeload.read_vecnormalize_pkl(bundled_agents()[name].parent / "vecnormalize.pkl")
    assert np.array_equal(restricted.obs_rms.mean, st.obs_rms.mean) and restricted.obs_rms.count == st.obs_rms.count


def test_the_env_variable_trusts_every_load(monkeypatch):
    monkeypatch.setenv(safeload.TRUST_ENV, "1")
    with pytest.warns(UserWarning, match="runs code from it"):
        agent = load_agent("ppo:stand_residual_ppo")
    assert not isinstance(agent.model, safeload.SafeModel)


# ---------------------------------------------------------------------- any SB3 model
def _plain(algo, tmp_path, action_mode="residual"):
    from stable_baselines3 import PPO, SAC

    env = gym.make(STAND, action_mode=action_mode)
    if algo == "ppo":
        model = PPO("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, n_steps=64, batch_size=64, seed=0)
    else:
        model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [8], "activation_fn": torch.nn.ReLU},
                    buffer_size=100, seed=0)
    path = tmp_path / f"{algo}_{action_mode}.zip"
    model.save(path)
    env.close()
    return path


@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_a_plain_sb3_model_loads_and_scores(algo, tmp_path):
    path = _plain(algo, tmp_path)
    with pytest.warns(UserWarning, match="no VecNormalize statistics"):
        agent = load_agent(f"{algo}:{path}", action_mode="residual", env_id=STAND)
    assert isinstance(agent.model, safeload.SafeModel) and agent.vecnormalize is None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full = load_agent(f"{algo}:{path}", action_mode="residual", env_id=STAND, trust=True)
    _same_actions(agent, full, _observations(agent))
    (ep,) = evaluate_agent(agent, episodes=1, seed=5, episode_duration=0.3)
    assert ep["length"] == 30 or ep["fallen"]
    if algo == "ppo":
        from balance_env.benchmark.runner import run_episode
        from balance_env.benchmark.suites import make_suite

        sc = make_suite("stand-levels", 1, seed=2)[0]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = run_episode(f"ppo:{path}", sc, action_mode="residual", env_kwargs={"observation_extras": "all"})
        assert set(res) >= {"fallen", "time_of_fall", "sim_unstable"}


def test_a_model_without_its_action_mode_is_refused_naming_the_candidates(tmp_path):
    path = _plain("ppo", tmp_path, action_mode="joint_offset")
    with pytest.raises(BalanceEnvError, match=r"--agent-action-mode.*20 actions fit weights, joint_residual, "
                                              r"joint_offset, posture_offset \(the action space does not tell"):
        load_agent(f"ppo:{path}")
    with pytest.warns(UserWarning, match="no VecNormalize"):
        agent = load_agent(f"ppo:{path}", action_mode="joint_offset", env_id=STAND)
    assert agent.action_space.shape == (20,)
    with pytest.warns(UserWarning, match="no VecNormalize"):
        wrong = load_agent(f"ppo:{path}", action_mode="residual", env_id=STAND)
    with pytest.raises(BalanceEnvError, match="(observation|action)_space has shape"):
        wrong.make_env()


# ---------------------------------------------------------------------- the statistics as arrays
def test_training_saves_the_statistics_as_arrays_too(tmp_path):
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    venv = VecNormalize(DummyVecEnv([lambda: gym.make(STAND, episode_duration=0.1)]), norm_reward=True)
    venv.seed(0)
    venv.reset()
    for _ in range(12):
        venv.step(np.zeros((1, 3), np.float32))
    files.save_vecnormalize_atomic(venv, tmp_path / "vecnormalize.pkl")
    assert (tmp_path / "vecnormalize.pkl").is_file() and (tmp_path / "vecnormalize.npz").is_file()
    st = safeload.read_vecnormalize_npz(tmp_path / "vecnormalize.npz")
    venv.training = False
    obs = np.random.default_rng(1).normal(0, 3, (4, *venv.observation_space.shape)).astype(np.float32)
    assert np.array_equal(st.normalize_obs(obs), venv.normalize_obs(obs))
    with np.load(tmp_path / "vecnormalize.npz", allow_pickle=False) as z:
        assert str(z["format"]) == safeload.NPZ_FORMAT
    # a resume restores them into a fresh VecNormalize exactly
    again = st.vecnormalize(DummyVecEnv([lambda: gym.make(STAND, episode_duration=0.1)]))
    for a, b in ((again.obs_rms, venv.obs_rms), (again.ret_rms, venv.ret_rms)):
        assert np.array_equal(a.mean, b.mean) and np.array_equal(a.var, b.var) and a.count == b.count
    assert (again.clip_obs, again.clip_reward, again.gamma, again.epsilon, again.norm_reward) == \
        (venv.clip_obs, venv.clip_reward, venv.gamma, venv.epsilon, venv.norm_reward)
    assert files.find_vecnormalize(tmp_path / "final_model.zip")[0] == tmp_path / "vecnormalize.npz"
    venv.close()
    again.close()
