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
from balance_env.actions import make_action_mode
from balance_env.controllers import make_controller
from balance_env.env import ACTION_MODES, BalanceEnv
from balance_env.observations import OBSERVATION_EXTRAS
from balance_env.pattern import standing_pattern
from balance_env.rollout import Rollout
from balance_env.sim import Push, Simulation

STAND = "balance_env:balance_env/HOAP1Stand-v2"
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


WALK = "balance_env:balance_env/HOAP1Walk-v2"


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
    (dict(robot="hoap"), ValueError, "unknown robot .hoap.*hoap1"),
    (dict(robot=3), TypeError, "RobotSpec"),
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


def test_version_2_ids_are_registered_next_to_versions_1_and_0():
    assert balance_env.ENV_VERSION == 2
    assert balance_env.STAND_ID.endswith("-v2") and balance_env.WALK_ID.endswith("-v2")
    pairs = ((balance_env.STAND_ID_V0, balance_env.STAND_ID_V1, balance_env.STAND_ID),
             (balance_env.WALK_ID_V0, balance_env.WALK_ID_V1, balance_env.WALK_ID))
    for v0, v1, v2 in pairs:
        a, b, c = gym.spec(v0), gym.spec(v1), gym.spec(v2)
        assert a.kwargs == b.kwargs and a.max_episode_steps == b.max_episode_steps == c.max_episode_steps
        # v2 = v1 plus the realistic world and the observation extras, nothing else
        assert c.kwargs == {**b.kwargs, "world": balance_env.REALISTIC_WORLD, "observation_extras": "all"}
    env = gym.make(balance_env.STAND_ID)
    assert env.spec.id == "balance_env/HOAP1Stand-v2" and env.spec.version == 2
    _, info = env.reset(seed=0)
    assert info["world"]["contact"] == "elliptic_noslip" and info["world"]["sensing"]["mode"] == "estimated"
    assert env.unwrapped.observation_extras == OBSERVATION_EXTRAS
    old = gym.make(balance_env.STAND_ID_V1)
    _, info = old.reset(seed=0)
    assert info["world"]["contact"] == "model" and info["world"]["sensing"] is None
    assert old.observation_space.shape[0] + 3 + 4 + 3 + 3 == env.observation_space.shape[0]


def test_v2_default_world_senses_through_the_nominal_model(spec):
    """On the v2 default world the controller's COG is the nominal-model estimate: on a
    robot whose trunk COM is 20 mm off, the env's measured COG is the nominal one, not
    the truth (oracle sensing, v1, reads the truth)."""
    off = [0.02, 0.0, 0.0]
    coms = {}
    for env_id in (balance_env.STAND_ID, balance_env.STAND_ID_V1):
        env = gym.make(env_id, pushes=None)
        _, info = env.reset(seed=0, options={"trunk_com_offset": off})
        true = env.unwrapped.data.subtree_com[spec.root_body_id].copy()
        coms[env_id] = (info["com"], true)
    est, true = coms[balance_env.STAND_ID]
    orc, true1 = coms[balance_env.STAND_ID_V1]
    assert np.allclose(orc, true1, atol=1e-12)
    m_trunk = spec.template.body_mass[spec.trunk_body_id]
    assert abs((true - est)[0] - 0.02 * m_trunk / spec.total_mass) < 1e-5


def test_checkers_pass_on_a_fully_perturbed_world():
    world = dict(WORLD, tilt_rate_deg_s=0.5, tilt_max_deg=1.0, torque_limit=[7.0, 9.0], kv_scale=[0.5, 1.5],
                 sensing={"mode": "estimated", "com_noise": 1e-4, "delay_ticks": 2, "observer": "zmp"})
    env = BalanceEnv(world=world)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env, skip_render_check=True)  # includes: same seed, same observation
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("mode", ["joint_offset", "residual_joint_offset"])
def test_joint_offsets_are_bounded_and_act_on_the_servos_only(mode):
    """Extreme actions: the servo targets are the balancer's ʳᵉᶠθ plus at most
    ``joint_offset_scale`` per joint, inside the joint limits; the balancer's own ʳᵉᶠθ
    is not shifted by the offset (it keeps running as without it), and an extreme
    constant action changes the motion."""
    env = BalanceEnv(action_mode=mode, pushes=None, joint_offset_scale=0.05)
    env.reset(seed=0)
    spec = env.spec_robot
    rng = np.random.default_rng(1)
    n = spec.n_joints
    moved = False
    for _ in range(60):
        a = rng.choice([-1.0, 1.0], size=env.action_space.shape)
        _, _, term, _, _ = env.step(a)
        theta_bal = env.controller.theta_ref
        target = env.rollout.last_theta
        offset = a[-n:] * 0.05
        assert np.all(target >= spec.lower - 1e-12) and np.all(target <= spec.upper + 1e-12)
        assert np.allclose(target, np.clip(theta_bal + offset, spec.lower, spec.upper), atol=0, rtol=0)
        moved |= np.max(np.abs(target - theta_bal)) > 0.049
        if term:
            break
    assert moved


