"""Issue 20 item 10: every error clear and early.  Each test here fails on the code before
the fix (a late error at reset, a raw traceback, the wrong option blamed, a silently
ignored option, a misleading "checkpoint not found")."""

import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import balance_env  # noqa: F401  (registers the ids)
import evaluate
from balance_env.benchmark.cli import _agent_options
from balance_env.errors import BalanceEnvTypeError, BalanceEnvValueError
from balance_env.world import WorldConfig

ROOT = Path(__file__).resolve().parents[1]
BUNDLED = ROOT / "agents" / "pretrained" / "stand_residual_ppo"
ENV_ID = "balance_env/HOAP1Stand-v2"


def _make(**kwargs):
    return gym.make(ENV_ID, **kwargs)


# ------------------------------------------------------------------ 1. None for a field that has no None
@pytest.mark.parametrize("name", ["kp_scale", "slope_deg", "slope_direction_deg", "tilt_rate_deg_s",
                                  "tilt_max_deg", "tilt_direction_deg"])
def test_none_is_refused_at_construction_where_the_field_has_no_none(name):
    """Before: accepted, then a TypeError deep in the first reset."""
    with pytest.raises(BalanceEnvTypeError, match=rf"world\.{name} must be a number or a range.*got None"):
        WorldConfig.coerce({name: None})


def test_kp_scale_none_fails_at_make_not_at_reset():
    with pytest.raises(BalanceEnvTypeError, match=r"world\.kp_scale .*None is not allowed.*1\.0"):
        _make(world={"kp_scale": None})


@pytest.mark.parametrize("name", ["kv_scale", "kp", "kv", "torque_limit", "joint_speed_limit"])
def test_none_still_means_the_model_value_where_documented(name):
    assert getattr(WorldConfig.coerce({name: None}), name) is None


# ------------------------------------------------------------------ 2. a 0-d numpy array is its number
def test_zero_d_array_is_its_float():
    """Before: a raw ``TypeError: len() of unsized object``."""
    w = WorldConfig.coerce({"kp_scale": np.array(0.5), "slope_deg": np.float64(2.0) * np.ones(())})
    assert w == WorldConfig.coerce({"kp_scale": 0.5, "slope_deg": 2.0})
    env = _make(world={"kp_scale": np.array(0.5)})
    env.reset(seed=0)
    env.close()


@pytest.mark.parametrize("bad", [np.array(True), np.array("x"), np.array(np.nan), np.array(-1.0)])
def test_bad_zero_d_arrays_are_refused_clearly(bad):
    with pytest.raises((BalanceEnvTypeError, BalanceEnvValueError), match=r"world\.kp_scale must be"):
        WorldConfig.coerce({"kp_scale": bad})


# ------------------------------------------------------------------ 3. control_period longer than the episode
def test_control_period_longer_than_the_episode_is_blamed_on_control_period():
    """Before: "episode_duration must be a finite number >= 1e+06 s ..., got 10.0"."""
    with pytest.raises(BalanceEnvValueError, match=r"control_period=1e\+06 s is longer than the episode "
                                                   r"\(episode_duration=10 s, the default for this pattern\)"):
        _make(control_period=1e6)
    # both given: both values named
    with pytest.raises(BalanceEnvValueError, match=r"episode_duration must be a finite number >= 0\.02 s "
                                                   r"\(at least one control period, control_period=0\.02 s\), "
                                                   r"got 0\.01"):
        _make(control_period=0.02, episode_duration=0.01)


def test_episode_of_exactly_one_control_period_is_still_valid():
    env = _make(control_period=0.02, episode_duration=0.02)
    assert env.unwrapped.episode_steps == 1
    env.close()


# ------------------------------------------------------------------ 4. agent env kwargs the scenario overwrites
@pytest.mark.parametrize("key, value", [("pattern", "stand"), ("pushes", None), ("control_period", 0.02),
                                        ("episode_duration", 5.0), ("world", {"kp_scale": 0.5})])
def test_agent_env_kwargs_the_scenario_sets_are_refused(key, value):
    """Before: accepted, then overwritten by the scenario in every episode."""
    import json

    with pytest.raises(BalanceEnvValueError, match=rf"--agent-env-kwargs sets {key}, which the benchmark "
                                                   r"scenario sets"):
        _agent_options("residual", json.dumps({key: value, "observation_extras": "all"}))


def test_agent_env_kwargs_others_and_the_benchmark_period_are_kept():
    got = _agent_options("residual", '{"observation_extras": "all", "control_period": 0.01}')
    assert got["env_kwargs"] == {"observation_extras": "all", "control_period": 0.01}


def test_evaluate_refuses_them_before_any_episode(capsys, tmp_path):
    bare = tmp_path / "zoo"
    bare.mkdir()
    shutil.copy(BUNDLED / "model.zip", bare / "model.zip")
    rc = evaluate.main(["--suite", "stand-levels", "--episodes", "1", "--workers", "1", "--quiet", "--no-plots",
                        "--controllers", f"ppo:{bare / 'model.zip'}", "--agent-action-mode", "residual",
                        "--agent-env-kwargs", '{"pattern": "stand", "world": null}', "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "sets pattern, world, which the benchmark scenario sets" in err
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ 5. --resume RUNFOLDER
def _train_err(argv, capsys):
    from balance_env.agents import train

    with pytest.raises(SystemExit) as exc:
        train.main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


def test_resume_of_a_run_folder_lists_its_checkpoints(tmp_path, capsys):
    """Before: "checkpoint not found: RUN"."""
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    for name in ("final_model.zip", "checkpoints/rl_model_200_steps.zip", "checkpoints/rl_model_1000_steps.zip"):
        (run / name).write_bytes(b"")
    (run / "config.yml").write_text("{}\n")
    err = _train_err(["--resume", str(run)], capsys)
    assert "checkpoint not found" not in err
    assert "--resume takes a checkpoint file of a run folder" in err and f"{run} is a folder" in err
    assert "final_model.zip, checkpoints/rl_model_200_steps.zip, checkpoints/rl_model_1000_steps.zip" in err
    assert f"the latest checkpoint is --resume {run / 'checkpoints' / 'rl_model_1000_steps.zip'}" in err


def test_resume_of_an_empty_folder_says_it_has_no_checkpoint(tmp_path, capsys):
    err = _train_err(["--resume", str(tmp_path)], capsys)
    assert f"{tmp_path} is a folder with no checkpoint (.zip)" in err
