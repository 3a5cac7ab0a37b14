"""Issue 11 §3: a humanoid MJCF as public model collections ship them (assets/strider.xml)
builds by body names alone and stands under the pure method."""

import mujoco
import numpy as np
import pytest

from balance_env.controllers import make_controller
from balance_env.mjcf import DEFAULT_SERVO, from_mjcf, is_position_servo
from balance_env.pattern import standing_pattern
from balance_env.posture import default_seed, knee_joints
from balance_env.robot import STRIDER_XML, RobotSpec, RobotSpecError, strider
from balance_env.rollout import Rollout
from balance_env.sensors import measured_zmp
from balance_env.sim import Push, Simulation
from balance_env.walking import walking_pattern

FEET = ("foot_right", "foot_left")


@pytest.fixture(scope="module")
def raw():
    """The file as MuJoCo reads it, before the builder completes it."""
    return mujoco.MjModel.from_xml_path(str(STRIDER_XML))


@pytest.fixture(scope="module")
def robot():
    return strider()


def _hinges(m):
    return [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]


def test_the_file_is_of_the_kind_the_issue_describes(raw):
    hinges = _hinges(raw)
    assert raw.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE and raw.body(raw.jnt_bodyid[0]).name == "pelvis"
    assert raw.body(raw.body_parentid[raw.body("torso").id]).name == "pelvis"
    assert raw.nmesh > 0 and any(raw.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH for g in range(raw.ngeom))
    unranged = [raw.joint(j).name for j in hinges if not raw.jnt_limited[j]]
    assert {"hip_yaw_right", "waist_yaw", "shoulder_pitch_left"} <= set(unranged)
    knee = raw.joint("knee_right").id
    assert raw.jnt_range[knee, 0] < 0.0 < raw.jnt_range[knee, 1]  # not one-sided: no bend from the range
    assert np.all(raw.qpos0[raw.jnt_qposadr[hinges]] == 0.0)  # straight legs at qpos0
    assert raw.nsite == 0 and raw.nsensor == 0 and raw.nkey == 0
    assert not any(raw.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE for g in range(raw.ngeom))
    for f in FEET:  # the sole box: a mass-less collision geom, the mass is in the visual mesh
        boxes = [g for g in range(raw.ngeom) if raw.geom_bodyid[g] == raw.body(f).id
                 and raw.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
        assert len(boxes) == 1 and raw.geom_contype[boxes[0]] and raw.geom_group[boxes[0]] == 3
        assert raw.body_mass[raw.body(f).id] > 0.1
    # its own actuators: soft position servos and general ones, with force ranges
    assert raw.nu == len(hinges)
    assert all(is_position_servo(raw, a) and raw.actuator_forcelimited[a] for a in range(raw.nu))
    assert np.max(raw.actuator_gainprm[:, 0]) <= 250.0 < DEFAULT_SERVO["kp"]


def test_builds_by_body_names_alone(raw, robot):
    s = from_mjcf(STRIDER_XML, trunk="pelvis", feet=FEET)
    assert isinstance(s, RobotSpec) and s.name == "strider"
    assert s.joint_names == tuple(raw.joint(j).name for j in _hinges(raw))
    np.testing.assert_array_equal(s.stand_qpos, robot.stand_qpos)
    assert s.total_mass == pytest.approx(raw.body_subtreemass[raw.body("pelvis").id])
    assert s.soles == ("foot_right_sole_site", "foot_left_sole_site")
    assert [len(f) for f in s.fsr_sensors] == [4, 4]
    np.testing.assert_allclose(s.sole_half_extents, [[0.056, 0.034]] * 2)
    for leg, side in zip(s.leg_joints, ("right", "left")):
        assert {s.joint_names[k] for k in leg} == {f"{j}_{side}" for j in
                                                     ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch",
                                                      "ankle_roll")}
    assert RobotSpec.from_mjcf is from_mjcf
    m = s.template
    assert m.opt.timestep == 0.001 and any(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE for g in range(m.ngeom))


def test_own_actuators_become_the_project_servos_in_place(raw, robot):
    m = robot.template
    assert m.nu == raw.nu and [m.actuator(a).name for a in range(m.nu)] == [raw.actuator(a).name
                                                                           for a in range(raw.nu)]
    for k, a in enumerate(robot.actuator_ids):
        assert is_position_servo(m, a)
        assert m.actuator_gainprm[a, 0] == DEFAULT_SERVO["kp"] and m.actuator_biasprm[a, 2] == -DEFAULT_SERVO["kv"]
        np.testing.assert_array_equal(m.actuator_forcerange[a], raw.actuator_forcerange[a])  # the motor's limit
        np.testing.assert_allclose(m.actuator_ctrlrange[a], [robot.lower[k], robot.upper[k]])
    k = robot.joint_index(["hip_yaw_right", "waist_yaw", "knee_left"])
    np.testing.assert_allclose(robot.lower[k], [-0.8, -np.pi, -0.1])  # ctrlrange, one turn, range
    np.testing.assert_allclose(robot.upper[k], [0.8, np.pi, 2.5])


def test_hinges_without_range_or_actuator_get_a_servo(tmp_path):
    text = STRIDER_XML.read_text()
    text = text[: text.index("<actuator>")] + "</mujoco>\n"
    p = tmp_path / "noactuators.xml"
    p.write_text(text)
    s = from_mjcf(p, trunk="pelvis", feet=FEET)
    m = s.template
    assert m.nu == s.n_joints
    k = s.joint_index(["waist_yaw", "hip_yaw_left", "knee_right"])
    np.testing.assert_allclose(m.actuator_ctrlrange[s.actuator_ids[k]], [[-np.pi, np.pi], [-np.pi, np.pi],
                                                                         [-0.1, 2.5]])
    assert np.all(m.actuator_forcerange[s.actuator_ids] == [-DEFAULT_SERVO["forcerange"],
                                                            DEFAULT_SERVO["forcerange"]])


