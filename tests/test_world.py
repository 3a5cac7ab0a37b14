"""The world (issue 12 §1, §2): a perturbed robot is a consistent robot, and every world
option is validated, seeded, reproducible and has its physical effect."""

import copy
import dataclasses
import json
import math

import numpy as np
import pytest

from balance_env.errors import BalanceEnvError
from balance_env.sim import Simulation, fallen
from balance_env.world import WorldConfig, WorldSample, build_model, floor_gravity, world_model


def _independent_cog(model, data):
    m = model.body_mass[1:]
    return (m[:, None] * data.xipos[1:]).sum(0) / m.sum()


# ---------------------------------------------------------------- §1 the mass defect
@pytest.mark.parametrize("case", ["all_x1.2", "random_20pct_and_trunk_com"])
def test_measured_cog_is_the_true_cog_on_perturbed_worlds_legacy_api(spec, case):
    """Fails on the first release (no mj_setConst: the COG was Σmᵢxᵢ / M_nominal, 49 mm high at ×1.2)."""
    nbody = spec.template.nbody
    if case == "all_x1.2":
        f = np.array([1.0] + [1.2] * (nbody - 1))
        model = world_model(spec, mass_factors=f)
    else:
        model = world_model(spec, WorldConfig(mass_scale=0.2, com_offset=0.02), np.random.default_rng(3))
        f = model.body_mass / spec.template.body_mass.clip(1e-300)
    sim = Simulation(spec, model)
    for _ in range(50):
        sim.step(spec.stand_joint_angles)
    np.testing.assert_allclose(sim.measure().com, _independent_cog(model, sim.data), rtol=0, atol=1e-12)
    assert model.body_subtreemass[spec.root_body_id] == pytest.approx((f[1:] * spec.template.body_mass[1:]).sum(),
                                                                     rel=1e-14)


@pytest.mark.parametrize("config", [
    {"mass_scale": 0.2},
    {"mass_scale": 0.2, "link_com_offset": 0.02},
    {"com_offset": 0.02, "link_com_offset": 0.01},
])
def test_measured_cog_is_the_true_cog_on_drawn_worlds(spec, config):
    sample = WorldConfig.coerce(config).draw(spec, np.random.default_rng(7))
    model = build_model(spec, sample)
    sim = Simulation(spec, model, world=sample)
    for _ in range(30):
        sim.step(spec.stand_joint_angles)
    np.testing.assert_allclose(sim.measure().com, _independent_cog(model, sim.data), rtol=0, atol=1e-12)
    f = np.ones(model.nbody) if sample.mass_factors is None else np.array(sample.mass_factors)
    assert model.body_subtreemass[spec.root_body_id] == pytest.approx((f * spec.template.body_mass).sum(), rel=1e-14)
    np.testing.assert_array_equal(model.body_inertia, spec.template.body_inertia * f[:, None])
    if "link_com_offset" in config:
        moved = np.any(model.body_ipos[1:] != spec.template.body_ipos[1:], axis=1)
        assert moved.all()  # every link, not only the trunk


def test_a_consistent_mass_change_moves_the_true_cog_as_computed(spec):
    """Trunk ×0.8: the COG at the standing posture moves to (Σmx − 0.2 m_t x_t)/(M − 0.2 m_t)."""
    t = spec.trunk_body_id
    f = np.ones(spec.template.nbody)
    f[t] = 0.8
    nominal, light = Simulation(spec), Simulation(spec, world=WorldSample(mass_factors=tuple(f)))
    m, x = spec.template.body_mass, nominal.data.xipos
    expect = ((m[:, None] * x).sum(0) - 0.2 * m[t] * x[t]) / (m.sum() - 0.2 * m[t])
    np.testing.assert_allclose(light.measure().com, expect, rtol=0, atol=1e-12)
    assert abs(light.measure().com[2] - nominal.measure().com[2]) > 1e-3  # it did move


# ---------------------------------------------------------------- draws, JSON, nominal
def test_nominal_sample_changes_nothing(spec):
    model = build_model(spec, WorldSample())
    for name in ("body_mass", "body_inertia", "body_ipos", "actuator_gainprm", "actuator_biasprm",
                 "actuator_forcerange", "geom_condim", "body_subtreemass"):
        np.testing.assert_array_equal(getattr(model, name), getattr(spec.template, name))
    assert WorldConfig().draw(spec).nominal
    a, b = Simulation(spec), Simulation(spec, world=WorldSample())
    for _ in range(200):
        a.step(spec.stand_joint_angles + 0.01)
        b.step(spec.stand_joint_angles + 0.01)
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)


