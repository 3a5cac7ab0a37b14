"""Sensing (balance_env.sensing): the oracle is Simulation.measure, the estimate reads the
nominal model, noise is seeded, the delay is exact, the ZMP observer converges."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from balance_env.errors import BalanceEnvTypeError, BalanceEnvValueError
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.sensing import SensingConfig, make_sensor
from balance_env.sim import Simulation


@pytest.fixture(scope="module")
def spec():
    return hoap1()


def _perturbed(spec, *, com_offset=(0.0, 0.0, 0.0), trunk_mass=1.0):
    """A consistent perturbed robot, by hand: trunk COM shifted, trunk mass and inertia scaled."""
    m = spec.make_model()
    b = spec.trunk_body_id
    m.body_ipos[b] += com_offset
    m.body_mass[b] *= trunk_mass
    m.body_inertia[b] *= trunk_mass
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return m


def _com_by_hand(model, qpos):
    """Σ mᵢ xᵢ / Σ mᵢ from the bodies' COM positions, independent of subtree_com."""
    d = mujoco.MjData(model)
    d.qpos[:] = qpos
    mujoco.mj_kinematics(model, d)
    m = model.body_mass[1:]
    return (m[:, None] * d.xipos[1:]).sum(0) / m.sum()


def _fields_equal(a, b):
    return all(np.array_equal(np.asarray(getattr(a, f)), np.asarray(getattr(b, f)), equal_nan=True)
               for f in a._fields)


def test_oracle_is_simulation_measure_bit_for_bit(spec):
    walk = named_pattern(spec, "walk")
    sim_a, sim_b = Simulation(spec), Simulation(spec)
    sensor = make_sensor(spec, None)
    for i in range(300):
        a, b = sim_a.measure(), sensor(sim_b)
        assert _fields_equal(a, b), i
        sim_a.step(walk.sample(i + 1).theta)
        sim_b.step(walk.sample(i + 1).theta)


def test_estimated_reads_nominal_model_oracle_the_true_one(spec):
    model = _perturbed(spec, com_offset=(0.02, -0.01, 0.0), trunk_mass=0.8)
    sim = Simulation(spec, model)
    est, orc = make_sensor(spec, "estimated"), make_sensor(spec, "oracle")
    for _ in range(200):
        sim.step(spec.stand_joint_angles)
    e, o = est(sim), orc(sim)
    qpos = sim.data.qpos.copy()
    true_com = _com_by_hand(model, qpos)
    nominal_com = _com_by_hand(spec.nominal_model, qpos)
    np.testing.assert_allclose(o.com, true_com, atol=1e-12)
    np.testing.assert_allclose(e.com, nominal_com, atol=1e-12)
    assert np.linalg.norm(true_com - nominal_com) > 5e-3  # the two really differ
    # the encoders, IMU and sole forces are the world's
    np.testing.assert_array_equal(e.theta, o.theta)
    np.testing.assert_array_equal(e.sole_force, o.sole_force)


def test_estimated_on_nominal_robot_equals_oracle(spec):
    walk = named_pattern(spec, "walk")
    sim = Simulation(spec)
    est = make_sensor(spec, "estimated")
    for i in range(400):
        sim.step(walk.sample(i + 1).theta)
    a, b = sim.measure(), est(sim)
    for f in ("com", "com_vel", "sole_pos", "sole_rot", "zmp"):
        np.testing.assert_allclose(getattr(b, f), getattr(a, f), atol=1e-12, err_msg=f)


@pytest.mark.parametrize("mode", ["oracle", "estimated"])
def test_delay_shifts_by_exactly_k_ticks(spec, mode):
    k = 3
    walk = named_pattern(spec, "walk")
    sim = Simulation(spec)
    now, late = make_sensor(spec, mode), make_sensor(spec, {"mode": mode, "delay_ticks": k})
    seen_now, seen_late = [], []
    for i in range(40):
        seen_now.append(now(sim))
        seen_late.append(late(sim))
        assert late(sim) is seen_late[-1]  # one measurement per tick
        sim.step(walk.sample(i + 1).theta)
    for i in range(40):
        assert _fields_equal(seen_late[i], seen_now[max(0, i - k)]), i
    assert not np.array_equal(seen_late[10].theta, seen_now[10].theta)


