"""Issue 11 §1: one closed loop.  The environment (zero action) and a :class:`Rollout`
driven by hand give bit-identical trajectories for the same controller, pattern and
pushes; physics blow-ups are flags, not crashes; the fall check sits after the last
tick of each period."""

import numpy as np
import pytest

from balance_env.controllers import Controller, OpenLoop, make_controller
from balance_env.env import BalanceEnv
from balance_env.patterns import named_pattern
from balance_env.rollout import Rollout
from balance_env.sim import Push, Simulation

PUSH = {"start": 0.3, "impulse": [0.7, -0.3, 0.0], "duration": 0.05}
CASES = [  # (pattern, controller, env action mode, control steps of 10 ms)
    ("stand", "cog_jacobian", "residual", 120),
    ("stand", "open_loop", "joint_residual", 120),
    ("walk", "cog_jacobian", "gains", 150),
    ("walk", "open_loop", "joint_residual", 150),
]


def _env_qpos(pattern, mode, steps):
    env = BalanceEnv(pattern=pattern, action_mode=mode, pushes=None)
    env.reset(seed=0, options={"pushes": [PUSH]})
    zero = np.zeros(env.action_space.shape, np.float32)
    out = []
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(zero)
        out.append(env.unwrapped.data.qpos.copy())
        assert not (term or trunc)
    return np.array(out)


def _hand_rollout(spec, pattern_name, controller):
    sim = Simulation(spec)
    ro = Rollout(sim, make_controller(controller, spec), named_pattern(spec, pattern_name))
    ro.schedule(Push(PUSH["start"], tuple(PUSH["impulse"]), PUSH["duration"]))
    ro.reset()
    return ro


@pytest.mark.parametrize("pattern, controller, mode, steps", CASES)
def test_env_and_hand_driven_rollout_are_bit_identical(spec, pattern, controller, mode, steps):
    env_q = _env_qpos(pattern, mode, steps)
    ro = _hand_rollout(spec, pattern, controller)
    by_advance = []
    for _ in range(steps):
        status = ro.advance(10)
        assert not status.fell and not status.unstable
        by_advance.append(ro.sim.data.qpos.copy())
    ro = _hand_rollout(spec, pattern, controller)
    by_run = []
    result = ro.run(steps * 0.01, on_check=lambda r, st: by_run.append(r.sim.data.qpos.copy()))
    assert not result.fell and result.time == pytest.approx(steps * 0.01)
    assert np.array_equal(env_q, np.array(by_advance))
    assert np.array_equal(env_q, np.array(by_run))
    assert np.max(np.abs(env_q[:, 1] - env_q[0, 1])) > 1e-4  # the push did move the robot


def test_both_controllers_satisfy_the_protocol(spec):
    assert isinstance(make_controller("cog_jacobian", spec), Controller)
    assert isinstance(make_controller("open_loop", spec), Controller)


def test_open_loop_theta_offset_is_clipped_to_the_limits(spec):
    pattern = named_pattern(spec, "stand")
    ctrl = OpenLoop(spec)
    s = pattern.sample(0)
    theta, rec = ctrl.step(None, s, s, theta_offset=np.full(spec.n_joints, 100.0))
    assert rec is None and np.array_equal(theta, spec.upper)
    theta, _ = ctrl.step(None, s, s)
    assert np.array_equal(theta, s.theta)


def test_a_blow_up_is_a_flag_not_a_crash(spec):
    pattern = named_pattern(spec, "stand")
    ro = Rollout(Simulation(spec), make_controller("open_loop", spec), pattern)
    ro.schedule(Push(0.0, (1e7, 0.0, 0.0), 0.001))
    ro.reset()
    status = ro.advance(50)
    assert status.unstable and status.fell and status.meas is None
    ro = Rollout(Simulation(spec), make_controller("open_loop", spec), pattern)
    ro.schedule(Push(0.0, (1e7, 0.0, 0.0), 0.001))
    ro.reset()
    result = ro.run(0.5)
    assert result.unstable and result.fell and result.time_of_fall is not None


def test_fall_checks_after_each_period_and_after_fall_keeps_running(spec):
    pattern = named_pattern(spec, "stand")
    ro = Rollout(Simulation(spec), make_controller("open_loop", spec), pattern)
    ro.schedule(Push(0.2, (4.0, 0.0, 0.0), 0.05))  # far beyond what open loop survives
    ro.reset()
    checks, ticks = [], []
    result = ro.run(3.0, on_check=lambda r, st: checks.append((r.sim.tick, st.fell)),
                    on_tick=lambda r, m, th: ticks.append(r.sim.tick), after_fall=0.2)
    assert result.fell and not result.unstable
    assert all(t % 10 == 0 for t, _ in checks) and checks[-1][1] and not any(f for _, f in checks[:-1])
    assert result.time_of_fall == pytest.approx(checks[-1][0] * 0.001)
    assert result.time > result.time_of_fall + 0.2 - 1e-9 and len(ticks) == ro.sim.tick
    assert result.time < 3.0