def test_joint_offset_changes_only_the_targets_not_the_balancer_state(spec):
    """With the same measured trajectory a balancer's state does not depend on the
    offset: one tick from the same state, with and without an offset, leaves the same
    ʳᵉᶠθ inside the balancer and targets that differ by exactly the offset."""
    sim = Simulation(spec)
    pat = standing_pattern(spec)
    out = []
    for off in (None, np.full(spec.n_joints, 0.03)):
        ctrl = make_controller("cog_jacobian", spec)
        ro = Rollout(Simulation(spec), ctrl, pat)
        meas = ro.reset()
        theta, _ = ctrl.step(meas, pat.sample(0), pat.sample(1), theta_offset=off)
        out.append((theta.copy(), ctrl.theta_ref.copy()))
    assert np.array_equal(out[0][1], out[1][1])
    assert np.allclose(out[1][0] - out[0][0], 0.03, atol=1e-15)
    del sim


def test_observation_extras():
    env = BalanceEnv(action_mode="residual", pushes=None, observation_extras="all")
    obs, _ = env.reset(seed=0)
    s = env.observation_structure
    assert list(s)[-4:] == list(OBSERVATION_EXTRAS) and s["last_action"].stop == env.observation_space.shape[0]
    assert np.all(obs[s["last_action"]] == 0.0)
    # standing still on the pattern's soles, the sole-frame and world-frame COG errors agree
    assert np.allclose(obs[s["com_sole"]], obs[s["com_error"]], atol=1e-4)
    assert np.max(np.abs(obs[s["sole_tilt"]])) < 1e-2
    a = np.array([0.5, -0.25, 1.0], np.float32)
    obs, *_ = env.step(a)
    assert np.array_equal(obs[s["last_action"]], a)
    # the residual shows in the balancer's COG displacement, in units of one residual
    # step: horizontally about a itself; vertically phase 1's stiff height feedback has
    # already taken back part of it within the 10 ticks
    d = obs[s["cog_dx"]] - _cog_dx_without(a)
    assert np.allclose(d[:2], a[:2], atol=0.05) and 0.5 < d[2] < 1.0
    # tip the robot forward about its toes: the sole pitches, the sole-frame COG error
    # stays where the world-frame one moves
    env2 = BalanceEnv(action_mode="joint_residual", pushes=None, observation_extras=("sole_tilt", "com_sole"))
    assert list(env2.observation_structure)[-2:] == ["com_sole", "sole_tilt"]
    env2.reset(seed=0)
    env2.push((2.6, 0.0, 0.0))
    s2 = env2.observation_structure
    tilt = []
    for _ in range(25):
        o, *_ = env2.step(np.zeros(env2.action_space.shape))
        tilt.append(o[s2["sole_tilt"]][[1, 3]].copy())
    tilt = np.array(tilt) * 0.1
    assert np.max(np.abs(tilt)) > np.radians(2)  # the soles pitch as the statue tips
    assert np.max(np.abs(o[s2["com_sole"]] - o[s2["com_error"]])) > 0.1  # > 5 mm apart


def _cog_dx_without(a):
    env = BalanceEnv(action_mode="residual", pushes=None, observation_extras="all")
    env.reset(seed=0)
    obs, *_ = env.step(np.zeros(3, np.float32))
    return obs[env.observation_structure["cog_dx"]]


@pytest.mark.parametrize("extras, exc, match", [
    ("some", balance_env.BalanceEnvError, r"unknown observation_extras \['some'\]"),
    (("com_sole", "com_sole"), balance_env.BalanceEnvError, "repeats"),
    (3, balance_env.BalanceEnvError, "observation_extras must be"),
])
def test_bad_observation_extras(extras, exc, match):
    with pytest.raises(exc, match=match):
        BalanceEnv(observation_extras=extras)


