"""Issue 2: the HOAP-1 model and the robot description."""

import mujoco
import numpy as np
import pytest

from balance_env.robot import HOAP1_JOINTS, HOAP1_XML, RobotSpec, RobotSpecError, hoap1
from balance_env.sensors import measured_zmp
from balance_env.sim import Simulation, fallen

from .conftest import tilt_deg

# method.md §5, degrees
TABLE_LIMITS = {
    "r_hip_yaw": (-90, 30), "l_hip_yaw": (-30, 90),
    "r_hip_roll": (-30, 20), "l_hip_roll": (-20, 30),
    "hip_pitch": (-115, 70), "knee": (0, 120), "ankle_pitch": (-60, 60), "ankle_roll": (-18, 18),
    "shoulder_pitch": (-90, 150), "r_shoulder_roll": (-95, 0), "l_shoulder_roll": (0, 95),
    "upper_arm_yaw": (-90, 90), "elbow": (-90, 1),
}
TABLE_MASSES = {"thigh": 0.717, "shank": 0.286, "foot": 0.321, "upper_arm": 0.314, "forearm": 0.121}
AXES = {"yaw": [0, 0, 1], "roll": [1, 0, 0], "pitch": [0, 1, 0], "knee": [0, 1, 0], "elbow": [0, 1, 0]}


def _limit(name):
    if name in TABLE_LIMITS:
        return TABLE_LIMITS[name]
    return TABLE_LIMITS[name[2:]]


def test_model_loads_with_hoap_joints(spec):
    m = mujoco.MjModel.from_xml_path(str(HOAP1_XML))
    hinges = [m.joint(j).name for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE]
    assert tuple(hinges) == HOAP1_JOINTS and len(hinges) == 20
    assert m.nu == 20
    for a in range(m.nu):
        assert m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT
        assert m.joint(m.actuator_trnid[a, 0]).name == HOAP1_JOINTS[a]
        assert m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE  # a position servo
        np.testing.assert_allclose(m.actuator_ctrlrange[a], m.jnt_range[m.actuator_trnid[a, 0]], atol=1e-12)
    assert m.opt.timestep == 0.001


def test_joint_axes_and_limits_match_the_table(spec):
    m = spec.make_model()
    for k, name in enumerate(spec.joint_names):
        lo, hi = np.deg2rad(_limit(name))
        assert spec.lower[k] == pytest.approx(lo, abs=1e-6), name
        assert spec.upper[k] == pytest.approx(hi, abs=1e-6), name
        key = next(a for a in AXES if a in name)
        np.testing.assert_array_equal(m.jnt_axis[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)], AXES[key])


def test_mass_height_and_links(spec):
    m = spec.make_model()
    assert spec.total_mass == pytest.approx(6.5, abs=0.065)
    for side in "rl":
        for link, mass in TABLE_MASSES.items():
            assert spec.body_masses[f"{side}_{link}"] == pytest.approx(mass, abs=1e-9)
    # height with straight legs (zero pose), sole on the floor
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    sole_z = d.site_xpos[spec.sole_site_ids[0], 2]
    top = max(d.geom_xpos[g, 2] + m.geom_rbound[g] for g in range(m.ngeom)
              if m.geom_bodyid[g] != 0 and m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE)
    assert top - sole_z == pytest.approx(0.48, abs=0.01)
    for b in range(1, m.nbody):
        i = m.body_inertia[b]
        assert np.all(i > 0), m.body(b).name
        assert i[0] + i[1] >= i[2] and i[1] + i[2] >= i[0] and i[0] + i[2] >= i[1], m.body(b).name


def test_soles_sensors_and_contacts(spec):
    m = spec.make_model()
    for k in range(2):
        hx, hy = spec.sole_half_extents[k]
        assert 2 * hx == pytest.approx(0.095, abs=0.005) and 2 * hy == pytest.approx(0.065, abs=0.005)
        assert len(spec.fsr_sensors[k]) == 4
        corners = np.abs(spec.fsr_site_pos[k][:, :2])
        np.testing.assert_allclose(corners, np.tile([hx, hy], (4, 1)), atol=1e-9)
    names = {m.sensor(i).name for i in range(m.nsensor)}
    assert {"imu_gyro", "imu_accel", "imu_quat"} <= names
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    robot_geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] != 0]

    def collide(a, b):
        return bool(m.geom_contype[a] & m.geom_conaffinity[b] or m.geom_contype[b] & m.geom_conaffinity[a])

    assert all(collide(g, floor) for g in robot_geoms)
    assert not any(collide(a, b) for a in robot_geoms for b in robot_geoms)


def test_standing_posture(spec):
    q = spec.stand_joint_angles
    margin = np.minimum(q - spec.lower, spec.upper - q)
    assert np.all(margin >= np.deg2rad(10.0) - 1e-9)
    knees = spec.joint_index(["r_knee", "l_knee"])
    assert np.all(q[knees] > np.deg2rad(30))
    m = spec.make_model()
    d = mujoco.MjData(m)
    d.qpos[:] = spec.stand_qpos
    mujoco.mj_forward(m, d)
    soles = d.site_xpos[list(spec.sole_site_ids)]
    np.testing.assert_allclose(soles[:, 2], 0.0, atol=1e-9)
    for s in spec.sole_site_ids:
        assert tilt_deg(d.site_xmat[s].reshape(3, 3)) < 1e-6
    com = d.subtree_com[spec.root_body_id]
    np.testing.assert_allclose(com[:2], soles[:, :2].mean(axis=0), atol=1e-8)


