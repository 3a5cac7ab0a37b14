"""train.py, balance_env.agents: hyperparameters, zero-initialised start, training, reloading in a
fresh process, TensorBoard scalars, resume, Ctrl-C, reruns, loader errors.

Budgets are tiny (0.5 s episodes, ~1000 PPO / ~500 SAC steps) so the file runs in about a
minute on 2 cores with ``-n 2``.  Nothing here needs the walking pattern.
"""

from __future__ import annotations

import inspect
import io
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml
from balance_env.agents import (
    ALGO_NAMES,
    DEFAULT_ACTION_MODE,
    EVAL_SEED_BASE,
    MAX_SEED,
    TRAIN_SEED_BASE,
    bundled_agents,
    envs,
    files,
    hparams,
    load_agent,
    models,
    seeds,
    train,
)
from balance_env.agents import sweep as sweep_mod
from balance_env.agents.config import ConfigError, RunConfig
from balance_env.agents.experiment import Experiment

import balance_env

ROOT = Path(__file__).resolve().parents[1]
STAND = balance_env.STAND_ID  # the current ids (-v1); the bundled agents name -v0
WALK = balance_env.WALK_ID
MODES = ("gains", "weights", "gains_weights", "residual", "joint_residual")
METHOD_MODES = ("gains", "weights", "gains_weights", "residual")
SHORT = {"episode_duration": 0.5}
TINY = {
    "ppo": ["--timesteps", "1024", "--hyperparams", "n_steps=128", "batch_size=64", "n_epochs=2",
            "--eval-freq", "512", "--checkpoint-freq", "512"],
    "sac": ["--timesteps", "500", "--hyperparams", "learning_starts=100", "batch_size=64", "gradient_steps=1",
            "buffer_size=2000", "policy_kwargs={net_arch: [64, 64]}", "--eval-freq", "250",
            "--checkpoint-freq", "250"],
}
SUB_ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}

envs.limit_threads(1)  # the in-process env steps below
torch.set_num_threads(1)


