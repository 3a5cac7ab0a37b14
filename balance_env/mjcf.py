"""The MJCF builder: a :class:`~balance_env.robot_spec.RobotSpec` from a humanoid's MJCF
file, given its trunk body and two foot bodies.

What the file lacks is added with documented defaults, so that files written for other
purposes (e.g. humanoids as public model collections ship them) build by body names
alone:

* a floor plane (``floor``) when no plane exists; the 1 ms timestep and the
  ``implicitfast`` integrator are always enforced;
* servos (see :func:`from_mjcf`): every listed hinge is given the project's stiff
  joint position servo (the balancer commands joint angles);
* a hinge without a ``range`` gets the controller limits of its servo's ``ctrlrange``,
  or ±π (one turn) when that has none either;
* a site at the centre of the bottom face of each foot's sole box (the lowest
  colliding box of the foot body) when no sole site is given;
* four touch sensors at the corners of each sole when the foot has none (the sole
  force sensors that the ZMP is measured with, as HOAP's);
* a standing posture by IK (:mod:`.posture`) when the file has no ``stand`` keyframe.

This module sits above the standing-posture IK, which itself works on a
:class:`RobotSpec`; ``RobotSpec.from_mjcf`` is this module's :func:`from_mjcf`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import mujoco
import numpy as np

from .constants import TICK
from .errors import BalanceEnvFileError
from .posture import standing_posture
from .robot_spec import RobotSpec, RobotSpecError, freeze

__all__ = ["DEFAULT_SERVO", "FSR_SITE_RADIUS", "from_mjcf", "from_mjspec", "is_position_servo"]

#: Servo added to a hinge that has no position servo (see the HOAP-1 file for the reasoning).
DEFAULT_SERVO: Mapping[str, float] = {"kp": 2000.0, "kv": 8.0, "forcerange": 9.0, "armature": 0.01}

#: Radius (m) of the sites added at the sole corners for the touch sensors (HOAP-1's).
FSR_SITE_RADIUS = 0.008


def from_mjcf(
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
            its sole box (the lowest colliding box geom) is used, or one named
            ``<foot>_sole_site`` is added there.
        joint_names: the actuated joints in controller order; default: every hinge
            of the robot in model order.
        stand_seed: joint angles (rad) that seed the standing-posture IK (default:
            :func:`balance_env.posture.default_seed`).  When the file has a keyframe
            named ``stand`` it is used as it is.
        name: a label; default the model name.

    **Servos.**  The balancer commands joint angles to stiff position servos (method.md
    §7: its loop holds with HOAP-1's kp = 2000 N m/rad and fails with soft ones, kp 200).
    So every listed hinge's actuator is made :data:`DEFAULT_SERVO`'s position servo, in
    place (same name, same place in the actuator list), whatever the file had
    (``position`` or ``general`` with its own, often soft, gains, a ``motor``, ...): kp
    and kv from :data:`DEFAULT_SERVO`, gear 1; the file's force range when it has one
    (the motor's torque limit), else :data:`DEFAULT_SERVO`'s; ``ctrlrange`` = the
    joint's range, else the file's ``ctrlrange``, else ±π.  A hinge with no actuator
    gets one named after it.  A joint without armature gets the default one.  Other
    actuators (on unlisted joints, tendons) are kept as they are.
    """
    path = Path(path)
    if not path.is_file():
        raise BalanceEnvFileError(f"MJCF file not found: {path}")
    try:
        mjspec = mujoco.MjSpec.from_file(str(path))
    except Exception as exc:  # mujoco raises ValueError with the parser's message
        raise RobotSpecError(f"cannot parse MJCF {path}: {exc}") from exc
    return from_mjspec(mjspec, trunk=trunk, feet=feet, soles=soles, joint_names=joint_names,
                       stand_seed=stand_seed, name=name)


