"""The robot description: everything the controller needs to know about a humanoid,
read from its MJCF and nowhere else.

:class:`RobotSpec` is immutable.  It holds the compiled (possibly completed) model and the
names and indices the controller uses: the actuated joints in order, the trunk, the two
feet and their sole sites, the sole rectangles, the sole force sensors, limits, masses
and a standing posture.  Every simulation or controller gets its own copy of the compiled ``MjModel``
with :meth:`RobotSpec.make_model` (the world may then be perturbed without
touching the controller's nominal model).

:func:`hoap1` is the built-in Fujitsu HOAP-1.  :meth:`RobotSpec.from_mjcf` builds a spec
for any MJCF humanoid given its trunk body and two foot bodies; what the file lacks is
added with documented defaults (:data:`DEFAULT_SERVO`, a floor, sole sites, a
standing posture computed by IK).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np

__all__ = [
    "RobotSpec",
    "RobotSpecError",
    "DEFAULT_SERVO",
    "HOAP1_XML",
    "HOAP1_JOINTS",
    "hoap1",
    "biped25",
    "BIPED25_XML",
]

ASSETS = Path(__file__).resolve().parent / "assets"
HOAP1_XML = ASSETS / "hoap1.xml"

#: HOAP order: right leg 1–6, right arm 1–4, left leg 1–6, left arm 1–4.
HOAP1_JOINTS: tuple[str, ...] = tuple(
    f"{s}_{j}"
    for s, group in (("r", "leg"), ("r", "arm"), ("l", "leg"), ("l", "arm"))
    for j in (
        ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
        if group == "leg"
        else ("shoulder_pitch", "shoulder_roll", "upper_arm_yaw", "elbow")
    )
)

#: Servo added to a hinge that has no actuator (see the HOAP-1 file for the reasoning).
DEFAULT_SERVO: Mapping[str, float] = {"kp": 2000.0, "kv": 8.0, "forcerange": 9.0, "armature": 0.01}

#: Standing posture seed for HOAP-1: knees bent (method.md §5), elbows bent, shoulders
#: 10° off their stops.  The IK moves the hips and ankles so the COG is centred.
HOAP1_STAND_SEED: Mapping[str, float] = {
    "r_hip_pitch": np.deg2rad(-20.0), "r_knee": np.deg2rad(40.0), "r_ankle_pitch": np.deg2rad(-20.0),
    "l_hip_pitch": np.deg2rad(-20.0), "l_knee": np.deg2rad(40.0), "l_ankle_pitch": np.deg2rad(-20.0),
    "r_shoulder_roll": np.deg2rad(-12.0), "l_shoulder_roll": np.deg2rad(12.0),
    "r_elbow": np.deg2rad(-30.0), "l_elbow": np.deg2rad(-30.0),
}


class RobotSpecError(ValueError):
    """An MJCF or an argument does not describe a usable humanoid."""


@dataclasses.dataclass(frozen=True, eq=False)
class RobotSpec:
    """Immutable description of a position-controlled humanoid.

    Build it with :meth:`from_mjcf` or :func:`hoap1`, not directly.  Index arrays are
    in the order of :attr:`joint_names`; side tuples are ``(right, left)``.
    """

    name: str
    template: mujoco.MjModel = dataclasses.field(repr=False)
    trunk: str
    feet: tuple[str, str]
    soles: tuple[str, str]
    joint_names: tuple[str, ...]
    fsr_sensors: tuple[tuple[str, ...], tuple[str, ...]]
    stand_joint_angles: np.ndarray
    # ---- derived, filled by from_mjcf -------------------------------------------------
    qpos_adr: np.ndarray = dataclasses.field(repr=False, default=None)
    dof_adr: np.ndarray = dataclasses.field(repr=False, default=None)
    actuator_ids: np.ndarray = dataclasses.field(repr=False, default=None)
    lower: np.ndarray = dataclasses.field(repr=False, default=None)
    upper: np.ndarray = dataclasses.field(repr=False, default=None)
    leg_joints: tuple[tuple[int, ...], tuple[int, ...]] = dataclasses.field(repr=False, default=None)
    ankle_joints: tuple[tuple[int, ...], tuple[int, ...]] = dataclasses.field(repr=False, default=None)
    root_body_id: int = -1
    trunk_body_id: int = -1
    foot_body_ids: tuple[int, int] = (-1, -1)
    sole_site_ids: tuple[int, int] = (-1, -1)
    sole_half_extents: np.ndarray = dataclasses.field(repr=False, default=None)
    fsr_site_pos: tuple[np.ndarray, np.ndarray] = dataclasses.field(repr=False, default=None)
    fsr_adr: tuple[np.ndarray, np.ndarray] = dataclasses.field(repr=False, default=None)
    fsr_site_ids: tuple[np.ndarray, np.ndarray] = dataclasses.field(repr=False, default=None)
    body_masses: Mapping[str, float] = dataclasses.field(repr=False, default=None)
    total_mass: float = 0.0
    stand_qpos: np.ndarray = dataclasses.field(repr=False, default=None)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_mjcf(
        cls,
        path: str | Path,
        *,
        trunk: str,
        feet: tuple[str, str],
        soles: tuple[str, str] | None = None,
        joint_names: Sequence[str] | None = None,
        stand_seed: Mapping[str, float] | None = None,
        name: str | None = None,
    ) -> RobotSpec:
        """Describe the humanoid in an MJCF file.

        Args:
            path: the MJCF file.
            trunk: the floating-base body (it must carry a free joint).
            feet: (right, left) foot bodies.
            soles: (right, left) sites at the sole centres, on the bottom face; when
                omitted, the site of the foot body at the centre of the bottom face of
                its lowest box geom is used, or one named ``<foot>_sole_site`` is added
                there.
            joint_names: the actuated joints in controller order; default: every hinge
                of the robot in model order.
            stand_seed: joint angles (rad) that seed the standing-posture IK.  When the
                file has a keyframe named ``stand`` it is used as it is.
            name: a label; default the model name.

        Defaults added to an incomplete file: a floor plane (``floor``) when no plane
        exists; a position servo (:data:`DEFAULT_SERVO`) for every listed hinge that has
        no actuator, with ctrlrange equal to the joint range; the 1 ms timestep and the
        ``implicitfast`` integrator are always enforced.
        """
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"MJCF file not found: {path}")
        try:
            mjspec = mujoco.MjSpec.from_file(str(path))
        except Exception as exc:  # mujoco raises ValueError with the parser's message
            raise RobotSpecError(f"cannot parse MJCF {path}: {exc}") from exc
        return cls._from_mjspec(mjspec, trunk=trunk, feet=feet, soles=soles,
                                joint_names=joint_names, stand_seed=stand_seed, name=name)

    @classmethod
    def _from_mjspec(cls, mjspec, *, trunk, feet, soles, joint_names, stand_seed, name):
        if not isinstance(feet, (tuple, list)) or len(feet) != 2:
            raise RobotSpecError(f"feet must be a (right, left) pair of body names, got {feet!r}")
        body_names = [b.name for b in mjspec.bodies]
        for b in (trunk, *feet):
            if b not in body_names:
                raise RobotSpecError(
                    f"body {b!r} not in the MJCF; bodies are: {', '.join(n for n in body_names if n)}")
        mjspec.option.timestep = 0.001
        mjspec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST

        # floor
        if not any(g.type == mujoco.mjtGeom.mjGEOM_PLANE for g in mjspec.geoms):
            mjspec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
                                      size=[5, 5, 0.05], contype=1, conaffinity=1)

        model0 = _compile(mjspec)
        tid = mujoco.mj_name2id(model0, mujoco.mjtObj.mjOBJ_BODY, trunk)
        if model0.body_jntnum[tid] < 1 or model0.jnt_type[model0.body_jntadr[tid]] != mujoco.mjtJoint.mjJNT_FREE:
            raise RobotSpecError(f"trunk body {trunk!r} must carry a free joint (the floating base)")

        # joints
        robot_hinges = [model0.joint(j).name for j in range(model0.njnt)
                        if model0.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
                        and model0.body_rootid[model0.jnt_bodyid[j]] == model0.body_rootid[tid]]
        if joint_names is None:
            joint_names = robot_hinges
        joint_names = tuple(joint_names)
        unknown = [j for j in joint_names if j not in robot_hinges]
        if unknown:
            raise RobotSpecError(f"joints {unknown} are not hinges of the robot; hinges are {robot_hinges}")
        if len(set(joint_names)) != len(joint_names):
            raise RobotSpecError(f"joint_names has duplicates: {joint_names}")

        # servos for hinges that have none
        actuated = {a.target for a in mjspec.actuators}
        for j in joint_names:
            js = mjspec.joint(j)
            if j in actuated:
                continue
            if not js.limited and js.range[0] == js.range[1]:
                raise RobotSpecError(f"joint {j!r} has no range; a position servo needs one")
            act = mjspec.add_actuator(name=j, target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=DEFAULT_SERVO["kp"], kv=DEFAULT_SERVO["kv"])
            act.inheritrange = 1.0  # ctrlrange = the joint's range (in the file's angle unit)
            act.forcerange = [-DEFAULT_SERVO["forcerange"], DEFAULT_SERVO["forcerange"]]
            act.forcelimited = 1
            if js.armature == 0:
                js.armature = DEFAULT_SERVO["armature"]

        # sole sites
        if soles is None:
            soles = []
            for f in feet:
                fid = mujoco.mj_name2id(model0, mujoco.mjtObj.mjOBJ_BODY, f)
                pos = _sole_centre(model0, fid)
                existing = [model0.site(i).name for i in range(model0.nsite)
                            if model0.site_bodyid[i] == fid and np.linalg.norm(model0.site_pos[i] - pos) < 1e-4
                            and model0.site(i).name]
                site_name = existing[0] if existing else f"{f}_sole_site"
                if not existing:
                    mjspec.body(f).add_site(name=site_name, pos=pos)
                soles.append(site_name)
            soles = tuple(soles)
        model = _compile(mjspec)
        for s in soles:
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) < 0:
                raise RobotSpecError(f"sole site {s!r} not in the MJCF")

        # sole force sensors: touch sensors whose site is on the foot body
        fsr = []
        for f in feet:
            fid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f)
            names = tuple(model.sensor(i).name for i in range(model.nsensor)
                          if model.sensor_type[i] == mujoco.mjtSensor.mjSENS_TOUCH
                          and model.site_bodyid[model.sensor_objid[i]] == fid)
            fsr.append(names)

        stand = None
        key_names = [model.key(k).name for k in range(model.nkey)]
        if "stand" in key_names:
            stand = model.key("stand").qpos.copy()
        spec = cls(
            name=name or model.names[: model.names.index(b"\0")].decode() or "robot",
            template=model, trunk=trunk, feet=tuple(feet), soles=tuple(soles), joint_names=joint_names,
            fsr_sensors=tuple(fsr), stand_joint_angles=np.zeros(len(joint_names)),
        )
        spec = spec._derive(model)
        if stand is None:
            from .posture import standing_posture

            seed = np.zeros(len(joint_names))
            for j, v in (stand_seed or {}).items():
                if j not in joint_names:
                    raise RobotSpecError(f"stand_seed names {j!r}, not one of {joint_names}")
                seed[joint_names.index(j)] = v
            stand = standing_posture(spec, seed).qpos
        object.__setattr__(spec, "stand_qpos", np.asarray(stand, dtype=float))
        object.__setattr__(spec, "stand_joint_angles", spec.stand_qpos[spec.qpos_adr].copy())
        _freeze(spec)
        return spec

    def _derive(self, model: mujoco.MjModel) -> RobotSpec:
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joint_names]
        act_of_joint = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)
                        if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}
        missing = [self.joint_names[k] for k, j in enumerate(jid) if j not in act_of_joint]
        if missing:
            raise RobotSpecError(f"joints {missing} have no joint actuator")
        trunk_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, self.trunk)
        foot_ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f) for f in self.feet)
        sole_ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in self.soles)
        dof_adr = np.array([model.jnt_dofadr[j] for j in jid])

        def chain(body):
            joints = []
            while body != trunk_id and body > 0:
                for j in range(model.body_jntadr[body], model.body_jntadr[body] + model.body_jntnum[body]):
                    if j in jid:
                        joints.append(jid.index(j))
                body = model.body_parentid[body]
            return tuple(sorted(joints))

        legs = tuple(chain(f) for f in foot_ids)
        for side, leg in zip(("right", "left"), legs):
            if len(leg) < 6:
                raise RobotSpecError(f"the {side} leg has {len(leg)} actuated joints; need 6 for a foot pose")
        # ankles: the two leg joints nearest the foot (largest dof address in the chain)
        ankles = tuple(tuple(sorted(sorted(leg, key=lambda k: dof_adr[k])[-2:])) for leg in legs)

        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        half = []
        fsr_pos, fsr_adr, fsr_sites = [], [], []
        for f, fsr in zip(foot_ids, self.fsr_sensors):
            half.append(_sole_half_extents(model, f))
            sites = [model.sensor_objid[model.sensor(n).id] for n in fsr]
            fsr_pos.append(np.array([model.site_pos[s] for s in sites]).reshape(-1, 3))
            fsr_adr.append(np.array([model.sensor_adr[model.sensor(n).id] for n in fsr], dtype=int))
            fsr_sites.append(np.array([model.sensor_objid[model.sensor(n).id] for n in fsr], dtype=int))
        masses = {model.body(b).name: float(model.body_mass[b]) for b in range(1, model.nbody)}
        for k, v in dict(
            qpos_adr=np.array([model.jnt_qposadr[j] for j in jid]),
            dof_adr=dof_adr,
            actuator_ids=np.array([act_of_joint[j] for j in jid]),
            lower=np.array([model.jnt_range[j, 0] for j in jid]),
            upper=np.array([model.jnt_range[j, 1] for j in jid]),
            leg_joints=legs,
            ankle_joints=ankles,
            root_body_id=int(model.body_rootid[trunk_id]),
            trunk_body_id=int(trunk_id),
            foot_body_ids=foot_ids,
            sole_site_ids=sole_ids,
            sole_half_extents=np.array(half),
            fsr_site_pos=tuple(fsr_pos),
            fsr_adr=tuple(fsr_adr),
            fsr_site_ids=tuple(fsr_sites),
            body_masses=masses,
            total_mass=float(model.body_subtreemass[model.body_rootid[trunk_id]]),
        ).items():
            object.__setattr__(self, k, v)
        return self

    # ------------------------------------------------------------------ use
    @functools.cached_property
    def free_qpos_adr(self) -> int:
        """Address in ``qpos`` of the floating base's free joint (position xyz, then quaternion wxyz)."""
        m = self.template
        return int(m.jnt_qposadr[m.body_jntadr[self.root_body_id]])

    @functools.cached_property
    def free_dof_adr(self) -> int:
        """Address in ``qvel`` of the floating base's free joint (linear, then angular velocity)."""
        m = self.template
        return int(m.jnt_dofadr[m.body_jntadr[self.root_body_id]])

    @functools.cached_property
    def stand_trunk_height(self) -> float:
        """Height (m) of the trunk body's origin in the standing posture: the fall rule's reference."""
        data = mujoco.MjData(self.template)
        data.qpos[:] = self.stand_qpos
        mujoco.mj_kinematics(self.template, data)
        return float(data.xpos[self.trunk_body_id, 2])

    @functools.cached_property
    def index_cache(self) -> _Index:
        """Index expressions for reading this robot's state out of ``MjData`` fast."""
        m = self.template
        fj = m.body_jntadr[self.trunk_body_id]
        qa, da = int(m.jnt_qposadr[fj]), int(m.jnt_dofadr[fj])
        return _Index(_as_index(self.qpos_adr), _as_index(self.dof_adr), np.array(self.sole_site_ids),
                      slice(qa + 3, qa + 7), slice(da + 3, da + 6))

    @functools.cached_property
    def measure_index(self):
        """What :func:`balance_env.sensors.measure` needs of this robot, precomputed."""
        from .sensors import measure_index

        return measure_index(self)

    @functools.cached_property
    def fsr_all(self) -> tuple[np.ndarray, np.ndarray, int]:
        """(sensordata addresses, site ids, number on the right sole) of all sole sensors."""
        return (np.concatenate(self.fsr_adr).astype(int), np.concatenate(self.fsr_site_ids).astype(int),
                int(self.fsr_adr[0].size))

    def make_model(self) -> mujoco.MjModel:
        """A fresh ``MjModel`` of this robot (the caller may modify it)."""
        return copy.deepcopy(self.template)

    @functools.cached_property
    def nominal_model(self) -> mujoco.MjModel:
        """A shared ``MjModel`` for read-only use (controllers' nominal model)."""
        return self.make_model()

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def joint_index(self, names: Sequence[str]) -> np.ndarray:
        """Indices into :attr:`joint_names` of the given joints (a clear error if unknown)."""
        bad = [n for n in names if n not in self.joint_names]
        if bad:
            raise RobotSpecError(f"unknown joints {bad}; joints are {list(self.joint_names)}")
        return np.array([self.joint_names.index(n) for n in names], dtype=int)

    def joint_group(self, group: str) -> np.ndarray:
        """Joint indices of a named group: ``whole_body``, ``legs``, ``ankles``, ``arms``."""
        n = self.n_joints
        legs = sorted(set(self.leg_joints[0]) | set(self.leg_joints[1]))
        if group == "whole_body":
            return np.arange(n)
        if group == "legs":
            return np.array(legs, dtype=int)
        if group == "ankles":
            return np.array(sorted(self.ankle_joints[0] + self.ankle_joints[1]), dtype=int)
        if group == "arms":
            return np.array([k for k in range(n) if k not in legs], dtype=int)
        raise RobotSpecError(f"unknown joint group {group!r}; groups are whole_body, legs, ankles, arms")


