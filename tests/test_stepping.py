"""The stepping layer (balance_env.stepping, issue 21 item 1): capture steps standing, in
simulation with fixed seeds; the layer's identity where it does not step; the landing
spot inside the reach region; the zero step offset; the corner clamp it relies on."""

from __future__ import annotations

import numpy as np
import pytest

from balance_env.benchmark.suites import SUITE_WORLD
from balance_env.capturability import HOAP1_STATUE_LEVELS
from balance_env.controllers import STEPPING_CONTROLLERS, controller_names, make_controller
from balance_env.episode import assemble
from balance_env.errors import BalanceEnvValueError
from balance_env.patterns import named_pattern
from balance_env.pushes import make_push
from balance_env.robot import hoap1
from balance_env.stepping import StepConfig, Stepper, reach_regions
from balance_env.support import (
    clamp_to_polygon,
    clamp_to_polygon_v0,
    convex_hull,
    edge_margin,
    shrink_polygon,
    sole_corners,
)

#: The speed-limited realistic world of the stepping suites.
WORLD = {**SUITE_WORLD, "joint_speed_limit": 5.0}


@pytest.fixture(scope="module")
def spec():
    return hoap1()


def _episode(spec, name_or_ctrl, pattern="stand", deg=0.0, impulse=None, start=1.5, duration=4.0, seed=0,
             on_tick=None, **kw):
    pat = named_pattern(spec, pattern)
    pushes = []
    if impulse is not None:
        pushes = [make_push(spec, pat, start, impulse, float(np.deg2rad(deg)), "Ns", 0.05)[0]]
    ctrl = make_controller(name_or_ctrl, spec) if isinstance(name_or_ctrl, str) else name_or_ctrl
    ep = assemble(spec, pat, ctrl, WORLD, sensor_rng=np.random.default_rng(seed), scripted=pushes)
    ep.rollout.reset()
    return ctrl, ep.rollout.run(duration, on_tick=on_tick, **kw)


# ---------------------------------------------------------------------------- physics
@pytest.mark.slow
def test_a_capture_step_survives_a_push_that_topples_open_loop_and_the_pure_method(spec):
    """Forward, 1.3× the statue's critical push (3.19 N·s, beyond the LIPM's no-step bound
    of 1.95 and the statue's 2.45), 50 ms at t = 1.5 s, speed limit on, estimated sensing."""
    impulse = 1.3 * HOAP1_STATUE_LEVELS[0.0]
    for name in ("open_loop", "cog_jacobian", "cog_jacobian_damped"):
        _, r = _episode(spec, name, impulse=impulse)
        assert r.fell, f"{name} survived {impulse:.2f} N·s: the push does not need a step"
    ctrl, r = _episode(spec, "cog_jacobian_damped_step", impulse=impulse)
    assert not r.fell
    assert ctrl.state.steps >= 1
    # it came back to standing where its feet landed
    assert ctrl.state.phase == "stand"


@pytest.mark.slow
def test_backward_capture_step(spec):
    impulse = 1.2 * HOAP1_STATUE_LEVELS[180.0]
    _, r = _episode(spec, "cog_jacobian", deg=180.0, impulse=impulse)
    assert r.fell
    ctrl, r = _episode(spec, "cog_jacobian_damped_step", deg=180.0, impulse=impulse)
    assert not r.fell and ctrl.state.steps >= 1


@pytest.mark.slow
def test_no_step_where_no_step_can_help(spec):
    """Sideways from standing the LIPM says a step cannot help (docs/capturability.md): the
    stepper stands, as its base does."""
    ctrl, _ = _episode(spec, "cog_jacobian_damped_step", deg=90.0, impulse=1.1 * HOAP1_STATUE_LEVELS[90.0],
                       duration=2.5)
    assert ctrl.state.steps == 0


@pytest.mark.parametrize("pattern,duration", [("stand", 3.0), ("walk", 2.5)])
def test_without_a_step_it_is_its_base_bit_for_bit(spec, pattern, duration):
    """A small push standing (inside the feet), and a walk (the layer never steps there yet):
    every servo target equals the base controller's."""
    targets = {}
    for name in ("cog_jacobian_damped", "cog_jacobian_damped_step"):
        seen = []
        ctrl, r = _episode(spec, name, pattern, deg=30.0, impulse=0.8, duration=duration,
                           on_tick=lambda ro, m, th, seen=seen: seen.append(np.array(th)))
        targets[name] = np.array(seen)
    assert ctrl.state.steps == 0
    assert targets["cog_jacobian_damped"].shape == targets["cog_jacobian_damped_step"].shape
    assert np.array_equal(targets["cog_jacobian_damped"], targets["cog_jacobian_damped_step"])