def from_mjspec(mjspec: mujoco.MjSpec, *, trunk: str, feet: tuple[str, str],
                soles: tuple[str, str] | None = None, joint_names: Sequence[str] | None = None,
                stand_seed: Mapping[str, float] | None = None, name: str | None = None) -> RobotSpec:
    """:func:`from_mjcf` for a parsed ``MjSpec`` (modified in place)."""
    if not isinstance(feet, (tuple, list)) or len(feet) != 2:
        raise RobotSpecError(f"feet must be a (right, left) pair of body names, got {feet!r}")
    body_names = [b.name for b in mjspec.bodies]
    for b in (trunk, *feet):
        if b not in body_names:
            raise RobotSpecError(
                f"body {b!r} not in the MJCF; bodies are: {', '.join(n for n in body_names if n)}")
    mjspec.option.timestep = TICK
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

    _add_servos(mjspec, model0, joint_names)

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
    _add_sole_sensors(mjspec, model0, feet)
    model = _compile(mjspec)
    for s in soles:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) < 0:
            sites = [model.site(i).name for i in range(model.nsite) if model.site(i).name]
            raise RobotSpecError(f"sole site {s!r} not in the MJCF; sites are: {', '.join(sites)}")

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
    spec = RobotSpec(
        name=name or model.names[: model.names.index(b"\0")].decode() or "robot",
        template=model, trunk=trunk, feet=tuple(feet), soles=tuple(soles), joint_names=joint_names,
        fsr_sensors=tuple(fsr), stand_joint_angles=np.zeros(len(joint_names)),
    )
    spec = _derive(spec, model)
    if stand is None:
        seed = np.zeros(len(joint_names))
        for j, v in (stand_seed or {}).items():
            if j not in joint_names:
                raise RobotSpecError(f"stand_seed names {j!r}, not one of {joint_names}")
            seed[joint_names.index(j)] = v
        stand = standing_posture(spec, seed).qpos
    object.__setattr__(spec, "stand_qpos", np.asarray(stand, dtype=float))
    object.__setattr__(spec, "stand_joint_angles", spec.stand_qpos[spec.qpos_adr].copy())
    freeze(spec)
    return spec


# ---------------------------------------------------------------------- servos
def is_position_servo(model: mujoco.MjModel, actuator: int) -> bool:
    """Whether ``actuator`` of ``model`` is a joint position servo: force
    ``kp (u − θ) − kv θ̇`` with ``kp > 0`` (MJCF ``position``, or the same ``general``)."""
    gain, bias = model.actuator_gainprm[actuator], model.actuator_biasprm[actuator]
    return bool(model.actuator_trntype[actuator] == mujoco.mjtTrn.mjTRN_JOINT
                and model.actuator_gaintype[actuator] == mujoco.mjtGain.mjGAIN_FIXED
                and model.actuator_biastype[actuator] == mujoco.mjtBias.mjBIAS_AFFINE
                and model.actuator_dyntype[actuator] == mujoco.mjtDyn.mjDYN_NONE
                and gain[0] > 0.0 and bias[0] == 0.0 and bias[1] == -gain[0] and bias[2] <= 0.0)


def _has_range(js) -> bool:
    return js.limited != mujoco.mjtLimited.mjLIMITED_FALSE and js.range[0] < js.range[1]


def _is_project_servo(model: mujoco.MjModel, a: int) -> bool:
    """Whether actuator ``a`` already is :data:`DEFAULT_SERVO`'s position servo (gear 1,
    force-limited); its force and control ranges may be the file's."""
    kp, kv = DEFAULT_SERVO["kp"], DEFAULT_SERVO["kv"]
    return (is_position_servo(model, a) and model.actuator_gainprm[a, 0] == kp
            and model.actuator_biasprm[a, 2] == -kv and model.actuator_gear[a, 0] == 1.0
            and not np.any(model.actuator_gear[a, 1:]) and bool(model.actuator_forcelimited[a]))


