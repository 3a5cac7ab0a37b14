"""The env's renderer: rgb_array frames, the video overlay, the no-display check, the human
window under a virtual display (the video frame rate is tested in test_env)."""

import os
import shutil
import subprocess
import sys
import textwrap

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import balance_env  # noqa: F401  (registers the env ids)
from balance_env.errors import BalanceEnvKeyError, BalanceEnvRuntimeError, BalanceEnvValueError
from balance_env.render import EnvRenderer

W, H = 160, 120


def _standing(spec, dx=0.0):
    model = spec.make_model()
    data = mujoco.MjData(model)
    data.qpos[:] = spec.stand_qpos
    data.qpos[spec.free_qpos_adr] += dx
    mujoco.mj_forward(model, data)
    return model, data


def _run(code, env=None, timeout=300, cwd=None, prefix=()):
    """Run ``code`` in a fresh interpreter; returns the CompletedProcess."""
    full_env = {**os.environ, "MUJOCO_GL": "egl", **(env or {})}
    full_env = {k: v for k, v in full_env.items() if v is not None}
    return subprocess.run([*prefix, sys.executable, "-c", textwrap.dedent(code)], env=full_env, cwd=cwd,
                          capture_output=True, text=True, timeout=timeout)


def test_rgb_array_frame(spec):
    model, data = _standing(spec)
    with EnvRenderer(spec, "rgb_array", W, H) as r:
        img = r.render(model, data)
        again = r.render(model, data)
    assert img.shape == (H, W, 3) and img.dtype == np.uint8 and img.std() > 1.0
    assert np.array_equal(img, again) and img is not again


