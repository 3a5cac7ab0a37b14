"""Issue 5: the Gymnasium environment."""

import json
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import balance_env
from balance_env.controllers import make_controller
from balance_env.env import ACTION_MODES, BalanceEnv
from balance_env.pattern import standing_pattern
from balance_env.rollout import Rollout
from balance_env.sim import Push, Simulation

STAND = "balance_env:balance_env/HOAP1Stand-v1"
BALANCER_MODES = [m for m in ACTION_MODES if m != "joint_residual"]


def _rollout(env, actions, seed=0):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    infos = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append(obs)
        infos.append(info)
        if term or trunc:
            break
    return np.array(out), infos


WALK = "balance_env:balance_env/HOAP1Walk-v1"


@pytest.mark.parametrize("env_id", [STAND, WALK])
@pytest.mark.parametrize("mode", ACTION_MODES)
def test_checkers_pass_without_warnings(env_id, mode):
    env = gym.make(env_id, action_mode=mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
    assert [str(w.message) for w in caught] == []


def test_registration_without_prior_import():
    import subprocess
    import sys

    code = ("import gymnasium as gym; e = gym.make('balance_env:balance_env/HOAP1Stand-v0'); "
            "print(e.spec.max_episode_steps, e.unwrapped.action_mode)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["1000", "residual"]
    assert balance_env.STAND_ID in gym.registry and balance_env.WALK_ID in gym.registry


def test_zero_action_is_the_pure_method_bit_for_bit(spec):
    """Every balancer mode with a zero action, and the balancer run by hand, give the
    same trajectory to the last bit (here with a push, so that something happens)."""
    n_steps = 150
    trajectories = {}
    for mode in BALANCER_MODES:
        env = BalanceEnv(action_mode=mode, pushes=None)
        env.reset(seed=3)
        env.push((0.6, 0.2, 0.0))
        coms = []
        zero = np.zeros(env.action_space.shape, np.float32)
        for _ in range(n_steps):
            _, _, term, trunc, info = env.step(zero)
            coms.append(info["com"])
        trajectories[mode] = (np.array(coms), env.sim.data.qpos.copy())
    # by hand: the same balancer in the one closed loop, no env, no agent
    sim = Simulation(spec)
    ro = Rollout(sim, make_controller("cog_jacobian", spec), standing_pattern(spec))
    ro.reset()
    sim.schedule_push(Push(0.0, (0.6, 0.2, 0.0), 0.05))
    coms = []
    for _ in range(n_steps):
        status = ro.advance(10)
        coms.append(status.meas.com)
    ref = (np.array(coms), sim.data.qpos.copy())
    for mode, (c, q) in trajectories.items():
        assert np.array_equal(c, ref[0]), mode
        assert np.array_equal(q, ref[1]), mode
    assert np.max(np.abs(ref[0][:, 0] - ref[0][0, 0])) > 1e-4  # the push did move the robot


def test_joint_residual_zero_action_is_open_loop(spec):
    env = BalanceEnv(action_mode="joint_residual", pushes=None)
    env.reset(seed=0)
    env.push((1.0, 0.0, 0.0))
    for _ in range(50):
        _, _, _, _, info = env.step(np.zeros(env.action_space.shape))
    sim = Simulation(spec)
    sim.schedule_push(Push(0.0, (1.0, 0.0, 0.0), 0.05))
    for _ in range(500):
        sim.step(spec.stand_joint_angles)
    assert np.array_equal(env.sim.data.qpos, sim.data.qpos)


def test_same_seed_same_episode_different_seed_different_pushes():
    env = gym.make(STAND, control_period=0.02)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(150, 3)).astype(np.float32)
    o1, i1 = _rollout(env, actions, seed=11)
    o2, i2 = _rollout(env, actions, seed=11)
    assert np.array_equal(o1, o2)
    assert i1[-1]["pushes"] == i2[-1]["pushes"] and len(i1[-1]["pushes"]) >= 1
    _, i3 = _rollout(env, actions, seed=12)
    assert i3[-1]["pushes"] != i1[-1]["pushes"]


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mode=st.sampled_from(ACTION_MODES), seed=st.integers(0, 1000), extreme=st.booleans())
def test_random_and_extreme_actions_never_crash(mode, seed, extreme):
    env = BalanceEnv(action_mode=mode, pushes={"magnitude": (0.5, 1.5), "interval": (0.2, 0.4)},
                     control_period=0.02)
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(40):
        shape = env.action_space.shape
        a = rng.choice([-1.0, 1.0], size=shape) if extreme else rng.uniform(-1, 1, shape)
        obs, r, term, trunc, info = env.step(a.astype(np.float32))
        assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
        assert np.isfinite(r)
        if term or trunc:
            assert "is_success" in info
            break