@pytest.mark.slow
def test_zero_step_offset_is_the_analytic_stepper_bit_for_bit(spec):
    impulse = 1.2 * HOAP1_STATUE_LEVELS[0.0]
    runs = []
    for kw in ({}, {"step_offset": np.zeros(2)}):
        seen = []
        ctrl, r = _episode(spec, "cog_jacobian_damped_step", impulse=impulse, duration=2.5,
                           on_tick=lambda ro, m, th, seen=seen: seen.append(np.array(th)), **kw)
        runs.append((np.array(seen), ctrl.state.steps, r.fell))
    assert runs[0][1] >= 1
    assert runs[0][1:] == runs[1][1:]
    assert np.array_equal(runs[0][0], runs[1][0])


# ---------------------------------------------------------------------------- planning
def _stepper(spec, **cfg):
    st = Stepper(make_controller("open_loop", spec), spec, StepConfig(**cfg))
    s0 = named_pattern(spec, "stand").sample(0)
    st._omega = float(np.sqrt(9.81 / (s0.com[2] - s0.zmp[2])))
    st._feet_pos, st._feet_rot = np.array(s0.feet.pos), np.array(s0.feet.rot)
    return st


def test_the_landing_spot_is_always_inside_the_reach_region(spec):
    """Any capture point, any stance, any step offset: the landing spot relative to the
    stance sole lies in :func:`step_limits`' reach region shrunk by the margin, no nearer
    the stance sole than the no-crossing limit plus the clearance."""
    st = _stepper(spec)
    limits = reach_regions(spec)
    rng = np.random.default_rng(3)
    cfg = st.config
    for _ in range(400):
        st._xi = rng.uniform(-0.4, 0.4, 2)
        offset = rng.uniform(-0.2, 0.2, 2) if rng.random() < 0.5 else None
        for stance, side in enumerate(("right", "left")):
            spot, _ = st._plan(stance, offset, float(rng.uniform(0.0, cfg.swing_time)))
            local = spot - st._feet_pos[stance, :2]
            region = limits[side].region()
            assert edge_margin(region, local) >= cfg.reach_margin - 1e-9
            sign = 1.0 if side == "right" else -1.0
            spacing = limits[side].nominal[1] * sign
            assert sign * local[1] >= spacing - limits[side].inward_limit + cfg.foot_clearance - 1e-9
            # the soles do not overlap
            other = sole_corners(np.array([*spot, 0.0]), np.eye(3), st._half[1 - stance])
            stance_sole = convex_hull(sole_corners(st._feet_pos[stance], st._feet_rot[stance], st._half[stance]))
            assert all(edge_margin(stance_sole, c) < 0 for c in other)


def test_a_forward_capture_point_steps_forward_with_the_better_foot(spec):
    st = _stepper(spec)
    st._xi = np.array([0.055, 0.0])  # just beyond the toes (0.0475)
    stance, spot = st._choose(None)
    assert spot[0] > 0.05  # ahead of the stance sole's toe
    st._xi = np.array([0.0, 0.3])  # far out sideways: no step holds it
    assert st._choose(None) is None


def test_bad_step_config(spec):
    with pytest.raises(BalanceEnvValueError, match="swing_time"):
        StepConfig(swing_time=0.0).check()
    with pytest.raises(BalanceEnvValueError, match="settle_reference.*'hold'"):
        StepConfig(settle_reference="nope").check()
    with pytest.raises(BalanceEnvValueError, match="max_steps"):
        StepConfig(max_steps=-1).check()
    with pytest.raises(BalanceEnvValueError, match="bad stepping option.*swing_time"):
        make_controller("cog_jacobian_step", spec, swing_tme=0.2)


def test_stepping_controllers_are_listed(spec):
    for name in STEPPING_CONTROLLERS:
        assert name in controller_names()
        assert isinstance(make_controller(name, spec), Stepper)
    assert make_controller("open_loop_step", spec).kinematic
    assert not make_controller("cog_jacobian_step", spec).kinematic