FULL = {"mass_scale": 0.1, "com_offset": 0.01, "link_com_offset": 0.005, "kp_scale": [0.3, 1.0],
        "kv_scale": [0.5, 2.0], "torque_limit": [6.0, 9.0], "joint_speed_limit": [4.0, 6.0],
        "slope_deg": [0.0, 3.0], "slope_direction_deg": [0.0, 360.0], "tilt_rate_deg_s": [0.0, 0.5],
        "tilt_max_deg": 2.0, "tilt_direction_deg": [0.0, 360.0], "contact": "elliptic"}


def test_draw_is_seeded_and_round_trips_through_json(spec):
    cfg = WorldConfig.coerce(FULL)
    a, b = cfg.draw(spec, np.random.default_rng(5)), cfg.draw(spec, np.random.default_rng(5))
    assert a == b and a != cfg.draw(spec, np.random.default_rng(6))
    back = WorldSample.from_dict(json.loads(json.dumps(a.as_dict())))
    assert back == a
    m1, m2 = build_model(spec, a), build_model(spec, back)
    for name in ("body_mass", "body_inertia", "body_ipos", "actuator_gainprm", "actuator_biasprm",
                 "actuator_forcerange", "body_subtreemass"):
        np.testing.assert_array_equal(getattr(m1, name), getattr(m2, name))
    s1, s2 = Simulation(spec, m1, world=a), Simulation(spec, m2, world=back)
    for _ in range(300):
        s1.step(spec.stand_joint_angles)
        s2.step(spec.stand_joint_angles)
    np.testing.assert_array_equal(s1.data.qpos, s2.data.qpos)


def test_config_round_trips_through_json():
    cfg = WorldConfig.coerce({**FULL, "sensing": {"mode": "estimated", "delay_ticks": 2}})
    back = WorldConfig.coerce(json.loads(json.dumps(cfg.as_dict())))
    assert back == cfg and back.sensing.delay_ticks == 2 and back.kp_scale == (0.3, 1.0)


def test_fixed_values_draw_nothing_and_legacy_draw_order_is_kept(spec):
    rng = np.random.default_rng(1)
    WorldConfig.coerce({"kp_scale": 0.5, "slope_deg": 2.0, "torque_limit": 5.0}).draw(spec, rng)
    assert rng.random() == np.random.default_rng(1).random()
    rng, ref = np.random.default_rng(2), np.random.default_rng(2)
    s = WorldConfig(mass_scale=0.2, com_offset=0.01).draw(spec, rng)
    n = spec.template.nbody
    f = [1.0] + [1.0 + ref.uniform(-0.2, 0.2) for _ in range(1, n)]
    off = ref.uniform(-0.01, 0.01, 3)
    assert s.mass_factors == tuple(f) and s.com_offsets[spec.trunk_body_id] == tuple(off)
    with pytest.raises(BalanceEnvError, match="needs an rng"):
        WorldConfig(mass_scale=0.1).draw(spec)


@pytest.mark.parametrize("config, match", [
    ({"mass_scale": 1.0}, r"world.mass_scale must be a finite number >= 0 and < 1"),
    ({"kp_scale": 0.0}, r"world.kp_scale must be a finite number > 0"),
    ({"kp": 500.0, "kp_scale": 0.5}, r"give kp \(absolute\) or kp_scale"),
    ({"kv": 2.0, "kv_scale": 0.5}, r"give kv \(absolute\) or kv_scale"),
    ({"torque_limit": -1.0}, r"world.torque_limit must be a finite number > 0 N m"),
    ({"joint_speed_limit": [6.0, 4.0]}, r"world.joint_speed_limit must be a range"),
    ({"slope_deg": 50.0}, r"world.slope_deg must be a finite number >= 0 and <= 45"),
    ({"tilt_rate_deg_s": math.nan}, r"world.tilt_rate_deg_s must be a finite number"),
    ({"contact": "sticky"}, r"world.contact must be one of"),
    ({"link_com_offset": -0.01}, r"world.link_com_offset must be a finite number >= 0"),
    ({"sensing": 3}, r"world.sensing must be None"),
    ({"masses": 1.0}, r"unknown world option\(s\) \['masses'\]"),
])
def test_bad_world_configs_are_refused(config, match):
    with pytest.raises(BalanceEnvError, match=match):
        WorldConfig.coerce(config)


