"""The balancer's COG stages and output stages (balance_env.estimates): the recipe a
BalancerConfig gives, their fixed order, the array contract, and each stage's arithmetic.
(That every named controller is bit-identical to before: tests/test_golden.py.)"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from balance_env.balancer import BalancerConfig, build_stages
from balance_env.constants import G
from balance_env.controllers import CONTROLLERS, make_controller
from balance_env.estimates import (
    RelativeHeight,
    ServoDamping,
    SoleFrame,
    TrackingFilter,
    ZMPObserver,
    _in_pattern_sole_frame,
    needs_copy,
)
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.sim import Push, Simulation


@pytest.fixture(scope="module")
def spec():
    return hoap1()


RECIPES = {  # controller -> (its COG stages, its output stages), in order
    "cog_jacobian": ((SoleFrame,), ()),
    "legs_only": ((SoleFrame,), ()),
    "ankles_only": ((SoleFrame,), ()),
    "cog_jacobian_world": ((), ()),
    "cog_jacobian_clamped": ((SoleFrame,), ()),
    "cog_jacobian_guarded": ((SoleFrame,), ()),
    "cog_jacobian_zrel": ((SoleFrame, RelativeHeight), ()),
    "cog_jacobian_soft": ((SoleFrame,), ()),
    "cog_jacobian_zmp": ((ZMPObserver, SoleFrame, RelativeHeight), ()),
    "cog_jacobian_filtered": ((SoleFrame, TrackingFilter), ()),
    "cog_jacobian_robust": ((ZMPObserver, SoleFrame, RelativeHeight, TrackingFilter), ()),
    "cog_jacobian_compliant": ((ZMPObserver, SoleFrame, RelativeHeight, TrackingFilter), ()),
    "cog_jacobian_damped": ((ZMPObserver, SoleFrame, RelativeHeight, TrackingFilter), (ServoDamping,)),
}


def test_every_named_balancer_has_its_recipe():
    assert set(RECIPES) == {n for n, c in CONTROLLERS.items() if c is not None}


@pytest.mark.parametrize("name", sorted(RECIPES))
def test_the_config_is_the_recipe_of_the_stages_in_their_fixed_order(spec, name):
    b = make_controller(name, spec)
    cog, out = RECIPES[name]
    assert tuple(type(s) for s in b.stages) == cog
    assert tuple(type(s) for s in b.output_stages) == out
    for kind in (ZMPObserver, SoleFrame, RelativeHeight, TrackingFilter, ServoDamping):
        assert isinstance(b.stage(kind), kind) if kind in (*cog, *out) else b.stage(kind) is None


def test_the_stages_parameters_come_from_the_config(spec):
    b = make_controller("cog_jacobian_damped", spec)
    cfg = CONTROLLERS["cog_jacobian_damped"]
    obs, track, damp = b.stage(ZMPObserver), b.stage(TrackingFilter), b.stage(ServoDamping)
    assert obs.filter.tau == cfg.zmp_correction and obs.limit == cfg.zmp_correction_limit
    assert obs.min_force == 0.5 * spec.total_mass * G
    assert track.tau == cfg.tracking_filter and track.tolerance == cfg.tracking_tolerance
    assert damp.c == cfg.servo_damping
    # the guard looks between the sensing stages and the tracking filter
    assert [s.after_guard for s in b.stages] == [False, False, False, True]


def test_configs_stay_hashable_and_comparable():
    assert len({hash(c) for c in CONTROLLERS.values()}) == len(CONTROLLERS)
    assert dataclasses.replace(CONTROLLERS["cog_jacobian"]) == CONTROLLERS["cog_jacobian"]
    assert BalancerConfig() == CONTROLLERS["cog_jacobian"]


def test_build_stages_alone(spec):
    cfg = BalancerConfig(com_frame="world", vertical="relative", tracking_filter=0.1)
    stages, outputs = build_stages(cfg, spec, kinematics=lambda now: np.zeros(3))
    assert [type(s) for s in stages] == [RelativeHeight, TrackingFilter] and outputs == ()


def test_needs_copy_only_where_a_stage_writes_before_a_new_array():
    assert not needs_copy(())
    assert not needs_copy((SoleFrame(),))
    assert not needs_copy((SoleFrame(), RelativeHeight()))
    assert needs_copy((RelativeHeight(),))
    assert needs_copy((ZMPObserver(1.0, min_force=1.0), SoleFrame()))


@pytest.mark.parametrize("name", sorted(RECIPES))
def test_the_measurement_is_never_written(spec, name):
    """Through reset, ordinary and pushed ticks, the stages leave the measurement's arrays alone."""
    pattern = named_pattern(spec, "walk")
    sim = Simulation(spec)
    sim.schedule_push(Push(0.02, (1.5, 0.8, 0.0), 0.03))
    ctrl = make_controller(name, spec)
    meas = sim.measure()
    before = [a.copy() for a in meas[1:]]
    ctrl.reset(meas, pattern.sample(0))
    for i in range(80):
        theta, _ = ctrl.step(meas, pattern.sample(i), pattern.sample(i + 1))
        assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(meas[1:], before)), i
        sim.step(theta)
        meas = sim.measure()
        before = [a.copy() for a in meas[1:]]