def test_standing_posture_found_without_a_seed(robot):
    knees = knee_joints(robot)
    assert {robot.joint_names[k]: v for k, v in knees.items()} == {"knee_right": 1.0, "knee_left": 1.0}
    seed = default_seed(robot)
    assert np.all(seed[list(knees)] == np.deg2rad(25.0)) and np.count_nonzero(seed) == 2
    m = robot.nominal_model
    d = mujoco.MjData(m)
    d.qpos[:] = robot.stand_qpos
    mujoco.mj_forward(m, d)
    tol = 1e-6  # the IK's acceptance (m, rad)
    for sid in robot.sole_site_ids:  # flat on the floor
        assert abs(d.site_xpos[sid, 2]) < tol
        np.testing.assert_allclose(d.site_xmat[sid].reshape(3, 3), np.eye(3), atol=tol)
    centre = d.site_xpos[list(robot.sole_site_ids), :2].mean(axis=0)
    np.testing.assert_allclose(d.subtree_com[robot.root_body_id, :2], centre, atol=tol)
    q = robot.stand_joint_angles
    assert np.all(np.minimum(q - robot.lower, robot.upper - q) >= np.deg2rad(10.0) - 1e-9)
    assert np.all(q[robot.joint_index(["knee_right", "knee_left"])] > np.deg2rad(15.0))  # out of the singularity


@pytest.mark.parametrize("impulse", [None, (0.6, 0.3, 0.0)], ids=["still", "tiny-push"])
def test_stands_5s_under_the_pure_method(robot, impulse):
    sim = Simulation(robot)
    ro = Rollout(sim, make_controller("cog_jacobian", robot), standing_pattern(robot))
    if impulse is not None:
        ro.schedule(Push(1.0, impulse))
    ro.reset()
    forces, coms = [], []

    def on_check(r, status):
        forces.append(measured_zmp(robot, r.sim.model, r.sim.data)[1].sum())
        coms.append(status.meas.com[:2].copy())

    res = ro.run(5.0, on_check=on_check)
    assert not res.fell and not res.unstable and res.time == pytest.approx(5.0)
    coms = np.array(coms)
    sway = np.max(np.linalg.norm(coms - coms[0], axis=1))
    assert sway < 0.01 and (impulse is None or sway > 5e-4)  # the push moved it, and it recovered
    assert np.linalg.norm(coms[-1] - coms[0]) < 1e-3  # back where it stood
    # the sole sensors the builder added carry the robot's weight
    assert np.median(forces) == pytest.approx(robot.total_mass * 9.81, rel=0.02)


@pytest.mark.parametrize(
    "kwargs, named, listed",
    [
        (dict(trunk="pelvis", feet=("foot_right", "left_foot")), "'left_foot'", "foot_left"),
        (dict(trunk="base_link", feet=FEET), "'base_link'", "pelvis"),
        (dict(trunk="pelvis", feet=FEET, soles=("sole_r", "sole_l")), "'sole_r'", "foot_left_fsr_fr"),
    ],
)
def test_wrong_names_are_named_with_what_exists(kwargs, named, listed):
    with pytest.raises(RobotSpecError) as err:
        from_mjcf(STRIDER_XML, **kwargs)
    assert named in str(err.value) and listed in str(err.value)


def test_a_trunk_without_free_joint_or_a_foot_without_sole_is_refused():
    with pytest.raises(RobotSpecError, match="'torso' must carry a free joint"):
        from_mjcf(STRIDER_XML, trunk="torso", feet=FEET)
    with pytest.raises(RobotSpecError, match="'ankle_link_right' has no box geom for a sole"):
        from_mjcf(STRIDER_XML, trunk="pelvis", feet=("ankle_link_right", "foot_left"))


def test_a_torque_motor_is_replaced_keeping_its_limit_and_two_actuators_are_refused(tmp_path):
    text = STRIDER_XML.read_text()
    knee = '<position class="leg_servo" name="knee_right" joint="knee_right" ctrlrange="-0.1 2.5"/>'
    assert knee in text
    p = tmp_path / "motor.xml"
    p.write_text(text.replace(knee, '<motor name="knee_right" joint="knee_right" gear="2" forcerange="-7 7"/>'))
    s = from_mjcf(p, trunk="pelvis", feet=FEET)
    m, a = s.template, s.actuator_ids[s.joint_index(["knee_right"])[0]]
    assert m.actuator(a).name == "knee_right" and is_position_servo(m, a)
    assert m.actuator_gear[a, 0] == 1.0 and m.actuator_gainprm[a, 0] == DEFAULT_SERVO["kp"]
    np.testing.assert_array_equal(m.actuator_forcerange[a], [-7.0, 7.0])
    np.testing.assert_allclose(m.actuator_ctrlrange[a], [-0.1, 2.5])
    p.write_text(text.replace(knee, knee + '<motor name="knee_right_2" joint="knee_right"/>'))
    with pytest.raises(RobotSpecError, match="joint 'knee_right' has 2 actuators"):
        from_mjcf(p, trunk="pelvis", feet=FEET)


def test_walks_the_default_walk_under_the_pure_method(robot):
    pattern = walking_pattern(robot)  # 10 steps of 4 cm: 0.36 m
    ro = Rollout(Simulation(robot), make_controller("cog_jacobian", robot), pattern)
    ro.reset()
    res = ro.run(len(pattern) * pattern.dt)
    assert not res.fell and not res.unstable
    x = ro.sim.data.xpos[robot.trunk_body_id, 0] - robot.stand_qpos[robot.free_qpos_adr]
    assert x == pytest.approx(0.36, abs=0.03)