def test_overlay_changes_pixels_when_a_push_acts(spec):
    model, data = _standing(spec)
    base = {"time": 1.25, "controller": "cog_jacobian"}
    w, h = 320, 240
    with EnvRenderer(spec, "rgb_array", w, h) as r:
        plain = r.render(model, data)
        text = r.render(model, data, base)
        no_push = r.render(model, data, {**base, "push": None})
        zero_push = r.render(model, data, {**base, "push": (0.0, 0.0, 0.0)})
        push = r.render(model, data, {**base, "push": (0.0, 20.0, 0.0)})
        other_time = r.render(model, data, {**base, "time": 7.5})
    assert (plain != text).any(axis=-1).sum() > 100  # the text
    assert np.array_equal(text, no_push) and np.array_equal(text, zero_push)
    changed = (push != text).any(axis=-1)
    assert changed.sum() > 100  # the arrow (and the "push: 20.0 N" line)
    # the arrow is red: pixels that turned red, well away from the text in the top-left corner
    red = (push[..., 0].astype(int) - push[..., 1] > 80) & changed
    red[: h // 3, : w // 2] = False
    assert red.sum() > 20
    assert (other_time != text).any()


def test_renderer_follows_a_swapped_model(spec):
    """The env builds a new MjModel per episode; the frame must show the one passed in."""
    m1, d1 = _standing(spec)
    m2, d2 = _standing(spec, dx=0.15)
    with EnvRenderer(spec, "rgb_array", W, H, camera=None) as r:
        r.render(m1, d1)
        swapped = r.render(m2, d2)
    with EnvRenderer(spec, "rgb_array", W, H) as fresh:
        expected = fresh.render(m2, d2)
    assert np.array_equal(swapped, expected)


def test_bad_arguments(spec):
    model, data = _standing(spec)
    with pytest.raises(BalanceEnvValueError, match="render mode 'rgb'.*allowed: rgb_array, human"):
        EnvRenderer(spec, "rgb")
    with pytest.raises(BalanceEnvValueError, match="width must be a positive.*-5"):
        EnvRenderer(spec, "rgb_array", width=-5)
    with pytest.raises(TypeError, match="height must be an int.*2.5"):
        EnvRenderer(spec, "rgb_array", height=2.5)
    with pytest.raises(TypeError, match="width must be an int.*True"):
        EnvRenderer(spec, "rgb_array", width=True)
    off = spec.template.vis.global_.offwidth
    with pytest.raises(ValueError, match=f"exceeds the model's offscreen buffer.*width <= {off}"):
        EnvRenderer(spec, "rgb_array", width=off + 1)
    with pytest.raises(BalanceEnvKeyError, match="no camera named 'nope'"):
        EnvRenderer(spec, "rgb_array", camera="nope")
    r = EnvRenderer(spec, "rgb_array", W, H)
    with pytest.raises(BalanceEnvKeyError, match=r"unknown overlay key\(s\) \['force'\]; allowed: time"):
        r.render(model, data, {"force": (1, 0, 0)})
    with pytest.raises(ValueError, match="overlay 'push' must be 3 finite numbers"):
        r.render(model, data, {"push": (np.nan, 0, 0)})
    with pytest.raises(ValueError, match="overlay 'push' must be 3 finite numbers"):
        r.render(model, data, {"push": 20.0})
    with pytest.raises(ValueError, match="overlay 'time' must be a finite number"):
        r.render(model, data, {"time": "1.0"})
    r.close()
    r.close()
    with pytest.raises(BalanceEnvRuntimeError, match="closed"):
        r.render(model, data)


NO_DISPLAY_CODE = """
    import gymnasium as gym
    import balance_env
    from balance_env.errors import BalanceEnvRuntimeError
    from balance_env.render import EnvRenderer, human_display_available
    from balance_env.robot import hoap1
    assert not human_display_available()
    try:
        EnvRenderer(hoap1(), "human")
    except BalanceEnvRuntimeError as exc:
        print("renderer raised:", exc)
    try:
        env = gym.make("balance_env/HOAP1Stand-v0", render_mode="human")
        env.reset(seed=0)
        env.step(env.action_space.sample() * 0)
    except BalanceEnvRuntimeError as exc:
        print("env raised:", exc)
    print("still alive")
"""


@pytest.mark.parametrize("display", [None, ":77"], ids=["unset", "no-server"])
def test_human_mode_without_display_raises(display, tmp_path):
    """No display: a BalanceEnvRuntimeError saying what is needed, not a killed process
    (before: MuJoCo's viewer aborted with "could not initialize GLFW")."""
    if not sys.platform.startswith("linux"):
        pytest.skip("simulates a missing X/Wayland display through environment variables (Linux)")
    p = _run(NO_DISPLAY_CODE, env={"DISPLAY": display, "WAYLAND_DISPLAY": None}, cwd=tmp_path)
    assert p.returncode == 0, p.stdout + p.stderr
    for who in ("renderer", "env"):
        line = next((s for s in p.stdout.splitlines() if s.startswith(f"{who} raised:")), None)
        assert line is not None, p.stdout + p.stderr
        assert "needs a display" in line and "render_mode='rgb_array'" in line and "MUJOCO_GL=egl" in line
    assert "still alive" in p.stdout


HUMAN_EPISODE_CODE = """
    import warnings
    import glfw
    import gymnasium as gym
    import balance_env
    env = gym.make("balance_env/HOAP1Stand-v0", render_mode="human", width=160, height=120)
    for seed in (0, 1):  # a new MjModel per episode
        env.reset(seed=seed)
        for _ in range(20):
            env.step(env.action_space.sample() * 0)
    glfw.set_window_should_close(glfw.get_current_context(), True)  # the user closes the window
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env.step(env.action_space.sample() * 0)
        env.step(env.action_space.sample() * 0)
    print("window-closed warnings:", sum("window was closed" in str(w.message) for w in caught))
    env.close()
    print("closed")
"""


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run is not installed (apt-get install xvfb)")
def test_human_episode_under_xvfb_exits_cleanly(tmp_path):
    """Before: MuJoCo's passive viewer thread segfaulted at interpreter exit (rc 139).  A
    window the user closes stops the drawing with one warning, not a crash."""
    p = _run(HUMAN_EPISODE_CODE, env={"MUJOCO_GL": None}, cwd=tmp_path, prefix=("xvfb-run", "-a"))
    assert p.returncode == 0, (p.returncode, p.stdout, p.stderr)
    assert "window-closed warnings: 1" in p.stdout and p.stdout.rstrip().endswith("closed")



def test_rendering_does_not_change_the_trajectory():
    """Frames only read the state: an episode rendered every step (pushes acting, so the
    arrow is drawn) is bit-identical to the same episode unrendered."""
    def episode(render_mode):
        env = gym.make("balance_env/HOAP1Stand-v0", pushes={"interval": (0.1, 0.2)}, render_mode=render_mode,
                       width=64, height=48)
        obs, info = env.reset(seed=3)
        out, frames = [obs], []
        for _ in range(40):
            obs, reward, _, _, info = env.step(np.full(env.action_space.shape, 0.3, np.float32))
            out.append(np.append(obs, reward))
            if render_mode:
                frames.append(env.render())
        env.close()
        return out, frames, len(info["pushes"])

    plain, _, pushes = episode(None)
    drawn, frames, _ = episode("rgb_array")
    assert pushes >= 1
    assert len(frames) == 40 and all(f.shape == (48, 64, 3) for f in frames)
    assert all(np.array_equal(a, b) for a, b in zip(plain, drawn, strict=True))
