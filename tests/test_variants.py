"""The issue-12 variants of the pure method (docs/diagnosis.md): each removes one measured
failure of ``cog_jacobian``, which keeps failing there (so each test would fail without
its fix), and the pure method's own configuration is unchanged."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from balance_env.balancer import Balancer, BalancerConfig
from balance_env.controllers import CONTROLLERS, make_controller
from balance_env.errors import BalanceEnvValueError
from balance_env.patterns import named_pattern
from balance_env.phase1 import PendulumGains
from balance_env.robot import hoap1
from balance_env.rollout import Rollout
from balance_env.sensing import make_sensor
from balance_env.sensors import sole_forces
from balance_env.sim import Simulation


@pytest.fixture(scope="module")
def spec():
    return hoap1()


def _world(spec, *, trunk_mass=1.0, servo_kp=None, com_offset=(0.0, 0.0, 0.0)):
    m = spec.make_model()
    b = spec.trunk_body_id
    m.body_mass[b] *= trunk_mass
    m.body_inertia[b] *= trunk_mass
    m.body_ipos[b] += com_offset
    if servo_kp is not None:
        ratio = servo_kp / m.actuator_gainprm[:, 0]
        m.actuator_gainprm[:, 0] = servo_kp
        m.actuator_biasprm[:, 1] = -servo_kp
        m.actuator_biasprm[:, 2] *= ratio
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return m


def _stand(spec, model, name, seconds, sensing=None):
    """Run standing; returns (fell, true COG error to the pattern (n, 2) m, ZMP x error (n,) m)
    sampled every 10 ms after the first second."""
    pat = named_pattern(spec, "stand")
    ro = Rollout(Simulation(spec, model), make_controller(name, spec), pat, sense=make_sensor(spec, sensing))
    com, zmp = [], []

    def on_check(r, st):
        if r.sim.tick >= 1000:
            true = r.sim.measure()
            com.append((true.com - pat.com[0])[:2])
            zmp.append(true.zmp[0] - pat.zmp[0, 0])

    ro.reset()
    res = ro.run(seconds, on_check=on_check)
    return res.fell, np.array(com), np.array(zmp)


def test_pure_method_configuration_is_unchanged(spec):
    b = Balancer(spec, CONTROLLERS["cog_jacobian"])
    assert b.nominal_gains == PendulumGains.critically_damped(b._stand_com_height())
    cfg = BalancerConfig()
    assert (cfg.gain_ratio, cfg.damping_scale, cfg.vertical, cfg.zmp_correction, cfg.tracking_filter) == (
        2.0, 1.0, "absolute", 0.0, 0.0)
    soft = Balancer(spec, CONTROLLERS["cog_jacobian_soft"]).nominal_gains
    assert soft.kp == b.nominal_gains.kp
    np.testing.assert_allclose(soft.kd, np.asarray(b.nominal_gains.kd) * (0.5, 0.5, 1.0))


def test_lighter_trunk_pure_falls_relative_height_stands(spec):
    """Trunk ×0.8: the true COG sits 9.2 mm below the model's; the pure method drives it
    up to the pattern's height and falls (at 1.87 s); with the height fed back relative to
    the reset offset the robot stands with the COG over the pattern's."""
    model = _world(spec, trunk_mass=0.8)
    fell, _, _ = _stand(spec, model, "cog_jacobian", 2.5)
    assert fell
    fell, com, _ = _stand(spec, model, "cog_jacobian_zrel", 2.5)
    assert not fell
    assert np.abs(com).max() < 1e-4


def test_soft_servos_half_damping_stops_the_rocking(spec):
    """Servos kp 500: the pure method rocks heel to toe at 3 Hz (ZMP x RMS > 30 mm); with half
    the horizontal derivative gain the ZMP stays within a few mm of the pattern's."""
    model = _world(spec, servo_kp=500.0)
    fell, _, zmp = _stand(spec, model, "cog_jacobian", 3.0)
    assert not fell and np.sqrt(np.mean(zmp ** 2)) > 0.03
    fell, com, zmp = _stand(spec, model, "cog_jacobian_soft", 3.0)
    assert not fell and np.sqrt(np.mean(zmp ** 2)) < 0.005
    assert np.abs(com).max() < 1e-3


def test_zmp_observer_recovers_what_the_estimate_cannot_see(spec):
    """Trunk COM 20 mm forward, estimated sensing: the pure method puts the *estimated* COG on
    the pattern, the true one stays 9 mm off; the ZMP observer (τ = 1 s) brings the true COG
    back over the pattern's ZMP."""
    model = _world(spec, com_offset=(0.02, 0.0, 0.0))
    fell, com, _ = _stand(spec, model, "cog_jacobian", 3.0, "estimated")
    assert not fell and 0.008 < abs(com[-1, 0]) < 0.010
    fell, com, _ = _stand(spec, model, "cog_jacobian_zmp", 6.0, "estimated")
    assert not fell and np.abs(com[-1]).max() < 5e-4