class _Index(NamedTuple):
    qpos: object
    dof: object
    soles: np.ndarray
    quat: slice
    angvel: slice


def _as_index(adr: np.ndarray):
    """A fancy index that copies (numpy arrays of addresses are kept as arrays: a basic
    slice would return a view)."""
    return np.asarray(adr, dtype=int)


def _freeze(spec: RobotSpec) -> None:
    for f in dataclasses.fields(spec):
        v = getattr(spec, f.name)
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
        elif isinstance(v, tuple):
            for x in v:
                if isinstance(x, np.ndarray):
                    x.setflags(write=False)


def _compile(mjspec) -> mujoco.MjModel:
    try:
        return mjspec.compile()
    except Exception as exc:
        raise RobotSpecError(f"MJCF does not compile: {exc}") from exc


def _foot_boxes(model: mujoco.MjModel, foot_id: int):
    return [g for g in range(model.ngeom)
            if model.geom_bodyid[g] == foot_id and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]


def _sole_centre(model: mujoco.MjModel, foot_id: int) -> np.ndarray:
    """Centre of the bottom face of the foot's lowest box geom, in the foot frame."""
    boxes = _foot_boxes(model, foot_id)
    if not boxes:
        raise RobotSpecError(
            f"foot body {model.body(foot_id).name!r} has no box geom; give its sole site explicitly")
    g = min(boxes, key=lambda g: model.geom_pos[g][2] - model.geom_size[g][2])
    return np.array([model.geom_pos[g][0], model.geom_pos[g][1], model.geom_pos[g][2] - model.geom_size[g][2]])