def _add_servos(mjspec: mujoco.MjSpec, model0: mujoco.MjModel, joint_names: tuple[str, ...]) -> None:
    """Make every listed hinge's actuator the project's position servo (see :func:`from_mjcf`)."""
    by_joint: dict[str, list[int]] = {}
    for a in range(model0.nu):
        if model0.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
            by_joint.setdefault(model0.joint(model0.actuator_trnid[a, 0]).name, []).append(a)
    for j in joint_names:
        js = mjspec.joint(j)
        acts = by_joint.get(j, [])
        if len(acts) > 1:
            raise RobotSpecError(f"joint {j!r} has {len(acts)} actuators "
                                 f"({', '.join(model0.actuator(a).name or str(a) for a in acts)}); one is needed")
        if acts and _is_project_servo(model0, acts[0]):
            continue
        if acts:  # the file's actuator becomes the project's servo, in place
            a = acts[0]
            act = mjspec.actuators[a]
            limited = bool(model0.actuator_forcelimited[a])
            forcerange = (float(np.max(np.abs(model0.actuator_forcerange[a]))) if limited
                          else DEFAULT_SERVO["forcerange"])
            ctrl = model0.actuator_ctrlrange[a].copy() if model0.actuator_ctrllimited[a] else None
        else:
            act = mjspec.add_actuator(name=j, target=j, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            forcerange, ctrl = DEFAULT_SERVO["forcerange"], None
        act.set_to_position(kp=DEFAULT_SERVO["kp"], kv=DEFAULT_SERVO["kv"])
        act.gear = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        if _has_range(js):
            act.inheritrange = 1.0  # ctrlrange = the joint's range (in the file's angle unit)
        else:
            act.inheritrange = 0.0
            act.ctrlrange = ctrl if ctrl is not None else [-np.pi, np.pi]  # rad whatever the angle unit
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-forcerange, forcerange]
        act.forcelimited = 1
        if js.armature == 0:
            js.armature = DEFAULT_SERVO["armature"]


def _joint_limits(model: mujoco.MjModel, jid: int, actuator: int) -> tuple[float, float]:
    """The controller's limits (rad) of hinge ``jid``: its range; without one, its
    servo's ctrlrange; without that either, ±π."""
    if model.jnt_limited[jid]:
        return float(model.jnt_range[jid, 0]), float(model.jnt_range[jid, 1])
    if model.actuator_ctrllimited[actuator]:
        return float(model.actuator_ctrlrange[actuator, 0]), float(model.actuator_ctrlrange[actuator, 1])
    return -np.pi, np.pi


# ---------------------------------------------------------------------- soles
def _add_sole_sensors(mjspec: mujoco.MjSpec, model0: mujoco.MjModel, feet: Sequence[str]) -> None:
    """Four touch sensors at the bottom corners of the sole box of each foot that has no
    touch sensor (a box on a plane touches at its corners, where the sensors are)."""
    for f in feet:
        fid = mujoco.mj_name2id(model0, mujoco.mjtObj.mjOBJ_BODY, f)
        if any(model0.sensor_type[i] == mujoco.mjtSensor.mjSENS_TOUCH
               and model0.sensor_objtype[i] == mujoco.mjtObj.mjOBJ_SITE
               and model0.site_bodyid[model0.sensor_objid[i]] == fid for i in range(model0.nsensor)):
            continue
        if not _foot_boxes(model0, fid):
            raise RobotSpecError(f"foot body {f!r} has neither touch sensors nor a box geom (a sole) to put "
                                 "them on; the ZMP is measured with sole sensors")
        g = _sole_box(model0, fid)
        centre = _sole_centre(model0, fid)
        half = model0.geom_size[g][:2]
        for tag, (sx, sy) in (("fr", (1, -1)), ("fl", (1, 1)), ("br", (-1, -1)), ("bl", (-1, 1))):
            site = f"{f}_fsr_{tag}"
            mjspec.body(f).add_site(name=site, pos=centre + [sx * half[0], sy * half[1], 0.0],
                                    type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[FSR_SITE_RADIUS, 0, 0], group=4)
            mjspec.add_sensor(name=site, type=mujoco.mjtSensor.mjSENS_TOUCH, objtype=mujoco.mjtObj.mjOBJ_SITE,
                              objname=site)