def _walk_tilt(spec, model, name, seconds):
    """Walk the default pattern; returns (fell, the controller, the stance soles' tilt
    against the floor (deg) on every tick after the first second, one entry per loaded sole)."""
    pat = named_pattern(spec, "walk")
    ctrl = make_controller(name, spec)
    ro = Rollout(Simulation(spec, model), ctrl, pat)
    tilt = []

    def on_tick(r, meas, theta):
        if r.sim.tick >= 1000:
            for k, f in enumerate(sole_forces(spec, r.sim.data)):
                if f.sum() > 20.0:  # a sole carrying a third of the weight or more
                    tilt.append(np.degrees(np.arccos(min(1.0, meas.sole_rot[k][2, 2]))))

    ro.reset()
    res = ro.run(seconds, on_tick=on_tick)
    return res.fell, ctrl, np.array(tilt)


def test_soft_servo_walk_tracking_filter_keeps_the_stance_sole_flat(spec):
    """Servos kp 600 (walk-soft-servo's range), the default walk's first 3 s: the pure
    method's PD on the sensed COG pumps the compliant servos' own mode and the stance sole
    rides an edge (measured: mean tilt 1.18°, peak 6.7°); with phase 1 fed the kinematic
    COG of ʳᵉᶠθ plus the low-passed deviation of the sensed COG (τ = 0.5 s) it lies flat
    (0.06°, peak 0.37°), and the carried kinematic COG is that of ʳᵉᶠθ."""
    model = _world(spec, servo_kp=600.0)
    fell, _, tilt = _walk_tilt(spec, model, "cog_jacobian", 3.0)
    assert not fell and tilt.mean() > 0.5 and tilt.max() > 3.0, (tilt.mean(), tilt.max())
    fell, ctrl, tilt = _walk_tilt(spec, model, "cog_jacobian_filtered", 3.0)
    assert not fell and tilt.mean() < 0.2 and tilt.max() < 1.0, (tilt.mean(), tilt.max())
    # the last tick's nxt is the pattern's sample 3000: ctrl._kin is the COG of ʳᵉᶠθ there
    nxt = named_pattern(spec, "walk").sample(3000)
    exact = ctrl.phase2.constraint_system(ctrl.theta_ref, np.zeros(3), nxt.support_foot, nxt.feet)[2]
    np.testing.assert_allclose(ctrl._kin, exact, atol=1e-6)


@pytest.mark.parametrize("field,value,match", [
    ("vertical", "up", "vertical.*'absolute' or 'relative'.*'up'"),
    ("gain_ratio", 1.0, "gain_ratio.*> 1"),
    ("damping_scale", 0.0, "damping_scale.*> 0"),
    ("zmp_correction", -1.0, "zmp_correction.*>= 0"),
    ("tracking_filter", -0.5, "tracking_filter.*>= 0"),
])
def test_variant_options_are_checked(spec, field, value, match):
    with pytest.raises(BalanceEnvValueError, match=match):
        make_controller("cog_jacobian", spec, **{field: value})


def test_tracking_tolerance_is_checked(spec):
    with pytest.raises(BalanceEnvValueError, match="tracking_tolerance.*>= 0"):
        make_controller("cog_jacobian_filtered", spec, tracking_tolerance=-0.001)
    with pytest.raises(BalanceEnvValueError, match="tracking_tolerance=0.002 needs the tracking filter"):
        make_controller("cog_jacobian", spec, tracking_tolerance=0.002)


def test_tracking_tolerance_gate_by_hand():
    """Nothing within δ, all beyond 2δ, ``(|d|/δ − 1) d`` between (δ = 2 mm)."""
    from balance_env.balancer import _gate

    d = np.array([0.0015, -0.002, 0.003, -0.0035, 0.004, -0.01])
    np.testing.assert_array_equal(_gate(d, 0.002), [0.0, 0.0, 0.5 * 0.003, -0.75 * 0.0035, 0.004, -0.01])


def test_compliant_is_robust_plus_the_tolerance_and_the_observer_limit(spec):
    import dataclasses

    assert CONTROLLERS["cog_jacobian_compliant"] == dataclasses.replace(
        CONTROLLERS["cog_jacobian_robust"], tracking_tolerance=0.002, zmp_correction_limit=0.02)


def test_zmp_correction_limit_is_checked(spec):
    with pytest.raises(BalanceEnvValueError, match="zmp_correction_limit.*>= 0"):
        make_controller("cog_jacobian_zmp", spec, zmp_correction_limit=-0.01)
    with pytest.raises(BalanceEnvValueError, match="zmp_correction_limit=0.02 needs the ZMP observer"):
        make_controller("cog_jacobian", spec, zmp_correction_limit=0.02)