def _sole_half_extents(model: mujoco.MjModel, foot_id: int) -> np.ndarray:
    """Half length (x) and half width (y) of the sole rectangle: the lowest box of the
    foot (its sides aligned with the foot frame)."""
    boxes = _foot_boxes(model, foot_id)
    if not boxes:
        raise RobotSpecError(f"foot body {model.body(foot_id).name!r} has no box geom for a sole")
    g = min(boxes, key=lambda g: model.geom_pos[g][2] - model.geom_size[g][2])
    return model.geom_size[g][:2].copy()


@functools.cache
def hoap1() -> RobotSpec:
    """The built-in Fujitsu HOAP-1 (``assets/hoap1.xml``), joints in HOAP order."""
    return RobotSpec.from_mjcf(
        HOAP1_XML,
        trunk="trunk",
        feet=("r_foot", "l_foot"),
        soles=("r_sole", "l_sole"),
        joint_names=HOAP1_JOINTS,
        stand_seed=HOAP1_STAND_SEED,
        name="HOAP-1",
    )


BIPED25_XML = ASSETS / "biped25.xml"


@functools.cache
def biped25() -> RobotSpec:
    """The second robot (``assets/biped25.xml``): a HOAP-2-like 25-DOF humanoid with a
    waist, a neck, wrists and roll–pitch–yaw hips, described by its MJCF alone (sole
    sites, arm servos, floor and standing posture are added by :meth:`RobotSpec.from_mjcf`)."""
    return RobotSpec.from_mjcf(BIPED25_XML, trunk="pelvis", feet=("right_foot", "left_foot"), name="biped25")