def _foot_boxes(model: mujoco.MjModel, foot_id: int) -> list[int]:
    boxes = [g for g in range(model.ngeom)
             if model.geom_bodyid[g] == foot_id and model.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX]
    colliding = [g for g in boxes if model.geom_contype[g] or model.geom_conaffinity[g]]
    return colliding or boxes


def _sole_box(model: mujoco.MjModel, foot_id: int) -> int:
    """The foot's sole: its lowest colliding box geom (sides aligned with the foot frame)."""
    boxes = _foot_boxes(model, foot_id)
    if not boxes:
        raise RobotSpecError(
            f"foot body {model.body(foot_id).name!r} has no box geom for a sole; give its sole site explicitly")
    return min(boxes, key=lambda g: model.geom_pos[g][2] - model.geom_size[g][2])


def _sole_centre(model: mujoco.MjModel, foot_id: int) -> np.ndarray:
    """Centre of the bottom face of the foot's sole box, in the foot frame."""
    g = _sole_box(model, foot_id)
    return np.array([model.geom_pos[g][0], model.geom_pos[g][1], model.geom_pos[g][2] - model.geom_size[g][2]])


def _sole_half_extents(model: mujoco.MjModel, foot_id: int) -> np.ndarray:
    """Half length (x) and half width (y) of the sole rectangle."""
    return model.geom_size[_sole_box(model, foot_id)][:2].copy()


# ---------------------------------------------------------------------- derived indices
def _derive(spec: RobotSpec, model: mujoco.MjModel) -> RobotSpec:
    """Fill the spec's derived fields (indices, limits, masses) from the compiled model."""
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in spec.joint_names]
    act_of_joint = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)
                    if model.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}
    missing = [spec.joint_names[k] for k, j in enumerate(jid) if j not in act_of_joint]
    if missing:
        raise RobotSpecError(f"joints {missing} have no joint actuator")
    trunk_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, spec.trunk)
    foot_ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f) for f in spec.feet)
    sole_ids = tuple(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in spec.soles)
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
    for f, fsr in zip(foot_ids, spec.fsr_sensors):
        half.append(_sole_half_extents(model, f))
        sites = [model.sensor_objid[model.sensor(n).id] for n in fsr]
        fsr_pos.append(np.array([model.site_pos[s] for s in sites]).reshape(-1, 3))
        fsr_adr.append(np.array([model.sensor_adr[model.sensor(n).id] for n in fsr], dtype=int))
        fsr_sites.append(np.array([model.sensor_objid[model.sensor(n).id] for n in fsr], dtype=int))
    masses = {model.body(b).name: float(model.body_mass[b]) for b in range(1, model.nbody)}
    limits = np.array([_joint_limits(model, j, act_of_joint[j]) for j in jid]).reshape(-1, 2)
    for k, v in dict(
        qpos_adr=np.array([model.jnt_qposadr[j] for j in jid]),
        dof_adr=dof_adr,
        actuator_ids=np.array([act_of_joint[j] for j in jid]),
        lower=limits[:, 0].copy(),
        upper=limits[:, 1].copy(),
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
        object.__setattr__(spec, k, v)
    return spec


def _compile(mjspec: mujoco.MjSpec) -> mujoco.MjModel:
    try:
        return mjspec.compile()
    except Exception as exc:
        raise RobotSpecError(f"MJCF does not compile: {exc}") from exc


# ``RobotSpec.from_mjcf`` (a documented constructor) is this builder.  It
# is attached here because the builder needs the standing-posture IK, which works on a
# RobotSpec: defining it in robot_spec.py would make the description depend on the IK.
RobotSpec.from_mjcf = staticmethod(from_mjcf)