@pytest.mark.parametrize("mode", ["joint_offset", "residual_joint_offset", "joint_residual"])
def test_action_filter_keeps_zero_action_exact_and_smooths_the_offsets(mode):
    """With action_filter the offsets reach the servos low-passed at 1 kHz: a zero action
    is still bit for bit what it is without the filter, and a step of the action moves the
    servo targets by 1 − e^(−t/τ) of the offset after t."""
    trajectories = []
    for tau in (0.0, 0.05):
        env = BalanceEnv(action_mode=mode, pushes=None, action_filter=tau)
        env.reset(seed=2)
        env.push((0.5, 0.0, 0.0))
        for _ in range(30):
            env.step(np.zeros(env.action_space.shape))
        trajectories.append(env.sim.data.qpos.copy())
    assert np.array_equal(trajectories[0], trajectories[1])
    env = BalanceEnv(action_mode=mode, pushes=None, action_filter=0.05, control_period=0.05)
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape)
    a[-1] = 1.0  # the last joint's offset: full scale
    env.step(a)
    spec = env.spec_robot
    inner = env.controller.inner
    base = inner.theta_ref[-1] if hasattr(inner, "theta_ref") else env.pattern.sample(env.sim.tick).theta[-1]
    got = env.rollout.last_theta[-1] - base
    want = 0.1 * (1 - (1 - 0.001 / 0.05) ** 50)  # 50 ticks of the discrete filter
    assert np.clip(base + want, spec.lower[-1], spec.upper[-1]) - base == pytest.approx(got, abs=1e-12)
    with pytest.raises(balance_env.BalanceEnvError, match="action_filter"):
        BalanceEnv(action_mode=mode, action_filter=-1.0)


@pytest.mark.parametrize("mode", ["posture_offset", "residual", "gains"])
def test_action_filter_is_refused_where_it_would_do_nothing(mode):
    """Before: accepted and ignored (the posture_offset runs of 2026-12-16 asked for 0.05 s)."""
    with pytest.raises(balance_env.BalanceEnvError, match=f"action_filter=0.05 s applies to .* not '{mode}'"):
        BalanceEnv(action_mode=mode, action_filter=0.05)
    assert BalanceEnv(action_mode=mode, action_filter=0.0).action_filter == 0.0


def test_residual_posture_offset_is_its_two_parts_bit_for_bit():
    """The combined mode is ``residual`` and ``posture_offset`` together: with either part
    zero it walks exactly as the other mode alone with the same numbers, both parts act,
    and extreme actions keep the offset of phase 2's target posture at the scale."""
    rng = np.random.default_rng(4)
    n = balance_env.hoap1().n_joints
    res = rng.choice([-1.0, 1.0], size=(40, 3))
    post = rng.uniform(-1, 1, size=(40, n))

    def walk(mode, actions):
        env = BalanceEnv(pattern="walk", action_mode=mode, pushes=None, joint_offset_scale=0.02,
                         controller="cog_jacobian_robust")
        env.reset(seed=1)
        for a in actions:
            _, _, term, _, _ = env.step(a.astype(np.float32))
            assert not term
        return env.sim.data.qpos.copy()

    zeros3, zerosn = np.zeros((40, 3)), np.zeros((40, n))
    combined_res = walk("residual_posture_offset", np.hstack([res, zerosn]))
    combined_post = walk("residual_posture_offset", np.hstack([zeros3, post]))
    assert np.array_equal(combined_res, walk("residual", res))
    assert np.array_equal(combined_post, walk("posture_offset", post))
    both = walk("residual_posture_offset", np.hstack([res, post]))
    zero = walk("residual_posture_offset", np.hstack([zeros3, zerosn]))
    for q in (combined_res, combined_post, both):
        assert np.max(np.abs(q - zero)) > 1e-5  # each part moves the robot
    assert not np.array_equal(both, combined_res) and not np.array_equal(both, combined_post)
    mode = make_action_mode("residual_posture_offset", n, joint_offset_scale=0.02)
    kw = mode.apply(None, np.ones(3 + n))
    assert set(kw) == {"dx_residual", "posture_offset"}
    assert np.all(kw["dx_residual"] == 5e-5) and np.all(kw["posture_offset"] == 0.02)


def test_posture_offset_keeps_the_soles_flat_where_joint_offset_tilts_them():
    """A constant offset on both ankle rolls: as a raw joint offset it rolls the soles by
    the offset; as a posture offset phase 2 keeps the feet constraints, so the soles stay
    flat (within 0.1 of the offset) and the zero action is still exact (covered above)."""
    tilts = {}
    for mode in ("joint_offset", "posture_offset"):
        env = BalanceEnv(action_mode=mode, pushes=None, observation_extras=("sole_tilt",))
        env.reset(seed=0)
        names = env.spec_robot.joint_names
        a = np.zeros(env.action_space.shape)
        a[[names.index("r_ankle_roll"), names.index("l_ankle_roll")]] = 0.5  # 0.05 rad
        for _ in range(100):
            obs, _, term, _, _ = env.step(a)
            assert not term
        tilts[mode] = np.max(np.abs(obs[env.observation_structure["sole_tilt"]][[0, 2]])) * 0.1
    assert tilts["joint_offset"] > 0.02 and tilts["posture_offset"] < 0.005, tilts