def run_train(args: list[str], timeout: float = 240) -> subprocess.CompletedProcess:
    proc = subprocess.run([sys.executable, str(ROOT / "train.py"), "--verbose", "0", "--no-progress", *args],
                          cwd=ROOT, env=SUB_ENV, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"train.py failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


def tiny_args(algo: str, mode: str, out: Path, n_envs: int = 1, extra=()) -> list[str]:
    return ["--algo", algo, "--action-mode", mode, "--n-envs", str(n_envs), "--env-kwargs", json.dumps(SHORT),
            "--eval-episodes", "2", "--out", str(out), *TINY[algo], *extra]


_RUNS: dict[tuple[str, str], Path] = {}


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """``tiny_run(algo, mode)``: the folder of a tiny training run, trained once per test
    process and shared (read-only: copy it before resuming into it)."""
    def get(algo: str, mode: str) -> Path:
        if (algo, mode) not in _RUNS:
            out = tmp_path_factory.mktemp(f"{algo}_{mode}") / "run"
            run_train(tiny_args(algo, mode, out))
            _RUNS[algo, mode] = out
        return _RUNS[algo, mode]

    return get


EVAL_SNIPPET = """
import json, sys
from balance_env.agents import evaluate_agent, load_agent
agent = load_agent(sys.argv[1])
eps = evaluate_agent(agent, episodes=2, seed=int(sys.argv[2]))
vn = agent.vecnormalize
print("RESULT " + json.dumps({"env_id": agent.env_id, "action_mode": agent.action_mode, "episodes": eps,
      "obs_mean": vn.obs_rms.mean.tolist() if vn is not None else None}))
"""


def eval_fresh_process(spec: str, seed: int = 123) -> dict:
    proc = subprocess.run([sys.executable, "-c", EVAL_SNIPPET, spec, str(seed)], cwd=ROOT, env=SUB_ENV,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, f"evaluation failed:\n{proc.stdout}\n{proc.stderr}"
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


def scalars(tb_dir: Path) -> dict[str, list[tuple[int, float]]]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ea = EventAccumulator(str(tb_dir), size_guidance={"scalars": 0})
    ea.Reload()
    return {t: [(e.step, e.value) for e in ea.Scalars(t)] for t in ea.Tags()["scalars"]}


def parse_cfg(argv: list[str]) -> dict:
    return train.config_new(train.build_parser().parse_args(argv), argv)


# ---------------------------------------------------------------------------------- hyperparameters, seeds
@pytest.mark.parametrize("algo", ALGO_NAMES)
def test_yaml_has_every_env_and_mode(algo):
    for env_id in (STAND, WALK):
        for mode in MODES:
            hp = hparams.load_hyperparams(algo, env_id, mode)
            assert hp["n_timesteps"] > 0 and hp["n_envs"] >= 1 and hp["policy"] == "MlpPolicy"
            assert hp["normalize"] == {"norm_obs": True, "norm_reward": False}
            assert hp["zero_init"] is (mode != "joint_residual")
            assert "net_arch" in hp["policy_kwargs"]
            if hp["zero_init"]:
                assert hp["policy_kwargs"]["log_std_init"] == -2.0
            models.check_hyperparams(algo, hp)  # every key is an SB3 argument or a run key
            kw = models.algo_kwargs(algo, hp)
            assert "n_timesteps" not in kw and "zero_init" not in kw and "callback" not in kw
    with pytest.raises(KeyError, match="known entries"):
        hparams.load_hyperparams(algo, STAND, "nope")


def test_seed_ranges_are_disjoint():
    train_seeds = {seeds.train_env_seed(s, r) for s in (0, 1, MAX_SEED) for r in (0, 1, 999)}
    eval_seeds = {seeds.eval_env_seed(s, i) for s in (0, 1, MAX_SEED) for i in (0, 999)}
    assert min(train_seeds) == TRAIN_SEED_BASE >= 1_000_000  # the benchmark's suites use seeds < 1_000_000
    assert max(train_seeds) < EVAL_SEED_BASE <= min(eval_seeds)
    assert seeds.train_env_seed(3, 2) == TRAIN_SEED_BASE + 3 * 1000 + 2
    for bad in (-1, MAX_SEED + 1):
        with pytest.raises(ValueError, match="seed must be"):
            seeds.train_env_seed(bad, 0)
    cfg = parse_cfg(["--seed", "7", "--n-envs", "3"])
    assert cfg.seeds["train_envs"] == [1_007_000, 1_007_001, 1_007_002]
    assert cfg.seeds["eval_env"] == 10_007_000


def test_config_only_applies_overrides(capsys):
    rc = train.main(["--algo", "sac", "--action-mode", "gains", "--timesteps", "1234", "--n-envs", "2",
                     "--hyperparams", "batch_size=32", "policy_kwargs={net_arch: [32]}",
                     "--env-kwargs", '{"episode_duration": 0.5, "control_period": 0.02}', "--config-only"])
    assert rc == 0
    cfg = yaml.safe_load(capsys.readouterr().out)
    assert (cfg["algo"], cfg["env_id"], cfg["action_mode"], cfg["n_timesteps"], cfg["n_envs"]) == \
        ("sac", STAND, "gains", 1234, 2)
    hp = cfg["hyperparams"]
    assert hp["batch_size"] == 32
    assert hp["policy_kwargs"] == {"net_arch": [32], "log_std_init": -2.0}  # merged
    assert cfg["env_kwargs"] == {"episode_duration": 0.5, "control_period": 0.02}
    assert cfg["versions"]["stable_baselines3"] and cfg["versions"]["torch"]
    assert "--timesteps 1234" in cfg["command"]


@pytest.mark.parametrize("argv, message", [
    (["--env-kwargs", "{nope"], "not valid JSON"),
    (["--env-kwargs", '{"action_mode": "gains"}'], "--action-mode"),
    (["--hyperparams", "n_steps"], "KEY=VALUE"),
    (["--seed", "9000"], "seed must be"),
    (["--env", "balance_env/Nope-v0"], "no ppo hyperparameters"),
    (["--config", "/nonexistent/config.yml"], "config file not found: /nonexistent/config.yml"),
])
def test_cli_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        train.main([*argv, "--config-only"])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


# ---------------------------------------------------------------------------------- zero-initialised start
@pytest.mark.parametrize("algo", ALGO_NAMES)
@pytest.mark.parametrize("mode", METHOD_MODES)
def test_fresh_policy_is_the_pure_method(algo, mode, tmp_path):
    cfg = parse_cfg(["--algo", algo, "--action-mode", mode, "--n-envs", "1", "--env-kwargs", json.dumps(SHORT)])
    s = Experiment(cfg, tmp_path / "run").setup()
    try:
        model = s.model
        obs = np.random.default_rng(0).normal(0.0, 3.0, (16, *model.observation_space.shape)).astype(np.float32)
        action, _ = model.predict(obs, deterministic=True)
        assert action.shape == (16, *model.action_space.shape)
        assert np.all(action == 0.0)  # exactly: the balancer unchanged
        noisy, _ = model.predict(obs, deterministic=False)
        assert 0 < np.abs(noisy).max() < 1.0 and 0.05 < noisy.std() < 0.3  # std ~ exp(-2) = 0.135
        if algo == "ppo":
            layer = model.policy.action_net
            assert torch.all(model.policy.log_std == -2.0)
        else:
            layer = model.actor.mu
            assert torch.all(model.actor.log_std.weight == 0) and torch.all(model.actor.log_std.bias == -2.0)
            assert model.random_warmup is False
        assert torch.all(layer.weight == 0) and torch.all(layer.bias == 0)
    finally:
        s.close()


def _episode(env, act, seed):
    obs, info = env.reset(seed=seed)
    obs_seq, com_seq, pushes = [obs], [info["com"]], None
    done = False
    while not done:
        obs, r, term, trunc, info = env.step(act(obs))
        obs_seq.append(obs)
        com_seq.append(info["com"])
        done = term or trunc
        pushes = info["pushes"]
    return np.array(obs_seq), np.array(com_seq), pushes


@pytest.mark.parametrize("algo, mode", [("ppo", "residual"), ("ppo", "gains_weights"), ("sac", "gains"),
                                        ("sac", "weights")])
def test_zero_policy_episode_is_bitwise_the_zero_action_episode(algo, mode, tmp_path):
    env_kwargs = {"episode_duration": 0.4, "pushes": {"magnitude": (0.5, 0.8), "interval": (0.05, 0.15)}}
    cfg = parse_cfg(["--algo", algo, "--action-mode", mode, "--n-envs", "1", "--env-kwargs", json.dumps(env_kwargs)])
    out = tmp_path / "run"
    s = Experiment(cfg, out).setup()
    try:
        files.save_model_atomic(s.model, out / "final_model.zip")
        files.save_vecnormalize_atomic(s.model.get_vec_normalize_env(), out / "vecnormalize.pkl")
        files.atomic_write_text(out / "config.yml", files.dump_yaml(cfg.to_dict()))
        # the SB3 path (VecNormalize + model.predict), as EvalCallback runs it
        venv = s.model.get_vec_normalize_env()
        venv.training = False
        venv.seed(4242)
        obs = venv.reset()
        vec_com = [venv.venv.reset_infos[0]["com"]]
        while True:
            a, _ = s.model.predict(obs, deterministic=True)
            assert np.all(a == 0)
            obs, _, dones, infos = venv.step(a)
            vec_com.append(infos[0]["com"])
            if dones[0]:
                break
    finally:
        s.close()
    agent = load_agent(f"{algo}:{out / 'final_model.zip'}")
    env_a, env_b = agent.make_env(), agent.make_env()
    obs_a, com_a, pushes_a = _episode(env_a, agent.predict, seed=4242)
    obs_b, com_b, pushes_b = _episode(env_b, lambda o: np.zeros(env_b.action_space.shape), seed=4242)
    assert len(pushes_a) >= 1 and pushes_a == pushes_b  # the episode includes pushes
    assert obs_a.shape == obs_b.shape and np.array_equal(obs_a, obs_b)
    assert np.array_equal(com_a, com_b)
    assert np.array_equal(np.array(vec_com), com_b)


# ---------------------------------------------------------------------------------- train, reload, TensorBoard
@pytest.mark.parametrize("algo", ALGO_NAMES)
@pytest.mark.parametrize("mode", MODES)
def test_train_save_reload_in_fresh_process(algo, mode, tiny_run):
    out = tiny_run(algo, mode)
    steps = 1024 if algo == "ppo" else 500
    for name in ("config.yml", "result.yml", "final_model.zip", "vecnormalize.pkl", "best_model.zip",
                 "best_model_vecnormalize.pkl", "evaluations.npz", "progress.csv"):
        assert (out / name).is_file(), name
    ck = steps // 2
    assert (out / "checkpoints" / f"rl_model_{ck}_steps.zip").is_file()
    assert (out / "checkpoints" / f"rl_model_vecnormalize_{ck}_steps.pkl").is_file()
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert (cfg["algo"], cfg["env_id"], cfg["action_mode"], cfg["seed"], cfg["n_timesteps"]) == \
        (algo, STAND, mode, 0, steps)
    entry = hparams.load_hyperparams(algo, STAND, mode).get("env_kwargs") or {}  # e.g. the training worlds
    assert cfg["env_kwargs"] == {**entry, **SHORT} and cfg["seeds"]["train_envs"] == [TRAIN_SEED_BASE]
    result = yaml.safe_load((out / "result.yml").read_text())
    assert result["status"] == "completed" and result["num_timesteps"] >= steps

    res = eval_fresh_process(f"{algo}:{out / 'final_model.zip'}")
    assert (res["env_id"], res["action_mode"]) == (STAND, mode)
    assert len(res["episodes"]) == 2
    for ep in res["episodes"]:
        assert ep["length"] == 50 or ep["fallen"]
        assert ep["is_success"] is (not ep["fallen"])
    with open(out / "vecnormalize.pkl", "rb") as f:
        assert np.array_equal(pickle.load(f).obs_rms.mean, res["obs_mean"])

    tb = scalars(out / "tensorboard")
    evals = [step for step, _ in tb["eval/fall_rate"]]
    assert evals == [ck, 2 * ck]
    assert all(0.0 <= v <= 1.0 for _, v in tb["eval/fall_rate"])
    for tag in ("rollout/com_error_mean", "actions/mean", "actions/std", "actions/abs_max", "eval/mean_reward",
                "eval/success_rate", "eval/com_error_mean"):
        assert tag in tb, tag
    sr = dict(tb["eval/success_rate"])
    assert all(abs(v + sr[s] - 1.0) < 1e-6 for s, v in tb["eval/fall_rate"])
    assert all(0.0 <= v <= 1.0 for _, v in tb["actions/abs_max"])


# ---------------------------------------------------------------------------------- resume, Ctrl-C, rerun
@pytest.mark.parametrize("algo", ALGO_NAMES)
def test_resume_continues_counter_optimiser_and_normalisation(algo, tiny_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(tiny_run(algo, "residual"), out)
    first = 1024 if algo == "ppo" else 500
    ck = first // 2
    ckpt = out / "checkpoints" / f"rl_model_{ck}_steps.zip"
    argv = ["--resume", str(ckpt), "--timesteps", str(first + ck)]
    cfg, run_dir = train.config_resume(train.build_parser().parse_args(argv), argv)
    assert run_dir == out and cfg.resumed[-1]["at_timesteps"] == ck
    assert cfg.resumed[-1]["previous"]["result"]["status"] == "completed"  # the replaced result.yml is kept
    assert cfg.seeds["train_envs"] == [TRAIN_SEED_BASE + 1]  # fresh env rank, same seed block
    s = Experiment(cfg, tmp_path / "scratch", resume=ckpt).setup()
    try:
        assert s.model.num_timesteps == ck == s.start_timesteps
        with open(out / "checkpoints" / f"rl_model_vecnormalize_{ck}_steps.pkl", "rb") as f:
            saved = pickle.load(f)
        vn = s.model.get_vec_normalize_env()
        assert np.array_equal(vn.obs_rms.mean, saved.obs_rms.mean) and np.array_equal(vn.obs_rms.var, saved.obs_rms.var)
        assert vn.obs_rms.count == saved.obs_rms.count and vn.training
        with zipfile.ZipFile(ckpt) as z:
            opt_saved = torch.load(io.BytesIO(z.read("policy.optimizer.pth" if algo == "ppo" else
                                                     "actor.optimizer.pth")))
        opt = (s.model.policy.optimizer if algo == "ppo" else s.model.actor.optimizer).state_dict()
        assert opt_saved["state"] and opt["state"].keys() == opt_saved["state"].keys()
        for k, st in opt_saved["state"].items():
            assert torch.equal(st["exp_avg"], opt["state"][k]["exp_avg"]) and st["step"] == opt["state"][k]["step"]
        if algo == "sac":
            assert s.model.learning_starts == ck + 100 and any("refilling" in n for n in s.notes)
    finally:
        s.close()

    run_train(argv)
    result = yaml.safe_load((out / "result.yml").read_text())
    assert result["start_timesteps"] == ck and result["num_timesteps"] >= first + ck > ck
    with zipfile.ZipFile(out / "final_model.zip") as z:
        assert json.loads(z.read("data"))["num_timesteps"] == result["num_timesteps"]
    cfg = yaml.safe_load((out / "config.yml").read_text())
    assert cfg["resumed"][-1]["at_timesteps"] == ck and cfg["n_timesteps"] == first + ck
    assert (out / "checkpoints" / f"rl_model_{first + ck}_steps.zip").is_file()
    steps = [st for st, _ in scalars(out / "tensorboard")["eval/fall_rate"]]
    assert max(steps) == first + ck  # the resumed segment logs on the continued step axis

    # a resume that has nothing left to do is refused and leaves the run as it was
    before = (out / "config.yml").read_text()
    with pytest.raises(SystemExit):
        train.main(["--resume", str(out / "final_model.zip"), "--timesteps", str(first)])
    assert (out / "config.yml").read_text() == before


def test_resumed_run_checkpoints_and_evaluates_on_the_multiples_of_its_periods(tiny_run, tmp_path):
    """Resumed at 512 steps with periods of 384: checkpoints and evaluations at 768, 1152
    and 1536, where a run that never stopped has them (before: at 896 and 1280, the
    periods counted from the resume)."""
    out = tmp_path / "run"
    shutil.copytree(tiny_run("ppo", "residual"), out)
    run_train(["--resume", str(out / "checkpoints" / "rl_model_512_steps.zip"), "--timesteps", "1536",
               "--checkpoint-freq", "384", "--eval-freq", "384"])
    made = sorted(int(p.stem.split("_")[2]) for p in (out / "checkpoints").glob("rl_model_*_steps.zip"))
    assert made == [512, 768, 1024, 1152, 1536]  # 512 and 1024 from the first segment
    assert np.load(out / "eval_resume1" / "evaluations.npz")["timesteps"].tolist() == [768, 1152, 1536]


def _signal_once_ready(proc: subprocess.Popen, ready, sig, timeout: float, settle: float, poll: float = 0.1):
    """Wait until ``ready()`` (failing if ``proc`` exits or ``timeout`` s pass), let it run
    ``settle`` s more, send ``sig``; returns (stdout, stderr).  Kills ``proc`` if it hangs."""
    try:
        deadline = time.time() + timeout
        while not ready():
            assert proc.poll() is None and time.time() < deadline, proc.communicate()
            time.sleep(poll)
        time.sleep(settle)
        proc.send_signal(sig)
        return proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_ctrl_c_saves_model_and_normalisation(tmp_path):
    out = tmp_path / "run"
    args = tiny_args("ppo", "residual", out, extra=["--tensorboard-log", str(tmp_path / "tb")])
    args[args.index("--timesteps") + 1] = "1000000"
    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), "--verbose", "0", "--no-progress", *args],
                            cwd=ROOT, env=SUB_ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    stdout, stderr = _signal_once_ready(proc, (out / "config.yml").is_file, signal.SIGINT, timeout=120, settle=1.5)
    assert proc.returncode == 130, stdout + stderr
    result = yaml.safe_load((out / "result.yml").read_text())
    assert result["status"] == "interrupted" and 0 <= result["num_timesteps"] < 1_000_000
    assert result["saved"] == ["final_model.zip", "vecnormalize.pkl"]
    agent = load_agent(f"ppo:{out / 'final_model.zip'}")
    assert agent.model.num_timesteps == result["num_timesteps"] and agent.vecnormalize is not None
    assert not list(out.glob(".*.tmp"))  # atomic saves leave no temp files
    assert list((tmp_path / "tb" / "run").glob("events.out.tfevents.*"))  # --tensorboard-log DIR/<run name>
    assert not (out / "tensorboard").exists()


def test_rerun_from_saved_config_is_identical(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    run_train(["--algo", "ppo", "--action-mode", "gains", "--n-envs", "2", "--timesteps", "256",
               "--env-kwargs", '{"episode_duration": 0.3}', "--hyperparams", "n_steps=64", "batch_size=64",
               "n_epochs=2", "--eval-freq", "0", "--checkpoint-freq", "0", "--out", str(a)])
    run_train(["--config", str(a / "config.yml"), "--out", str(b)])
    ca, cb = (yaml.safe_load((d / "config.yml").read_text()) for d in (a, b))
    for key in ("algo", "env_id", "action_mode", "seed", "n_timesteps", "n_envs", "env_kwargs", "hyperparams",
                "training", "seeds"):
        assert ca[key] == cb[key], key
    assert cb["source"]["config"] == str((a / "config.yml").resolve())
    with zipfile.ZipFile(a / "final_model.zip") as za, zipfile.ZipFile(b / "final_model.zip") as zb:
        pa, pb = (torch.load(io.BytesIO(z.read("policy.pth"))) for z in (za, zb))
    assert pa.keys() == pb.keys() and all(torch.equal(pa[k], pb[k]) for k in pa)
    with open(a / "vecnormalize.pkl", "rb") as fa, open(b / "vecnormalize.pkl", "rb") as fb:
        assert np.array_equal(pickle.load(fa).obs_rms.mean, pickle.load(fb).obs_rms.mean)


# ---------------------------------------------------------------------------------- loader errors
@pytest.fixture(scope="module")
def saved_ppo(tmp_path_factory):
    """A fresh (untrained) PPO saved as a run folder, built in-process (no training)."""
    out = tmp_path_factory.mktemp("saved") / "run"
    cfg = parse_cfg(["--n-envs", "1", "--env-kwargs", json.dumps(SHORT)])
    s = Experiment(cfg, out).setup()
    try:
        files.save_model_atomic(s.model, out / "final_model.zip")
        files.save_vecnormalize_atomic(s.model.get_vec_normalize_env(), out / "vecnormalize.pkl")
        files.atomic_write_text(out / "config.yml", files.dump_yaml(cfg.to_dict()))
    finally:
        s.close()
    return out


def test_load_agent_finds_normalisation_and_config(saved_ppo, tmp_path):
    agent = load_agent(f"ppo:{saved_ppo / 'final_model'}")  # .zip may be left out
    assert (agent.env_id, agent.action_mode, agent.env_kwargs) == (STAND, "residual", SHORT)
    assert agent.vecnormalize is not None and agent.vecnormalize.training is False
    obs = np.ones(agent.observation_space.shape, np.float32)
    assert agent.predict(obs).shape == agent.action_space.shape
    # <model>_vecnormalize.pkl is preferred over vecnormalize.pkl; SB3's checkpoint names are found
    d = tmp_path / "ck"
    d.mkdir()
    for name in ("best_model.zip", "rl_model_64_steps.zip"):
        (d / name).write_bytes(b"")
    (d / "vecnormalize.pkl").write_bytes(b"")
    (d / "best_model_vecnormalize.pkl").write_bytes(b"")
    (d / "rl_model_vecnormalize_64_steps.pkl").write_bytes(b"")
    assert files.find_companion(d / "best_model.zip")[0] == d / "best_model_vecnormalize.pkl"
    assert files.find_companion(d / "rl_model_64_steps.zip")[0] == d / "rl_model_vecnormalize_64_steps.pkl"


def test_load_agent_errors(saved_ppo, tmp_path):
    with pytest.raises(ValueError, match=r"unknown algorithm prefix 'td3'.*ppo, sac"):
        load_agent(f"td3:{saved_ppo / 'final_model.zip'}")
    with pytest.raises(ValueError, match="ppo, sac"):
        load_agent(str(saved_ppo / "final_model.zip"))
    missing = tmp_path / "nothing" / "model.zip"
    with pytest.raises(FileNotFoundError, match=f"model file not found: {missing}"):
        load_agent(f"ppo:{missing}")
    corrupt = tmp_path / "corrupt.zip"
    corrupt.write_bytes(b"this is not a zip file")
    with pytest.raises(ValueError, match=f"{corrupt} is not a valid SB3 PPO model"):
        load_agent(f"ppo:{corrupt}")
    with pytest.raises(ValueError, match="trained with ppo"):
        load_agent(f"sac:{saved_ppo / 'final_model.zip'}")
    # the run normalised observations: missing statistics are an error, not a silent fallback
    run = tmp_path / "run"
    run.mkdir()
    for name in ("final_model.zip", "config.yml"):
        (run / name).write_bytes((saved_ppo / name).read_bytes())
    with pytest.raises(FileNotFoundError, match="no VecNormalize statistics.*vecnormalize.pkl"):
        load_agent(f"ppo:{run / 'final_model.zip'}")
    (run / "vecnormalize.pkl").write_bytes(b"garbage")
    with pytest.raises(ValueError, match=f"{run / 'vecnormalize.pkl'} is not a valid VecNormalize"):
        load_agent(f"ppo:{run / 'final_model.zip'}")


def test_resume_errors(saved_ppo, tmp_path, capsys):
    def err(argv):
        with pytest.raises(SystemExit) as exc:
            train.main(argv)
        assert exc.value.code == 2
        return capsys.readouterr().err

    missing = saved_ppo / "checkpoints" / "rl_model_99_steps.zip"
    assert f"checkpoint not found: {missing}" in err(["--resume", str(missing)])
    corrupt = tmp_path / "run" / "checkpoints" / "rl_model_64_steps.zip"
    corrupt.parent.mkdir(parents=True)
    (tmp_path / "run" / "config.yml").write_bytes((saved_ppo / "config.yml").read_bytes())
    corrupt.write_bytes(b"PK\x03\x04 truncated")
    assert f"{corrupt} is not a valid SB3 PPO model" in err(["--resume", str(corrupt)])
    orphan = tmp_path / "orphan.zip"
    orphan.write_bytes((saved_ppo / "final_model.zip").read_bytes())
    assert "no config.yml" in err(["--resume", str(orphan)])
    ok = str(saved_ppo / "final_model.zip")
    assert "--seed cannot be combined with --resume" in err(["--resume", ok, "--seed", "3"])
    assert "conflicts with the run" in err(["--resume", ok, "--algo", "sac"])
    before = (saved_ppo / "config.yml").read_text()
    with zipfile.ZipFile(saved_ppo / "final_model.zip") as z:
        assert json.loads(z.read("data"))["num_timesteps"] == 0
    assert (saved_ppo / "config.yml").read_text() == before  # failed resumes leave the run untouched


# ---------------------------------------------------------------------------------- typed config, bundled agents
def cli_error(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        train.main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


def test_config_rejects_unknown_keys(tmp_path, capsys):
    good = parse_cfg(["--n-envs", "1"]).to_dict()
    assert RunConfig.from_dict(good).to_dict() == good  # the round trip of RUN/config.yml
    with pytest.raises(ConfigError, match=r"unknown key\(s\) 'n_timestep' in x\.yml; allowed: algo, env_id"):
        RunConfig.from_dict({**good, "n_timestep": 5}, "x.yml")
    with pytest.raises(ConfigError, match=r"'eval_freqq' in config: training; allowed: eval_freq, eval_episodes"):
        RunConfig.from_dict({**good, "training": {**good["training"], "eval_freqq": 1}})
    with pytest.raises(ConfigError, match="missing hyperparams"):
        RunConfig.from_dict({k: v for k, v in good.items() if k != "hyperparams"})
    path = tmp_path / "config.yml"
    path.write_text(files.dump_yaml({**good, "n_timestep": 5}))
    assert "unknown key(s) 'n_timestep'" in cli_error(["--config", str(path), "--config-only"], capsys)


@pytest.mark.parametrize("algo, override, message, allowed", [
    ("ppo", "n_step=128", "unknown ppo hyperparameter(s) n_step; allowed:", "n_steps"),
    ("sac", "n_epochs=3", "unknown sac hyperparameter(s) n_epochs; allowed:", "gradient_steps"),
    ("ppo", "policy_kwargs={net_archh: [8]}", "unknown ppo policy_kwargs net_archh; allowed:", "net_arch"),
    ("sac", "warmup=sometimes", "warmup must be 'policy' or 'random', got 'sometimes'", ""),
    ("ppo", "zero_init=yes please", "zero_init must be true or false, got 'yes please'", ""),
])
def test_unknown_hyperparameter_fails_at_validation(algo, override, message, allowed, capsys):
    """Before: accepted by --config-only, and a TypeError only once the model was built."""
    err = cli_error(["--algo", algo, "--hyperparams", override, "--config-only"], capsys)
    assert message in err and allowed in err.partition(message)[2]


def test_default_action_mode_is_the_envs():
    from balance_env.env import BalanceEnv

    assert inspect.signature(BalanceEnv).parameters["action_mode"].default == DEFAULT_ACTION_MODE


def test_bundled_agents_by_name(tmp_path):
    bundled = bundled_agents()
    assert set(bundled) >= {"stand_residual_ppo", "walk_gains_ppo", "walk_residual_ppo"}
    assert all(p.name == "model.zip" and p.is_file() for p in bundled.values())
    agent = load_agent("ppo:stand_residual_ppo")
    # the bundled agents were trained on the first release's id
    assert agent.path == bundled["stand_residual_ppo"]
    assert (agent.env_id, agent.action_mode) == ("balance_env/HOAP1Stand-v0", "residual")
    with pytest.raises(FileNotFoundError, match="bundled agents: stand_residual_ppo"):
        load_agent("ppo:no_such_agent")


def test_bundled_posture_offset_agent_survives_the_soft_servo_walk_the_pure_method_falls_in():
    """The issue-13 agent (the median seed by its final evaluation, selection.yml) loads by
    name over cog_jacobian_robust, and reproduces the benchmark on walk-soft-servo
    scenario 3 (seed 0 of the standard comparison): it walks, the pure method falls."""
    from balance_env.benchmark.runner import run_episode
    from balance_env.benchmark.suites import make_suite

    name = "walk_posture_offset_ppo_seed0"
    agent = load_agent(f"ppo:{name}")
    assert (agent.env_id, agent.action_mode) == ("balance_env/HOAP1Walk-v2", "posture_offset")
    assert agent.env_kwargs["controller"] == "cog_jacobian_robust" and agent.env_kwargs["action_filter"] == 0.0
    sel = yaml.safe_load((bundled_agents()[name].parent / "selection.yml").read_text())
    assert sel["chosen_seed"] == 0 and [r["final_falls"] for r in sel["seeds"]] == [6, 1, 8]
    sc = make_suite("walk-soft-servo", 40, seed=0)[3]
    assert run_episode("cog_jacobian", sc)["fallen"]
    assert not run_episode(f"ppo:{name}", sc)["fallen"]


def test_load_agent_without_config_needs_the_action_mode(saved_ppo, tmp_path):
    bare = tmp_path / "bare"
    bare.mkdir()
    for name in ("final_model.zip", "vecnormalize.pkl"):
        shutil.copy(saved_ppo / name, bare / name)
    with pytest.raises(ValueError, match="no config.yml.*pass the model's action_mode"):
        load_agent(f"ppo:{bare / 'final_model.zip'}")
    with pytest.raises(ValueError, match="unknown action_mode 'nope'"):
        load_agent(f"ppo:{bare / 'final_model.zip'}", action_mode="nope")
    agent = load_agent(f"ppo:{bare}", action_mode="residual", env_kwargs=SHORT, env_id=STAND)
    assert agent.path == bare / "final_model.zip" and agent.vecnormalize is not None and agent.config is None
    env = agent.make_env()
    try:
        obs, _ = env.reset(seed=1)
        assert agent.predict(obs).shape == env.action_space.shape
    finally:
        env.close()
    wrong = load_agent(f"ppo:{bare}", action_mode="gains", env_id=STAND)
    with pytest.raises(ValueError, match="(observation|action)_space has shape"):  # v2 observes the last action
        wrong.make_env()
    with pytest.raises(ValueError, match="conflicts with"):
        load_agent(f"ppo:{saved_ppo / 'final_model.zip'}", action_mode="gains")


# ---------------------------------------------------------------------------------- run files (issue 11 §4)
def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


def test_force_moves_the_old_run_aside(tiny_run, tmp_path):
    """Before: the old run's checkpoints, best model and logs stayed under the new config.yml."""
    out = tmp_path / "run"
    shutil.copytree(tiny_run("ppo", "residual"), out)
    old = _tree(out)
    assert "checkpoints/rl_model_512_steps.zip" in old and "best_model.zip" in old
    run_train(["--algo", "ppo", "--action-mode", "gains", "--n-envs", "1", "--env-kwargs", json.dumps(SHORT),
               "--timesteps", "64", "--hyperparams", "n_steps=64", "batch_size=64", "n_epochs=1", "--eval-freq", "0",
               "--checkpoint-freq", "0", "--out", str(out), "--force"])
    new = _tree(out)
    assert not any(k.startswith(("checkpoints", "best_model", "evaluations", "eval")) for k in new), sorted(new)
    assert sorted(k for k in new if k.startswith("monitor/")) == ["monitor/train_0.monitor.csv"]
    assert yaml.safe_load(new["config.yml"])["action_mode"] == "gains"
    (aside,) = tmp_path.glob("run.replaced-*")
    assert _tree(aside) == old  # nothing lost
    assert load_agent(f"ppo:{aside / 'best_model.zip'}").action_mode == "residual"


def test_failed_resume_leaves_the_run_untouched(tmp_path, capsys):
    """Before: config.yml and result.yml were rewritten, then the resumed SAC crashed on the
    replay buffer's env count; a torn checkpoint left new monitor logs behind."""
    out = tmp_path / "run"
    cfg = parse_cfg(["--algo", "sac", "--action-mode", "gains", "--n-envs", "1", "--env-kwargs", json.dumps(SHORT),
                     "--hyperparams", "save_replay_buffer=true", "buffer_size=1000", "policy_kwargs={net_arch: [16]}"])
    s = Experiment(cfg, out).setup()
    try:
        s.save("completed", None, 1.0)
        files.save_replay_buffer_atomic(s.model, out / "replay_buffer.pkl")
        files.atomic_write_text(out / "config.yml", files.dump_yaml(cfg.to_dict()))
    finally:
        s.close()
    torn = out / "checkpoints" / "rl_model_10_steps.zip"
    torn.parent.mkdir()
    with zipfile.ZipFile(out / "final_model.zip") as z, zipfile.ZipFile(torn, "w") as t:
        t.writestr("data", z.read("data"))  # the step counter reads fine, the weights are gone
    before = _tree(out)
    err = cli_error(["--resume", str(out / "final_model.zip"), "--timesteps", "500", "--n-envs", "2"], capsys)
    assert "replay_buffer.pkl was saved with 1 env(s); resume with --n-envs 1" in err
    assert _tree(out) == before
    assert f"{torn} is not a valid SB3 SAC model" in cli_error(["--resume", str(torn), "--timesteps", "500"], capsys)
    assert _tree(out) == before


class _Killed(BaseException):
    """A kill in the middle of a write."""


def test_checkpoints_are_written_atomically(tmp_path):
    """Before: SB3's CheckpointCallback wrote the zip in place; a kill mid-write left a torn
    rl_model_<N>_steps.zip that a resume would pick up."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    out = tmp_path / "run"
    cfg = parse_cfg(["--n-envs", "1", "--env-kwargs", json.dumps(SHORT), "--checkpoint-freq", "64", "--eval-freq", "0"])
    s = Experiment(cfg, out).setup()
    try:
        (cb,) = [c for c in s.callbacks if isinstance(c, CheckpointCallback)]
        cb.init_callback(s.model)
        cb.n_calls, s.model.num_timesteps = cb.save_freq - 1, 64
        cb.on_step()
        good = out / "checkpoints" / "rl_model_64_steps.zip"
        saved = good.read_bytes()

        def killed_mid_write(path, *args, **kwargs):
            Path(path).write_bytes(saved[: len(saved) // 2])
            raise _Killed

        s.model.save = killed_mid_write
        cb.n_calls, s.model.num_timesteps = 2 * cb.save_freq - 1, 128
        with pytest.raises(_Killed):
            cb.on_step()
    finally:
        s.close()
    assert good.read_bytes() == saved
    assert sorted(p.name for p in (out / "checkpoints").glob("*.zip")) == ["rl_model_64_steps.zip"]
    assert not list((out / "checkpoints").glob(".*.tmp"))


def test_run_files_are_shared(tiny_run):
    """Before: every run file had mode 0600 (tempfile.mkstemp's), whatever the umask."""
    out = tiny_run("ppo", "residual")
    mask = os.umask(0)
    os.umask(mask)
    names = ["config.yml", "result.yml", "final_model.zip", "vecnormalize.pkl", "best_model.zip",
             "best_model_vecnormalize.pkl", "best_model.yml", "checkpoints/rl_model_512_steps.zip",
             "checkpoints/rl_model_vecnormalize_512_steps.pkl"]
    modes = {n: oct((out / n).stat().st_mode & 0o777) for n in names}
    assert modes == {n: oct(0o666 & ~mask) for n in names}


def test_versions_recorded_and_resume_refuses_to_mix_them(tiny_run, tmp_path, capsys):
    import mujoco
    import numba
    import stable_baselines3

    out = tmp_path / "run"
    shutil.copytree(tiny_run("ppo", "residual"), out)
    cfg = yaml.safe_load((out / "config.yml").read_text())
    for name, mod in (("mujoco", mujoco), ("numpy", np), ("numba", numba), ("torch", torch),
                      ("stable_baselines3", stable_baselines3)):
        assert cfg["versions"][name] == str(mod.__version__), name
    cfg["versions"]["mujoco"] = "0.0.1"
    (out / "config.yml").write_text(files.dump_yaml(cfg))
    before = _tree(out)
    argv = ["--resume", str(out / "final_model.zip"), "--timesteps", "2048"]
    err = cli_error(argv, capsys)
    assert f"mujoco 0.0.1 -> {mujoco.__version__}" in err and "--allow-version-change" in err
    assert _tree(out) == before
    argv.append("--allow-version-change")
    cfg2, _ = train.config_resume(train.build_parser().parse_args(argv), argv)
    assert cfg2.resumed[-1]["version_changes"] == [f"mujoco 0.0.1 -> {mujoco.__version__}"]
    assert cfg2.versions["mujoco"] == mujoco.__version__


# ---------------------------------------------------------------------------------- seed sweeps (issue 13)
SWEEP_TINY = ["--algo", "ppo", "--action-mode", "residual", "--n-envs", "1", "--env-kwargs", json.dumps(SHORT),
              "--hyperparams", "n_steps=256", "batch_size=128", "n_epochs=1", "policy_kwargs={net_arch: [32, 32]}",
              "--eval-freq", "0", "--verbose", "0", "--no-progress"]


def _policy(path: Path) -> dict:
    with zipfile.ZipFile(path) as z:
        return torch.load(io.BytesIO(z.read("policy.pth")))


def _same_policy(a: Path, b: Path) -> bool:
    pa, pb = _policy(a), _policy(b)
    return pa.keys() == pb.keys() and all(torch.equal(pa[k], pb[k]) for k in pa)


@pytest.mark.parametrize("argv, message", [
    (["--seeds", "0,x"], "--seeds '0,x': 'x' is not an integer"),
    (["--seeds", "0,1,0"], "seed 0 is given twice"),
    (["--seeds", f"0,{MAX_SEED + 1}"], f"seed {MAX_SEED + 1} is outside [0, {MAX_SEED}]"),
    (["--seeds", ""], "--seeds must be comma-separated integers"),
    (["--seed", "1", "--seeds", "0,1"], "--seed 1 and --seeds 0,1 exclude each other"),
    (["--seeds", "0,1", "--resume", "x.zip"], "--seeds cannot be combined with --resume"),
    (["--backend", "ray"], "--backend applies to seed sweeps only"),
    (["--workers", "2"], "--workers applies to seed sweeps only"),
    (["--seeds", "0,1", "--workers", "0"], "--workers must be an integer >= 1, got 0"),
    (["--seeds", "0,1", "--ray-address", "auto"], "--ray-address needs --backend ray"),
])
def test_sweep_cli_errors(argv, message, capsys):
    err = cli_error([*argv, "--config-only"], capsys)
    assert message in err, err


def test_sweep_backend_ray_without_ray(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # "import ray" raises ImportError
    err = cli_error(["--seeds", "0,1", "--backend", "ray", "--config-only"], capsys)
    assert "--backend ray needs Ray, which is not installed" in err and "--backend local" in err


def test_sweep_config_only_plans_one_run_per_seed(tmp_path, capsys):
    rc = train.main([*SWEEP_TINY, "--timesteps", "2048", "--seeds", "3,1", "--out", str(tmp_path / "sw"),
                     "--config-only"])
    assert rc == 0
    plan = yaml.safe_load(capsys.readouterr().out)
    assert [s["seed"] for s in plan["seeds"]] == [3, 1] and plan["backend"] == "local"
    for item in plan["seeds"]:
        s, argv = item["seed"], item["argv"]
        assert item["run"] == str((tmp_path / "sw" / f"seed_{s}").resolve())
        assert argv[-4:] == ["--seed", str(s), "--out", item["run"]] and "--seeds" not in argv
    assert not (tmp_path / "sw").exists()  # nothing written


def test_seed_sweep_local_and_ray_give_the_same_policies(tmp_path):
    """2 seeds x 2048 steps locally (in this process) and as Ray tasks on a local Ray."""
    ray = pytest.importorskip("ray")
    local, remote = tmp_path / "local", tmp_path / "ray"
    args = [*SWEEP_TINY, "--timesteps", "2048", "--checkpoint-freq", "1024", "--seeds", "0,1"]
    assert train.main([*args, "--out", str(local)]) == 0
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        assert train.main([*args, "--out", str(remote), "--backend", "ray"]) == 0
    finally:
        ray.shutdown()
    for sweep in (local, remote):
        manifest = yaml.safe_load((sweep / "sweep.yml").read_text())
        assert manifest["status"] == "completed" and manifest["num_timesteps"] == 2 * 2048
        assert [(s["seed"], s["status"], s["num_timesteps"]) for s in manifest["seeds"]] == \
            [(0, "completed", 2048), (1, "completed", 2048)]
        for s in (0, 1):
            run = sweep / f"seed_{s}"
            assert manifest["seeds"][s]["run"] == str(run.resolve())
            for name in ("config.yml", "result.yml", "final_model.zip", "vecnormalize.pkl",
                         "checkpoints/rl_model_1024_steps.zip"):
                assert (run / name).is_file(), (run, name)
            cfg = yaml.safe_load((run / "config.yml").read_text())
            assert cfg["seed"] == s and cfg["seeds"]["train_envs"] == [TRAIN_SEED_BASE + 1000 * s]
    for s in (0, 1):
        assert _same_policy(local / f"seed_{s}" / "final_model.zip", remote / f"seed_{s}" / "final_model.zip")
        with open(local / f"seed_{s}" / "vecnormalize.pkl", "rb") as fa, \
                open(remote / f"seed_{s}" / "vecnormalize.pkl", "rb") as fb:
            assert np.array_equal(pickle.load(fa).obs_rms.mean, pickle.load(fb).obs_rms.mean)
    assert not _same_policy(local / "seed_0" / "final_model.zip", local / "seed_1" / "final_model.zip")


def test_sweep_resume_skips_finished_seeds_and_continues_the_others(tmp_path, capsys):
    sweep = tmp_path / "sw"
    args = [*SWEEP_TINY, "--timesteps", "512", "--checkpoint-freq", "256", "--seeds", "0,1,2", "--out", str(sweep)]
    assert train.main(args) == 0
    # a new sweep into the same folder is refused
    assert "already holds a sweep" in cli_error(args, capsys)
    done = (sweep / "seed_0" / "final_model.zip").read_bytes()
    # seed 1 was killed after its 256-step checkpoint; seed 2 before it saved anything
    run1 = sweep / "seed_1"
    for name in ("final_model.zip", "vecnormalize.pkl", "result.yml", "checkpoints/rl_model_512_steps.zip",
                 "checkpoints/rl_model_vecnormalize_512_steps.pkl"):
        (run1 / name).unlink()
    run2 = sweep / "seed_2"
    for name in ("final_model.zip", "vecnormalize.pkl", "result.yml"):
        (run2 / name).unlink()
    shutil.rmtree(run2 / "checkpoints")
    assert train.main(["--resume", str(sweep), "--verbose", "0", "--no-progress"]) == 0
    manifest = yaml.safe_load((sweep / "sweep.yml").read_text())
    by_seed = {s["seed"]: s for s in manifest["seeds"]}
    assert [by_seed[s]["action"] for s in (0, 1, 2)] == ["skip", "resume", "train"]
    assert all(by_seed[s]["status"] == "completed" and by_seed[s]["num_timesteps"] == 512 for s in (0, 1, 2))
    assert manifest["num_timesteps"] == 3 * 512  # nothing counted twice
    assert (sweep / "seed_0" / "final_model.zip").read_bytes() == done  # the finished seed was not retrained
    cfg1 = yaml.safe_load((run1 / "config.yml").read_text())
    assert cfg1["resumed"][-1]["at_timesteps"] == 256 and cfg1["resumed"][-1]["from"].endswith("rl_model_256_steps.zip")
    result1 = yaml.safe_load((run1 / "result.yml").read_text())
    assert (result1["start_timesteps"], result1["num_timesteps"]) == (256, 512)
    assert list(tmp_path.glob("sw/seed_2.replaced-*"))  # the partial run of seed 2 was moved aside, not deleted
    assert yaml.safe_load((run2 / "result.yml").read_text())["start_timesteps"] == 0
    # everything done: a second resume trains nothing
    assert train.main(["--resume", str(sweep), "--verbose", "0", "--no-progress"]) == 0
    manifest = yaml.safe_load((sweep / "sweep.yml").read_text())
    assert [s["action"] for s in manifest["seeds"]] == ["skip"] * 3 and len(manifest["resumed"]) == 2
    # a resume keeps the sweep's own --workers unless given again (before: always 1, one seed at a time)
    manifest["workers"] = 3
    (sweep / "sweep.yml").write_text(yaml.safe_dump(manifest))
    capsys.readouterr()
    assert train.main(["--resume", str(sweep), "--config-only"]) == 0
    planned = yaml.safe_load(capsys.readouterr().out)
    assert (planned["backend"], planned["workers"]) == ("local", 3)
    assert train.main(["--resume", str(sweep), "--workers", "2", "--config-only"]) == 0
    assert yaml.safe_load(capsys.readouterr().out)["workers"] == 2


def test_sigterm_stops_a_parallel_sweep_with_every_running_seed_saved(tmp_path):
    """SIGTERM to a --workers 2 sweep: the sweep hands each running seed one SIGTERM, each
    saves its model, the manifest records them (and the seed that never started as
    pending), the exit code is 130, and --resume continues from what was saved."""
    sweep = tmp_path / "sw"
    args = [*SWEEP_TINY, "--timesteps", "1000000", "--checkpoint-freq", "0", "--seeds", "0,1,2", "--workers", "2",
            "--out", str(sweep)]
    proc = subprocess.Popen([sys.executable, str(ROOT / "train.py"), *args], cwd=ROOT, env=SUB_ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    def both_training() -> bool:  # both seeds have started training (their SB3 CSV logs exist)
        return all((sweep / f"seed_{s}" / "progress.csv").is_file() for s in (0, 1))

    stdout, stderr = _signal_once_ready(proc, both_training, signal.SIGTERM, timeout=180, settle=2.0, poll=0.2)
    assert proc.returncode == 130, stdout + stderr
    manifest = yaml.safe_load((sweep / "sweep.yml").read_text())
    by_seed = {s["seed"]: s for s in manifest["seeds"]}
    assert manifest["status"] == "interrupted"
    for s in (0, 1):
        result = yaml.safe_load((sweep / f"seed_{s}" / "result.yml").read_text())
        assert by_seed[s]["status"] == result["status"] == "interrupted"
        assert by_seed[s]["num_timesteps"] == result["num_timesteps"] > 0
        assert (sweep / f"seed_{s}" / "final_model.zip").is_file()
    assert by_seed[2]["status"] == "pending" and not (sweep / "seed_2" / "result.yml").exists()
    assert manifest["num_timesteps"] == by_seed[0]["num_timesteps"] + by_seed[1]["num_timesteps"]
    plan = sweep_mod.plan_resume(sweep, None, [])[1]
    assert [it["action"] for it in plan] == ["resume", "resume", "train"]


def test_vec_env_choice_changes_speed_only(tmp_path, capsys):
    """--vec-env dummy (every env in the learner's process) and subproc give the same run."""
    args = [*SWEEP_TINY, "--n-envs", "2", "--timesteps", "256", "--hyperparams", "n_steps=64", "batch_size=64",
            "--checkpoint-freq", "0"]
    for vec in ("dummy", "subproc"):
        assert train.main([*args, "--vec-env", vec, "--out", str(tmp_path / vec)]) == 0
        cfg = yaml.safe_load((tmp_path / vec / "config.yml").read_text())
        assert cfg["training"]["vec_env"] == vec
    assert _same_policy(tmp_path / "dummy" / "final_model.zip", tmp_path / "subproc" / "final_model.zip")
    assert "invalid choice: 'threads'" in cli_error([*args, "--vec-env", "threads", "--config-only"], capsys)
    good = parse_cfg(["--n-envs", "1"]).to_dict()
    with pytest.raises(ConfigError, match="vec_env must be one of auto, dummy, subproc, got 'x'"):
        RunConfig.from_dict({**good, "training": {**good["training"], "vec_env": "x"}}).validate()