@pytest.mark.parametrize("bad, match", [
    (np.zeros(4), r"shape \(4,\)"),
    (np.array([0.0, np.nan, 0.0]), "finite"),
    (np.array([np.inf, 0.0, 0.0]), "finite"),
    ("abc", "action"),
])
def test_invalid_actions_raise(bad, match):
    env = BalanceEnv(pushes=None)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(bad)


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(action_mode="foo"), ValueError, "'foo'.*gains, weights"),
    (dict(control_period=-0.01), ValueError, "control_period"),
    (dict(control_period=0.0105), ValueError, "multiple"),
    (dict(controller="magic"), ValueError, "'magic'.*cog_jacobian"),
    (dict(action_mode="joint_residual", controller="cog_jacobian"), ValueError, "open_loop"),
    (dict(pattern="dance"), ValueError, "'dance'.*stand, walk"),
    (dict(robot="hoap"), TypeError, "RobotSpec"),
    (dict(pushes={"strength": 1}), ValueError, "strength.*magnitude"),
    (dict(world={"mass_scale": -1}), ValueError, "mass_scale"),
    (dict(colour="red"), TypeError, "colour.*action_mode"),
    (dict(render_mode="movie"), ValueError, "movie"),
])
def test_bad_arguments_name_the_value_and_the_choices(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        BalanceEnv(**kwargs)


def test_robot_without_feet_is_rejected(spec):
    import dataclasses

    broken = dataclasses.replace(spec, sole_site_ids=(-1, -1))
    with pytest.raises(ValueError, match="two feet"):
        BalanceEnv(robot=broken)


def test_unknown_env_id_is_a_clear_error():
    with pytest.raises(gym.error.Error, match="HOAP1Dance"):
        gym.make("balance_env:balance_env/HOAP1Dance-v0")


def test_stands_20s_without_pushes():
    env = BalanceEnv(pushes=None, episode_duration=20.0)
    env.reset(seed=0)
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(np.zeros(3, np.float32))
        steps += 1
        if term or trunc:
            break
    assert not term and trunc and steps == 2000
    assert info["is_success"] and not info["fallen"]
    assert info["com_error"] < 1e-3


def test_exact_push_is_survived_and_momentum_balances(spec):
    """0.5 N·s forward: the robot stays up, and the COG's momentum change equals the
    impulse plus the ground's.  The ground's impulse is read from the constraint force
    on the free joint's translational DOFs (the net contact force, world frame); joint
    limits and servos are internal and do not appear there."""
    env = BalanceEnv(pushes=None, control_period=0.001)
    env.reset(seed=0)
    for _ in range(100):
        env.step(np.zeros(3))
    sim = env.sim
    v0 = sim.measure().com_vel.copy()
    rec = env.push((0.5, 0.0, 0.0), duration=0.05)
    ground = np.zeros(3)
    for _ in range(50):
        env.step(np.zeros(3))
        ground += sim.data.qfrc_constraint[spec.free_dof_adr:spec.free_dof_adr + 3] * sim.dt  # of the step just taken
    v1 = sim.measure().com_vel
    dp = spec.total_mass * (v1 - v0)
    gravity = spec.total_mass * np.array([0.0, 0.0, -9.81]) * 50 * sim.dt
    assert rec.magnitude == pytest.approx(0.5) and rec.ratio == pytest.approx(0.5 / rec.j_cap)
    np.testing.assert_allclose(dp, np.array([0.5, 0.0, 0.0]) + ground + gravity, atol=0.01 * 0.5)
    assert abs(ground[0]) > 0.05  # the ground did push back: J/m alone would be wrong here
    for _ in range(3000):
        _, _, term, _, info = env.step(np.zeros(3))
        assert not term
    assert info["pushes"][0]["impulse"] == [0.5, 0.0, 0.0]


def test_push_on_a_free_floating_body_changes_its_velocity_by_j_over_m(spec):
    """No floor contact, no gravity: Δv_COM = J / m to within 1 %."""
    model = spec.make_model()
    model.opt.gravity[:] = 0.0
    sim = Simulation(spec, model)
    q = spec.stand_qpos.copy()
    q[spec.free_qpos_adr + 2] += 0.5  # in the air
    sim.reset(q)

    v0 = sim.measure().com_vel.copy()
    sim.schedule_push(Push(0.0, (0.3, -0.2, 0.1), 0.05))
    for _ in range(80):
        sim.step(spec.stand_joint_angles)
    dv = sim.measure().com_vel - v0
    expected = np.array([0.3, -0.2, 0.1]) / spec.total_mass
    assert np.linalg.norm(dv - expected) < 0.01 * np.linalg.norm(expected)


def test_world_perturbation_changes_the_world_not_the_controller(spec):
    env = BalanceEnv(pushes=None, world={"mass_scale": 0.1, "com_offset": 0.01, "com_noise": 1e-4})
    env.reset(seed=5)
    masses = env.sim.model.body_mass.copy()
    assert not np.allclose(masses, spec.template.body_mass)
    assert np.array_equal(env.controller.phase2.model.body_mass, spec.template.body_mass)
    env.reset(seed=6)
    assert not np.array_equal(env.sim.model.body_mass, masses)
    for _ in range(300):
        _, _, term, _, _ = env.step(np.zeros(3))
        assert not term


def test_observation_structure_covers_the_space():
    env = BalanceEnv(pushes=None)
    obs, _ = env.reset(seed=0)
    s = env.observation_structure
    covered = np.zeros(obs.shape[0], bool)
    for name, sl in s.items():
        assert not covered[sl].any(), name
        covered[sl] = True
    assert covered.all()
    assert {"com_error", "com_vel", "zmp", "zmp_ref", "trunk_quat", "trunk_angvel", "joint_error",
            "joint_vel", "sole_forces", "support"} <= set(s)


def test_rgb_array_render():
    env = BalanceEnv(pushes=None, render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    env.step(np.zeros(3))
    img = env.render()
    env.close()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8 and img.std() > 1.0


def test_other_robot(spec2):
    env = BalanceEnv(robot=spec2, pushes=None, action_mode="gains")
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    for _ in range(100):
        _, _, term, _, _ = env.step(np.zeros(6))
        assert not term


@pytest.mark.parametrize("mode", ["residual", "joint_residual"])
def test_walks_every_step_without_pushes(mode):
    env = gym.make(WALK, pushes=None, action_mode=mode)
    env.reset(seed=0)
    pattern = env.unwrapped.pattern
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
        steps += 1
        if term or trunc:
            break
    assert trunc and not term and info["is_success"]
    assert env.unwrapped.sim.time >= pattern.duration  # the whole pattern was played
    feet_x = env.unwrapped.sim.measure().sole_pos[:, 0].mean()
    planned = pattern.foot_pos[-1, :, 0].mean() - pattern.foot_pos[0, :, 0].mean()
    assert feet_x - pattern.foot_pos[0, :, 0].mean() > 0.8 * planned


def test_gymnasium_mujoco_conventions():
    env = gym.make(STAND, pushes=None)
    assert env.unwrapped.model is None and env.unwrapped.data is None  # no world before the first reset
    env.reset(seed=0)
    u = env.unwrapped
    assert u.dt == 0.01 and u.metadata["render_fps"] == 100 and env.metadata["render_fps"] == 100
    assert u.model is u.sim.model and u.data is u.sim.data
    t0 = u.data.time
    env.step(np.zeros(3, np.float32))
    assert u.data.time == pytest.approx(t0 + u.dt)
    slow = BalanceEnv(pushes=None, control_period=0.02)
    assert slow.dt == 0.02 and slow.metadata["render_fps"] == 50
    assert BalanceEnv.metadata["render_fps"] == 100  # the class's own dict is not changed per instance


def test_make_vec_sync():
    envs = gym.make_vec(STAND, num_envs=2, vectorization_mode="sync")
    obs, _ = envs.reset(seed=[1, 2])
    assert obs.shape == (2,) + envs.single_observation_space.shape
    for _ in range(3):
        obs, rew, term, trunc, info = envs.step(np.zeros((2, 3), np.float32))
    assert rew.shape == (2,) and np.all(np.isfinite(rew)) and not term.any()
    envs.close()


def test_reward_terms_are_reported_and_weighted():
    env = BalanceEnv(pushes=None)
    env.reset(seed=0)
    _, r, _, _, info = env.step(np.zeros(3, np.float32))
    terms = {k: info[f"reward_{k}"] for k in balance_env.env.REWARD_TERMS}
    assert r == pytest.approx(sum(terms.values()), abs=1e-12)
    assert terms["alive"] == 1.0 and terms["fall"] == 0.0 and 0.4 < terms["com"] <= 0.5
    heavy = BalanceEnv(pushes=None, reward_weights={"com": 2.0, "alive": 0.0})
    heavy.reset(seed=0)
    _, r2, _, _, info2 = heavy.step(np.zeros(3, np.float32))
    assert info2["reward_com"] == pytest.approx(4 * terms["com"]) and info2["reward_alive"] == 0.0
    assert r2 == pytest.approx(r - 1.0 + 3 * terms["com"])


def test_record_video_lasts_as_long_as_the_episode(tmp_path):
    """RecordVideo writes one frame per agent step at ``render_fps``: a 1 s episode is a
    1 s video (50 ms steps, to keep the number of rendered frames small)."""
    pytest.importorskip("moviepy")
    from gymnasium.wrappers import RecordVideo
    from moviepy import VideoFileClip

    env = RecordVideo(gym.make(STAND, pushes=None, episode_duration=1.0, control_period=0.05, render_mode="rgb_array",
                               width=64, height=48), str(tmp_path / "videos"), episode_trigger=lambda k: True,
                      disable_logger=True)
    env.reset(seed=0)
    while True:
        _, _, term, trunc, _ = env.step(np.zeros(3, np.float32))
        if term or trunc:
            break
    env.close()
    (video,) = (tmp_path / "videos").glob("*.mp4")
    with VideoFileClip(str(video)) as clip:
        assert clip.duration == pytest.approx(1.0, abs=0.06)


# ---------------------------------------------------------------- issue 12: the world as an option
WORLD = {"mass_scale": 0.1, "link_com_offset": 0.005, "kp_scale": [0.5, 1.0], "joint_speed_limit": 5.0,
         "slope_deg": [0.0, 2.0], "slope_direction_deg": [0.0, 360.0], "contact": "elliptic",
         "sensing": {"mode": "estimated"}}


def _qpos_run(env, n, **reset):
    _, info = env.reset(**reset)
    out = []
    for _ in range(n):
        env.step(np.zeros(env.action_space.shape))
        out.append(env.unwrapped.data.qpos.copy())
    return np.array(out), info


def test_a_world_sample_in_the_reset_options_reproduces_the_drawn_world():
    drawn, info = _qpos_run(BalanceEnv(pushes=None, world=WORLD), 40, seed=3)
    sample = json.loads(json.dumps(info["world"]))
    assert sample["contact"] == "elliptic" and sample["sensing"]["mode"] == "estimated"
    assert len(sample["mass_factors"]) == balance_env.hoap1().template.nbody
    fixed, info2 = _qpos_run(BalanceEnv(pushes=None), 40, seed=11, options={"world": sample})
    np.testing.assert_array_equal(drawn, fixed)
    assert info2["world"] == info["world"]
    again, _ = _qpos_run(BalanceEnv(pushes=None, world=WORLD), 40, seed=3)
    np.testing.assert_array_equal(drawn, again)
    other, _ = _qpos_run(BalanceEnv(pushes=None, world=WORLD), 40, seed=4)
    assert not np.array_equal(drawn, other)


def test_the_nominal_world_is_reported_and_changes_nothing():
    env = BalanceEnv(pushes=None)
    _, info = env.reset(seed=0)
    assert info["world"] == balance_env.world.WorldSample().as_dict() and env.sensor is None
    a, _ = _qpos_run(env, 30, seed=0)
    b, _ = _qpos_run(BalanceEnv(pushes=None), 30, seed=0, options={"world": balance_env.world.WorldSample()})
    np.testing.assert_array_equal(a, b)


def test_estimated_sensing_reads_the_nominal_model_and_oracle_the_truth(spec):
    offsets = [[0.0, 0.0, 0.0] for _ in range(spec.template.nbody)]
    offsets[spec.trunk_body_id] = [0.02, 0.0, 0.0]
    for sensing, true_cog in (("estimated", False), (None, True)):
        env = BalanceEnv(pushes=None)
        _, info = env.reset(seed=0, options={"world": {"com_offsets": offsets, "sensing": sensing}})
        true = env.unwrapped.data.subtree_com[spec.root_body_id]
        err = np.abs(info["com"] - true).max()
        assert (err < 1e-12) if true_cog else (err > 1e-3)  # the trunk's 2 cm moves the true COG by ~1 cm


@pytest.mark.parametrize("options, match", [
    ({"world": {"mass_factors": [1.0, 1.0]}}, r"world.mass_factors must be \d+ positive numbers"),
    ({"world": {"kp_scale": 0.0}}, r"world.kp_scale must be a finite number > 0"),
    ({"world": {"mass": 1.0}}, r"unknown world sample key\(s\) \['mass'\]"),
    ({"world": {}, "mass_factors": [1.0] * 22}, r"give 'world' .* not both"),
    ({"world": [1.0]}, r"a world sample must be a dict"),
])
def test_bad_world_reset_options_are_refused(options, match):
    with pytest.raises(balance_env.BalanceEnvError, match=match):
        BalanceEnv(pushes=None).reset(seed=0, options=options)


def test_version_1_ids_are_registered_next_to_version_0():
    assert balance_env.ENV_VERSION == 1
    assert balance_env.STAND_ID.endswith("-v1") and balance_env.WALK_ID.endswith("-v1")
    for old, new in ((balance_env.STAND_ID_V0, balance_env.STAND_ID), (balance_env.WALK_ID_V0, balance_env.WALK_ID)):
        a, b = gym.spec(old), gym.spec(new)
        assert a.kwargs == b.kwargs and a.max_episode_steps == b.max_episode_steps
    env = gym.make(balance_env.STAND_ID)
    assert env.spec.id == "balance_env/HOAP1Stand-v1" and env.spec.version == 1


def test_checkers_pass_on_a_fully_perturbed_world():
    world = dict(WORLD, tilt_rate_deg_s=0.5, tilt_max_deg=1.0, torque_limit=[7.0, 9.0], kv_scale=[0.5, 1.5],
                 sensing={"mode": "estimated", "com_noise": 1e-4, "delay_ticks": 2, "observer": "zmp"})
    env = BalanceEnv(world=world)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)  # includes: same seed, same observation
    assert [str(w.message) for w in caught] == []