@pytest.mark.slow
@pytest.mark.parametrize("suite,seed,index,falls", [
    # development draws (issue 23's split): soft servos, kp × 0.22: robust falls, open loop walks
    ("walk-soft-servo", 3, 3, {"open_loop": False, "cog_jacobian_robust": True}),
    # model error and a push: the pure method falls, as open loop does
    ("walk-model-push", 1, 2, {"open_loop": True, "cog_jacobian": True}),
    # a floor tilting to 12°: robust's observer reads it as a ~45 mm COG error and falls
    ("stand-slope", 1, 30, {"open_loop": False, "cog_jacobian_robust": True}),
])
def test_compliant_walks_where_others_fall(suite, seed, index, falls):
    """The benchmark's own episodes (estimated sensing, the scenario's world): the
    tolerance removes robust's soft-servo loss and keeps its push recovery; the observer's
    limit removes its loss on a tilting floor."""
    from balance_env.benchmark.cli import default_episodes
    from balance_env.benchmark.runner import run_episode
    from balance_env.benchmark.suites import make_suite

    sc = make_suite(suite, default_episodes(suite), seed)[index]
    for name, fell in falls.items():
        assert run_episode(name, sc)["fallen"] is fell, name
    res = run_episode("cog_jacobian_compliant", sc)
    assert not res["fallen"] and not res["sim_unstable"], res


def test_servo_damping_is_checked(spec):
    with pytest.raises(BalanceEnvValueError, match="servo_damping.*>= 0"):
        make_controller("cog_jacobian", spec, servo_damping=-0.01)


def test_servo_damping_targets_by_hand():
    """``clip(θ − c (θ̇ − (θ − θ_prev)/Δt), lo, hi)``: c = 0.01 s, Δt = 1 ms."""
    from balance_env.balancer import _damp_targets

    theta = np.array([0.10, 0.20, -0.30, 0.50])
    prev = np.array([0.099, 0.20, -0.30, 0.50])  # the first joint's reference moves at 1 rad/s
    dtheta = np.array([1.0, 2.0, -1.0, 10.0])
    lo, hi = np.full(4, -1.0), np.array([1.0, 1.0, 1.0, 0.55])
    out = _damp_targets(theta, prev, dtheta, 0.01 / 0.001, 0.01, lo, hi)
    np.testing.assert_allclose(out, [0.10, 0.20 - 0.02, -0.30 + 0.01, 0.50 - 0.1], atol=1e-15)
    out = _damp_targets(theta, prev, -dtheta, 0.01 / 0.001, 0.01, lo, hi)
    np.testing.assert_allclose(out, [0.10 + 0.02, 0.20 + 0.02, -0.30 - 0.01, 0.55], atol=1e-15)


def test_damped_is_compliant_plus_servo_damping(spec):
    import dataclasses

    assert CONTROLLERS["cog_jacobian_damped"] == dataclasses.replace(
        CONTROLLERS["cog_jacobian_compliant"], servo_damping=0.012)


def test_servo_damping_leaves_the_balancers_own_reference(spec):
    """The damping acts on the targets only: ʳᵉᶠθ (what phase 2 integrates) is the same
    as without it on the same measurements, and the targets differ by exactly the term."""
    pat = named_pattern(spec, "walk")
    sim = Simulation(spec, spec.make_model())
    plain, damped = make_controller("cog_jacobian_compliant", spec), make_controller("cog_jacobian_damped", spec)
    meas = sim.measure()
    plain.reset(meas, pat.sample(0))
    damped.reset(meas, pat.sample(0))
    for i in range(50):
        prev = damped.theta_ref.copy()
        a, _ = plain.step(meas, pat.sample(i), pat.sample(i + 1))
        b, _ = damped.step(meas, pat.sample(i), pat.sample(i + 1))
        np.testing.assert_array_equal(plain.theta_ref, damped.theta_ref)
        want = np.clip(a - 0.012 * (meas.dtheta - (a - prev) / 0.001), spec.lower, spec.upper)
        np.testing.assert_allclose(b, want, atol=1e-12)
        sim.step(b)
        meas = sim.measure()


@pytest.mark.slow
@pytest.mark.parametrize("seed,index,kp", [
    # development draws: both open loop and compliant fall (yaw spin on a sole edge)
    (0, 4, 0.202),
    # compliant falls, open loop walks
    (4, 19, 0.208),
])
def test_damped_walks_the_soft_servo_robots_that_fall(seed, index, kp):
    """Soft servos with their damping scaled alike (kv/kp kept) are underdamped: the robot
    rocks onto a stance-sole edge and spins; the servo damping keeps it walking."""
    from balance_env.benchmark.runner import run_episode
    from balance_env.benchmark.suites import make_suite

    sc = make_suite("walk-soft-servo", 40, seed)[index]
    assert abs(sc.world["kp_scale"] - kp) < 5e-4
    assert run_episode("cog_jacobian_compliant", sc)["fallen"]
    res = run_episode("cog_jacobian_damped", sc)
    assert not res["fallen"] and not res["sim_unstable"], res