@pytest.mark.parametrize("sample, match", [
    ({"mass_factors": [1.0, -1.0]}, r"world.mass_factors must be 2 positive numbers"),
    ({"com_offsets": [[0.0, 0.0]]}, r"world.com_offsets must be nbody rows of 3 finite numbers"),
    ({"kp_scale": -1.0}, r"world.kp_scale must be a finite number > 0"),
    ({"contact": "x"}, r"world.contact must be one of"),
    ({"kp": 2.0}, r"unknown world sample key\(s\) \['kp'\]"),
])
def test_bad_world_samples_are_refused(sample, match):
    with pytest.raises(BalanceEnvError, match=match):
        WorldSample.from_dict(sample)


def test_sample_arrays_are_checked_against_the_robot(spec):
    with pytest.raises(BalanceEnvError, match=rf"world.mass_factors must be {spec.template.nbody} positive"):
        build_model(spec, {"mass_factors": [1.0, 1.0]})
    with pytest.raises(BalanceEnvError, match="world.com_offsets must be"):
        build_model(spec, {"com_offsets": [[0.0, 0.0, 0.0]]})


# ---------------------------------------------------------------- actuators
def test_servo_gains_scale_or_absolute(spec):
    ids = spec.actuator_ids
    m = build_model(spec, WorldConfig(kp=500.0).draw(spec))
    np.testing.assert_array_equal(m.actuator_gainprm[ids, 0], 500.0)
    np.testing.assert_array_equal(m.actuator_biasprm[ids, 1], -500.0)
    np.testing.assert_array_equal(m.actuator_biasprm[ids, 2], -2.0)  # kv/kp kept: 8 · 500/2000
    m = build_model(spec, WorldConfig(kp_scale=0.5, kv=4.0, torque_limit=3.0).draw(spec))
    np.testing.assert_array_equal(m.actuator_gainprm[ids, 0], 1000.0)
    np.testing.assert_array_equal(m.actuator_biasprm[ids, 2], -4.0)
    np.testing.assert_array_equal(m.actuator_forcerange[ids], [[-3.0, 3.0]] * len(ids))


def _statue_deflection(spec, sample, seconds=1.0):
    sim = Simulation(spec, world=sample)
    target = spec.stand_joint_angles
    for _ in range(int(seconds / sim.dt)):
        sim.step(target)
    return np.abs(sim.measure().theta - target)


def test_a_softer_servo_deflects_more_under_the_same_load(spec):
    stiff = _statue_deflection(spec, WorldSample())
    soft = _statue_deflection(spec, WorldSample(kp_scale=0.25, kv_scale=0.25))
    legs = spec.joint_group("legs")
    assert soft[legs].max() > 3.0 * stiff[legs].max()  # static sag τ/kp: 4× for a 4× softer servo
    assert soft[legs].max() == pytest.approx(4.0 * stiff[legs].max(), rel=0.2)


def test_torque_limit_caps_the_servo_torque(spec):
    sim = Simulation(spec, world=WorldSample(torque_limit=0.5))
    peak = 0.0
    for _ in range(300):
        sim.step(spec.stand_joint_angles)
        peak = max(peak, float(np.abs(sim.data.actuator_force[spec.actuator_ids]).max()))
    assert peak <= 0.5 + 1e-12
    free = Simulation(spec)
    for _ in range(300):
        free.step(spec.stand_joint_angles)
    sag = free.data.xpos[spec.trunk_body_id, 2] - sim.data.xpos[spec.trunk_body_id, 2]
    assert sag > 0.005  # knees need ~2 N m: capped at 0.5 N m the robot sinks (8.9 mm in 0.3 s)


def _fast_arm_motion(spec, limit):
    sim = Simulation(spec, world=WorldSample(joint_speed_limit=limit))
    j = spec.joint_index(["r_shoulder_pitch"])[0]
    goal = spec.stand_joint_angles.copy()
    goal[j] += 1.0
    targets, speeds = [sim.servo_target[j]], []
    for _ in range(400):
        sim.step(goal)
        targets.append(sim.servo_target[j])
        speeds.append(abs(sim.measure().dtheta[j]))
    return np.array(targets), np.array(speeds), sim


def test_speed_limit_slews_the_servo_target_and_bounds_the_joint_speed(spec):
    targets, speeds, sim = _fast_arm_motion(spec, 5.0)
    step = np.abs(np.diff(targets))
    assert step.max() <= 5.0 * sim.dt * (1 + 1e-12)   # the commanded target never moves faster than 5 rad/s
    assert targets[-1] == pytest.approx(targets[0] + 1.0, abs=1e-12)  # and gets there (0.2 s)
    assert speeds.max() < 5.0 * 1.1                    # the joint follows at (about) the limit
    _, free, _ = _fast_arm_motion(spec, None)
    assert free.max() > 2 * 5.0                        # without the limit the same motion is far faster


