"""Issue 11 §4: environment inputs that used to crash, hang or count twice.

Each bad input is refused when the environment (or its reset) is built, with a
``balance_env.errors`` class whose message names the bad value and what is allowed."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

from balance_env.env import BalanceEnv
from balance_env.errors import BalanceEnvError, BalanceEnvTypeError, BalanceEnvValueError
from balance_env.pushes import PushConfig


@pytest.mark.parametrize("pushes, exc, match", [
    ({"duration": math.inf}, BalanceEnvValueError, r"push duration must be a finite number > 0.*inf"),
    ({"interval": (0, 1e-6)}, BalanceEnvValueError, r"push interval.*low >= the push duration \(0.05 s\)"),
    ({"interval": (0.01, 0.02), "duration": 0.05}, BalanceEnvValueError, r"push interval.*low >= the push duration"),
    ({"magnitude": 1.0}, BalanceEnvTypeError, r"push magnitude must be a range \(low, high\) of 2.*got 1\.0"),
    ({"magnitude": (1, 2, 3)}, BalanceEnvTypeError, r"push magnitude must be a range.*\(1, 2, 3\)"),
    ({"magnitude": (2.0, 1.0)}, BalanceEnvValueError, r"push magnitude.*low <= high"),
    ({"magnitude": ("0.1", 1.0)}, BalanceEnvTypeError, r"push magnitude"),
    ({"height": math.nan}, BalanceEnvValueError, r"push height must be a finite number.*nan"),
    ({"unit": 3}, BalanceEnvValueError, r"unit must be 'Ns' or 'jcap', got 3"),
])
def test_bad_push_configs_are_refused_at_construction(pushes, exc, match):
    with pytest.raises(exc, match=match):
        BalanceEnv(pushes=pushes)


def test_one_step_schedules_at_most_one_push_per_push_duration():
    """The interval's lower bound keeps a step's push count bounded (it was ~18,000)."""
    env = BalanceEnv(pushes={"interval": (0.05, 0.05), "magnitude": (0.0, 0.0)}, control_period=0.5)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(3, np.float32))
    starts = [p["start"] for p in info["pushes"]]
    assert 1 <= len(starts) <= 0.5 / 0.05 and np.all(np.diff(starts) >= 0.05 - 1e-9)


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(episode_duration="5"), BalanceEnvTypeError, r"episode_duration must be a finite number.*'5' \(str\)"),
    (dict(episode_duration=0.004), BalanceEnvValueError, r"episode_duration.*>= 0\.01.*one control period.*0\.004"),
    (dict(episode_duration=math.nan), BalanceEnvValueError, r"episode_duration.*nan"),
    (dict(world={"com_noise": "0.1"}), BalanceEnvTypeError, r"world\.com_noise must be a finite number.*'0\.1'"),
    (dict(world={"mass_scale": 1.0}), BalanceEnvValueError, r"world\.mass_scale.*< 1.*1\.0"),
    (dict(world={"kp_scale": "0.5"}), BalanceEnvTypeError, r"kp_scale must be a number or a range.*'0\.5' \(str"),
    (dict(world={"joint_speed_limit": 0.0}), BalanceEnvValueError, r"world\.joint_speed_limit .*> 0 rad/s.*0\.0"),
    (dict(world={"slope_deg": [1.0, 60.0]}), BalanceEnvValueError, r"world\.slope_deg .*<= 45 deg.*60\.0"),
    (dict(world={"torque_limit": math.inf}), BalanceEnvValueError, r"world\.torque_limit .*inf"),
    (dict(world={"contact": "ice"}), BalanceEnvValueError, r"world\.contact must be one of .*'ice'"),
    (dict(world={"sensing": {"mode": "psychic"}}), BalanceEnvValueError, r"sensing\.mode must be one of"),
    (dict(world={"servo": 1}), BalanceEnvValueError, r"unknown world option\(s\) \['servo'\]; allowed: .*kp_scale"),
    (dict(control_period=True), BalanceEnvTypeError, r"control_period must be a finite number.*True \(bool\)"),
    (dict(control_period="0.01"), BalanceEnvTypeError, r"control_period"),
    (dict(width=-5), BalanceEnvValueError, r"width must be a positive integer, got -5"),
    (dict(height=0), BalanceEnvValueError, r"height must be a positive integer, got 0"),
    (dict(width=480.5), BalanceEnvTypeError, r"width must be a positive integer, got 480\.5"),
    (dict(gain_range="4"), BalanceEnvTypeError, r"gain_range must be a finite number >= 1"),
    (dict(residual_scale=-1e-5), BalanceEnvValueError, r"residual_scale must be a finite number >= 0"),
    (dict(reward_weights={"speed": 1.0}), BalanceEnvValueError, r"'speed'.*alive"),
    (dict(reward_weights={"alive": "1"}), BalanceEnvTypeError, r"reward_weights\['alive'\]"),
])
def test_bad_env_kwargs_are_refused_with_their_name(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        BalanceEnv(pushes=None, **kwargs)


def test_numpy_reals_are_accepted():
    env = BalanceEnv(pushes={"magnitude": (np.float32(0.5), np.float64(1.0)), "duration": np.float32(0.05)},
                     control_period=np.float32(0.01), episode_duration=np.float64(0.05), width=np.int64(64))
    assert env.control_period == 0.01 and env.n_sub == 10 and env.episode_steps == 5 and env.width == 64
    assert env.push_config.magnitude == (0.5, 1.0) and type(env.push_config.magnitude[0]) is float
    env.reset(seed=0)
    env.step(np.zeros(3, np.float32))


@pytest.mark.parametrize("options, match", [
    ({"trunk_com_offset": [math.nan, 0.0, 0.0]}, r"trunk_com_offset must be 3 finite numbers"),
    ({"trunk_com_offset": [0.01, 0.0]}, r"trunk_com_offset must be 3 finite numbers"),
    ({"pushes": [{"start": math.nan, "impulse": [1.0, 0.0, 0.0]}]}, r"push start must be a finite number >= 0"),
    ({"pushes": [{"start": 0.5, "impulse": [1.0, math.inf, 0.0]}]}, r"push impulse must be 3 finite numbers"),
    ({"pushes": [{"start": 0.5, "impulse": [1.0, 0.0, 0.0], "duration": math.inf}]}, r"push duration"),
    ({"pushes": [{"start": 0.5, "impuls": [1.0, 0.0, 0.0]}]}, r"unknown key\(s\) \['impuls'\]"),
    ({"pushes": {"start": 0.5, "impulse": [1.0, 0.0, 0.0]}}, r"list of push dicts"),
    ({"mass_factors": [1.0, 2.0]}, r"mass_factors must be \d+ finite numbers"),
])
def test_bad_reset_options_are_refused(options, match):
    env = BalanceEnv(pushes=None)
    with pytest.raises(BalanceEnvError, match=match):
        env.reset(seed=0, options=options)


def _end_warnings(caught):
    return [w for w in caught if "after the episode ended" in str(w.message)]


@pytest.mark.parametrize("how", ["truncated", "terminated"])
def test_step_after_the_end_warns_once(how):
    if how == "truncated":
        env = BalanceEnv(pushes=None, episode_duration=0.02)
        options = None
    else:
        env = BalanceEnv(pushes=None, action_mode="joint_residual")
        options = {"pushes": [{"start": 0.0, "impulse": [6.0, 0.0, 0.0]}]}
    env.reset(seed=0, options=options)
    zero = np.zeros(env.action_space.shape, np.float32)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for _ in range(300):
            _, _, term, trunc, _ = env.step(zero)
            if term or trunc:
                break
        assert (term if how == "terminated" else trunc)
        assert _end_warnings(caught) == []
        env.step(zero)
        env.step(zero)
        assert len(_end_warnings(caught)) == 1
        env.reset(seed=0, options=options)  # a new episode: no warning, and the flag is re-armed
        env.step(zero)
        assert len(_end_warnings(caught)) == 1


def test_pushconfig_lists_from_json_still_work():
    cfg = PushConfig(magnitude=[0.5, 1.0], interval=[1.0, 2.0])
    assert cfg.magnitude == (0.5, 1.0) and cfg.interval == (1.0, 2.0)


def test_gym_make_refuses_bad_input_at_make():
    with pytest.raises(BalanceEnvValueError, match="width"):
        gym.make("balance_env:balance_env/HOAP1Stand-v0", width=-5, render_mode="rgb_array")


def test_render_size_beyond_the_offscreen_buffer_fails_at_construction():
    with pytest.raises(BalanceEnvValueError, match="width"):
        BalanceEnv(pushes=None, render_mode="rgb_array", width=100000)


def test_human_render_without_a_display_raises_instead_of_killing_the_process():
    """Run in a child process with no display: the env must raise a BalanceEnvError (it
    used to abort the whole process in GLFW)."""
    import os
    import subprocess
    import sys

    code = ("from balance_env.env import BalanceEnv\n"
            "from balance_env.errors import BalanceEnvError\n"
            "try:\n"
            "    env = BalanceEnv(render_mode='human', pushes=None)\n"
            "    env.reset(seed=0)\n"
            "    env.step([0.0, 0.0, 0.0])\n"
            "except BalanceEnvError as exc:\n"
            "    print('refused:', exc)\n")
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("refused: render_mode='human' needs a display"), out.stdout