def test_noise_is_seeded_and_has_its_std(spec):
    cfg = dict(mode="estimated", com_noise=0.002, zmp_noise=0.003, joint_noise=0.01, imu_noise=0.01,
               gyro_noise=0.05)

    def run(seed):
        sim = Simulation(spec)
        s = make_sensor(spec, cfg, np.random.default_rng(seed))
        out = []
        for _ in range(300):
            out.append(s(sim))
            sim.step(spec.stand_joint_angles)
        return out

    a, b, c = run(1), run(1), run(2)
    assert all(_fields_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[5].com, c[5].com)
    clean = Simulation(spec).measure()
    dth = np.array([m.theta - clean.theta for m in a[1:50]])
    assert 0.008 < dth.std() < 0.012
    assert np.all(np.abs(np.linalg.norm(np.array([m.trunk_quat for m in a]), axis=1) - 1) < 1e-12)
    with pytest.raises(BalanceEnvValueError, match="rng"):
        make_sensor(spec, cfg, None)


def test_observer_converges_to_true_cog_at_rest(spec):
    """Trunk COM 20 mm forward: the estimate is 9.02 mm off; the ZMP observer (τ = 0.5 s)
    closes the gap as e^{-t/τ}: about 1/e of it left at 0.5 s, under 1 % after 3 s."""
    model = _perturbed(spec, com_offset=(0.02, 0.0, 0.0))
    sim = Simulation(spec, model)
    obs = make_sensor(spec, dict(mode="estimated", observer="zmp", observer_tau=0.5))
    est = make_sensor(spec, "estimated")
    gap = {}
    for i in range(3001):
        if i in (500, 3000):
            gap[i] = abs(sim.measure().com[0] - obs(sim).com[0])
        else:
            obs(sim)
        if i == 0:
            gap0 = abs(sim.measure().com[0] - est(sim).com[0])
        sim.step(spec.stand_joint_angles)
    assert 0.008 < gap0 < 0.010
    assert 0.30 * gap0 < gap[500] < 0.42 * gap0
    assert gap[3000] < 0.01 * gap0


def test_config_validation_and_json_round_trip():
    cfg = SensingConfig(mode="estimated", com_noise=0.001, delay_ticks=np.int64(2), observer="zmp")
    assert SensingConfig.from_dict(json.loads(json.dumps(cfg.as_dict()))) == cfg
    assert SensingConfig.coerce(None).exact and not cfg.exact
    assert SensingConfig.coerce("estimated").mode == "estimated"
    with pytest.raises(BalanceEnvValueError, match="mode.*'oracle', 'estimated'.*'kalman'"):
        SensingConfig(mode="kalman")
    with pytest.raises(BalanceEnvValueError, match="observer"):
        SensingConfig(observer="luenberger")
    with pytest.raises(BalanceEnvValueError, match="com_noise.*>= 0.*-0.1"):
        SensingConfig(com_noise=-0.1)
    with pytest.raises(BalanceEnvTypeError, match="delay_ticks.*1.5"):
        SensingConfig(delay_ticks=1.5)
    with pytest.raises(BalanceEnvValueError, match="delay_ticks.*-1"):
        SensingConfig(delay_ticks=-1)
    with pytest.raises(BalanceEnvValueError, match="observer_tau"):
        SensingConfig(observer_tau=0.0)
    with pytest.raises(BalanceEnvValueError, match="unknown sensing option"):
        SensingConfig.coerce({"noise": 1})
    with pytest.raises(BalanceEnvTypeError, match="sensing must be"):
        SensingConfig.coerce(3)