def test_stands_on_servos_alone_for_10s(spec):
    sim = Simulation(spec)
    m0 = sim.measure()
    for _ in range(10000):
        sim.step(spec.stand_joint_angles)
    m1 = sim.measure()
    assert not fallen(spec, sim.model, sim.data, spec.stand_qpos[2])
    assert np.max(np.linalg.norm(m1.sole_pos[:, :2] - m0.sole_pos[:, :2], axis=1)) < 1e-3
    assert np.linalg.norm(m1.com - m0.com) < 2e-3
    # sole sensors: weight, and ZMP under the COG
    zmp, total = measured_zmp(spec, sim.model, sim.data)
    assert total.sum() == pytest.approx(spec.total_mass * 9.81, rel=0.02)
    assert np.linalg.norm(zmp[:2] - m1.com[:2]) < 5e-3


def test_spec_from_names_alone_equals_builtin(spec):
    s2 = RobotSpec.from_mjcf(HOAP1_XML, trunk="trunk", feet=("r_foot", "l_foot"))
    assert s2.joint_names == spec.joint_names
    assert s2.body_masses == spec.body_masses
    assert s2.soles == spec.soles and s2.feet == spec.feet
    np.testing.assert_array_equal(s2.lower, spec.lower)
    np.testing.assert_array_equal(s2.stand_qpos, spec.stand_qpos)  # the file's 'stand' key
    assert s2.leg_joints == spec.leg_joints and s2.ankle_joints == spec.ankle_joints


def test_standing_posture_computed_when_missing(tmp_path, spec):
    text = HOAP1_XML.read_text()
    text = text[: text.index("<keyframe>")] + "</mujoco>\n"
    p = tmp_path / "nokey.xml"
    p.write_text(text)
    s2 = RobotSpec.from_mjcf(p, trunk="trunk", feet=("r_foot", "l_foot"))
    q = s2.stand_joint_angles
    assert np.all(np.minimum(q - s2.lower, s2.upper - q) >= np.deg2rad(10.0) - 1e-9)
    assert np.all(q[s2.joint_index(["r_knee", "l_knee"])] > np.deg2rad(10.0))


def test_defaults_added_to_a_bare_mjcf(tmp_path):
    text = HOAP1_XML.read_text()
    text = text[: text.index("<keyframe>")] + "</mujoco>\n"
    text = text[: text.index("<actuator>")] + text[text.index("</actuator>") + len("</actuator>"):]
    text = text.replace('<geom name="floor"', '<geom name="notfloor" type="box" size="0.01 0.01 0.01" pos="3 3 1"'
                        ' contype="0" conaffinity="0"/><!--')
    text = text.replace('material="grid" contype="1" conaffinity="1"/>', '-->', 1)
    for side in "rl":
        text = text.replace(f'<site name="{side}_sole" pos="0 0 -0.040"/>', "")
    p = tmp_path / "bare.xml"
    p.write_text(text)
    s2 = RobotSpec.from_mjcf(p, trunk="trunk", feet=("r_foot", "l_foot"))
    m = s2.make_model()
    assert m.nu == 20
    assert any(m.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE for g in range(m.ngeom))
    np.testing.assert_allclose(m.actuator_ctrlrange[s2.actuator_ids], np.c_[s2.lower, s2.upper], atol=1e-12)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    ref = hoap1()
    m0 = ref.make_model()
    d0 = mujoco.MjData(m0)
    mujoco.mj_forward(m0, d0)
    np.testing.assert_allclose(d.site_xpos[s2.sole_site_ids[0]], d0.site_xpos[ref.sole_site_ids[0]], atol=1e-12)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(trunk="nope", feet=("r_foot", "l_foot")), "body 'nope' not in the MJCF"),
        (dict(trunk="trunk", feet=("r_foot",)), "feet must be a"),
        (dict(trunk="r_thigh", feet=("r_foot", "l_foot")), "must carry a free joint"),
        (dict(trunk="trunk", feet=("r_foot", "l_foot"), joint_names=["r_knee", "bogus"]), "bogus"),
        (dict(trunk="trunk", feet=("r_foot", "l_foot"), soles=("r_sole", "nosite")), "nosite"),
    ],
)
def test_spec_errors_name_the_bad_value(kwargs, match):
    with pytest.raises(RobotSpecError, match=match):
        RobotSpec.from_mjcf(HOAP1_XML, **kwargs)


def test_missing_and_corrupt_files(tmp_path):
    with pytest.raises(FileNotFoundError, match="nothere.xml"):
        RobotSpec.from_mjcf(tmp_path / "nothere.xml", trunk="trunk", feet=("a", "b"))
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(RobotSpecError, match="cannot parse"):
        RobotSpec.from_mjcf(bad, trunk="trunk", feet=("a", "b"))


def test_spec_is_immutable(spec):
    import dataclasses

    with pytest.raises(dataclasses.FrozenInstanceError):
        spec.name = "x"
    with pytest.raises(ValueError):
        spec.lower[0] = 0.0
    m = spec.make_model()
    m.body_mass[1] = 99.0
    assert spec.make_model().body_mass[1] != 99.0