def test_sole_frame_is_the_per_sole_kernel_bit_for_bit(spec):
    """Walking, pushed, both support feet: the stage's kernel on both soles' arrays gives
    exactly the per-sole kernel's COG."""
    pattern = named_pattern(spec, "walk")
    sim = Simulation(spec)
    sim.schedule_push(Push(0.01, (1.0, -0.7, 0.0), 0.05))
    feet = set()
    for i in range(0, 1500, 7):
        for _ in range(7):
            sim.step(pattern.sample(sim.tick + 1).theta)
        meas, now = sim.measure(), pattern.sample(sim.tick)
        k = 0 if now.support_foot == "right" else 1
        feet.add(k)
        want = _in_pattern_sole_frame(meas.com, meas.sole_pos[k], meas.sole_rot[k], now.feet.pos[k],
                                      now.feet.rot[k])
        assert np.array_equal(SoleFrame().step(meas.com, meas, now, None), want), i
    assert feet == {0, 1}


def test_sole_frame_and_relative_height_by_hand(spec):
    pattern = named_pattern(spec, "stand")
    sim = Simulation(spec)
    meas, now = sim.measure(), pattern.sample(0)
    k = 0 if now.support_foot == "right" else 1
    want = _in_pattern_sole_frame(meas.com, meas.sole_pos[k], meas.sole_rot[k], now.feet.pos[k], now.feet.rot[k])
    got = SoleFrame().step(meas.com, meas, now, None)
    assert np.array_equal(got, want) and got is not meas.com
    h = RelativeHeight()
    com = h.reset(want.copy(), meas, now)
    assert h.bias == float(want[2] - now.com[2]) and com[2] == want[2] - h.bias
    start = h.unbiased(meas.com)
    assert start[2] == meas.com[2] - h.bias and start is not meas.com


def test_tracking_filter_low_passes_and_forgets_its_kinematics_on_hold():
    kin = np.array([0.0, 0.0, 0.2])
    calls = []

    def kinematics(now):
        calls.append(now)
        return kin.copy()

    f = TrackingFilter(0.01, kinematics=kinematics)  # Δt/τ = 0.1
    f.reset(None, None, None)
    x = f.step(kin + [0.01, 0.0, 0.0], None, "now", None)
    assert np.allclose(x, kin + [0.01, 0.0, 0.0]) and calls == ["now"]  # the first deviation as it is
    x = f.step(kin, None, "now", None)
    assert np.allclose(x, kin + [0.009, 0.0, 0.0]) and calls == ["now"]
    f.solved(kin, np.array([0.001, 0.0, 0.0]))
    assert np.allclose(f.kin, kin + [0.001, 0.0, 0.0])
    f.hold()
    assert f.kin is None
    f.step(kin, None, "later", None)
    assert calls == ["now", "later"]


def test_servo_damping_stage_is_the_kernel():
    lo, hi = np.full(3, -1.0), np.full(3, 1.0)
    d = ServoDamping(0.01, lo, hi)
    theta, prev = np.array([0.1, 0.2, 0.3]), np.array([0.099, 0.2, 0.3])

    class M:
        dtheta = np.array([1.0, 2.0, 0.0])

    np.testing.assert_allclose(d.targets(theta, prev, M), [0.1, 0.2 - 0.02, 0.3], atol=1e-15)