# ---------------------------------------------------------------------------- the clamp
def test_clamp_beyond_a_corner_with_a_margin():
    sole = convex_hull(np.array([[0.0475, -0.0065], [-0.0475, -0.0065], [-0.0475, -0.0715], [0.0475, -0.0715]]))
    p = np.array([0.068, 0.009])  # beyond the front-inner corner
    assert np.allclose(clamp_to_polygon(sole, p, 0.01), [0.0375, -0.0165])
    assert np.allclose(clamp_to_polygon(sole, p, 0.0), [0.0475, -0.0065])
    # beyond an edge, inside, and the old clamp's corner defect (kept for the clamped phase 1)
    assert np.allclose(clamp_to_polygon(sole, [0.068, -0.03], 0.01), [0.0375, -0.03])
    assert np.allclose(clamp_to_polygon(sole, [0.0, -0.03], 0.01), [0.0, -0.03])
    assert np.allclose(clamp_to_polygon_v0(sole, p, 0.01), p)
    assert np.allclose(clamp_to_polygon_v0(sole, [0.068, -0.03], 0.01), [0.0375, -0.03])


def test_shrink_polygon_against_a_rectangle_and_collinear_vertices():
    square = convex_hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.0]]))
    small = shrink_polygon(square, 0.1)
    assert np.allclose(np.sort(small, axis=0), np.sort(np.array([[0.1, 0.1], [0.9, 0.1], [0.9, 0.9], [0.1, 0.9]]),
                                                       axis=0))
    assert len(shrink_polygon(square, 0.6)) == 0
    rng = np.random.default_rng(0)
    for _ in range(200):
        q = rng.uniform(-1, 2, 2)
        c = clamp_to_polygon(square, q, 0.1)
        assert edge_margin(square, c) >= 0.1 - 1e-9
        if edge_margin(square, q) >= 0.1:
            assert np.array_equal(c, q)


# ---------------------------------------------------------------------------- the suites
def test_stand_step_push_suite(spec):
    from balance_env.benchmark.suites import STATUE_LEVELS, STEP_STAND_LEVELS, Scenario, make_suite, scenario_hash

    scs = make_suite("stand-step-push", 16, 0)
    assert len(scs) == 16 * len(STEP_STAND_LEVELS)
    assert scenario_hash(scs) == scenario_hash(make_suite("stand-step-push", 16, 0))
    assert scenario_hash(scs) != scenario_hash(make_suite("stand-step-push", 16, 1))
    for sc in scs:
        assert Scenario.from_dict(sc.as_dict()) == sc
        (push,) = sc.pushes
        k = sc.index % 16 % 8
        assert push["direction"] == pytest.approx(2 * np.pi * k / 8)
        assert push["magnitude"] == pytest.approx(sc.level * STATUE_LEVELS[k])
        assert 0.05 <= push["duration"] <= 0.1 and 1.0 <= push["start"] <= 2.0
        assert sc.world["joint_speed_limit"] == 5.0 and sc.world["sensing"]["mode"] == "estimated"
        model_error = (sc.index % 16) >= 8
        trunk_shift = np.hypot(*np.array(sc.world["com_offsets"])[spec.trunk_body_id, :2]) if model_error else 0.0
        assert (trunk_shift > 0.02) == model_error
    assert STATUE_LEVELS == {k: HOAP1_STATUE_LEVELS[45.0 * k] for k in range(8)}


def test_stand_step_repeated_suite():
    from balance_env.benchmark.suites import make_suite

    for sc in make_suite("stand-step-repeated", 10, 0):
        assert 2 <= len(sc.pushes) <= 4
        starts = [p["start"] for p in sc.pushes]
        gaps = np.diff(starts) - np.array([p["duration"] for p in sc.pushes[:-1]])
        assert np.all(gaps >= 0.5 - 1e-3) and np.all(gaps <= 1.5 + 1e-3)
        assert sc.duration == pytest.approx(starts[-1] + sc.pushes[-1]["duration"] + 2.5, abs=1e-3)
        levels = {round(2 * np.pi * k / 8, 9): HOAP1_STATUE_LEVELS[45.0 * k] for k in range(8)}
        for p in sc.pushes:
            factor = p["magnitude"] / levels[round(p["direction"], 9)]
            assert 1.0 <= factor <= 1.5


def test_stepping_suites_run_their_four_controllers():
    from balance_env.benchmark.cli import default_controllers

    for suite in ("stand-step-push", "stand-step-repeated"):
        assert default_controllers(suite) == ["open_loop", "cog_jacobian", "cog_jacobian_damped",
                                              "cog_jacobian_damped_step"]