# ---------------------------------------------------------------- floor
def _statue_on_floor(spec, sample, seconds):
    sim = Simulation(spec, world=sample)
    for _ in range(int(seconds / sim.dt)):
        sim.step(spec.stand_joint_angles)
    return sim


def test_a_statue_on_a_slope_has_its_zmp_downhill_by_h_tan_alpha(spec):
    for direction in (0.0, 90.0):
        sample = WorldSample(slope_deg=2.0, slope_direction_deg=direction)
        sim = _statue_on_floor(spec, sample, 1.0)
        meas = sim.measure()
        h = meas.com[2] - meas.zmp[2]
        d = np.array([math.cos(math.radians(direction)), math.sin(math.radians(direction))])
        shift = meas.zmp[:2] - meas.com[:2]
        assert shift @ d == pytest.approx(h * math.tan(math.radians(2.0)), abs=3e-4)  # 8.6 mm, within 0.3 mm
        assert abs(shift @ np.array([-d[1], d[0]])) < 3e-4


def test_a_statue_tips_down_a_steep_slope_and_stands_on_a_gentle_one(spec):
    gentle = _statue_on_floor(spec, WorldSample(slope_deg=5.0), 1.5)
    assert not fallen(spec, gentle.model, gentle.data, spec.stand_trunk_height)
    steep = _statue_on_floor(spec, WorldSample(slope_deg=20.0), 1.5)  # h·tan 20° = 9 cm > the sole's 5 cm
    assert fallen(spec, steep.model, steep.data, spec.stand_trunk_height)


def test_a_tilting_floor_tilts_at_its_rate_up_to_its_maximum(spec):
    sample = WorldSample(tilt_rate_deg_s=2.0, tilt_max_deg=1.0, tilt_direction_deg=180.0)
    sim = Simulation(spec, world=sample)
    angles = []
    for _ in range(800):
        sim.step(spec.stand_joint_angles)
        g = sim.model.opt.gravity
        angles.append(math.degrees(math.atan2(-g[0], -g[2])))  # downhill towards −x
    np.testing.assert_allclose(sim.model.opt.gravity, floor_gravity(sample, sim.time), rtol=0, atol=0)
    assert angles[249] == pytest.approx(2.0 * 0.25, abs=1e-9) and angles[-1] == pytest.approx(1.0, abs=1e-9)
    assert np.linalg.norm(sim.model.opt.gravity) == pytest.approx(9.81, rel=1e-12)
    sim.reset()
    assert sim.model.opt.gravity[0] == 0.0  # the episode starts level again


def test_the_servo_torque_is_kp_error_minus_kv_speed(spec):
    """Absolute gains act as a PD servo: τ = kp (target − q) − kv q̇ (within the torque limit)."""
    sim = Simulation(spec, world=WorldConfig(kp=500.0, kv=3.0).draw(spec))
    goal = spec.stand_joint_angles + 0.002
    for _ in range(20):
        sim.step(goal)
    meas = sim.measure()  # the state the next step's actuation sees
    sim.step(goal)
    expect = np.clip(500.0 * (goal - meas.theta) - 3.0 * meas.dtheta, -9.0, 9.0)
    np.testing.assert_allclose(sim.data.actuator_force[spec.actuator_ids], expect, rtol=0, atol=1e-9)


def test_a_statue_on_a_tilting_floor_follows_the_tilt(spec):
    sample = WorldSample(tilt_rate_deg_s=1.0, tilt_max_deg=2.0, tilt_direction_deg=90.0)
    sim = _statue_on_floor(spec, sample, 3.5)  # tilted to 2° at 2 s, then held
    meas = sim.measure()
    h = meas.com[2] - meas.zmp[2]
    assert meas.zmp[1] - meas.com[1] == pytest.approx(h * math.tan(math.radians(2.0)), abs=3e-4)
    assert abs(meas.zmp[0] - meas.com[0]) < 3e-4


def test_servo_options_need_position_servos(spec):
    template = copy.deepcopy(spec.template)
    template.actuator_biastype[spec.actuator_ids[3]] = 0  # a motor, not a position servo
    template.actuator_gainprm[spec.actuator_ids[5], 0] = 1000.0
    other = dataclasses.replace(spec, template=template)
    with pytest.raises(BalanceEnvError, match=r"need position servos .* \['r_knee'"):
        build_model(other, WorldSample(kp_scale=0.5))
    with pytest.raises(BalanceEnvError, match=r"world.kp \(absolute\) needs a robot whose servos share one"):
        WorldConfig(kp=500.0).draw(other)
