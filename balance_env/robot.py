"""The named robots, and the public face of the robot description.

:func:`hoap1` is the built-in Fujitsu HOAP-1; :func:`biped25` a second humanoid with a
different body tree, completed by the MJCF builder; :func:`strider` a third one written
in the style of public model collections (mesh geoms, its own actuators, hinges
without a range, mass-less sole boxes, straight legs at ``qpos0``), built by body names
alone.  Every robot is a :class:`~balance_env.robot_spec.RobotSpec` made by
:func:`balance_env.mjcf.from_mjcf`; this module re-exports both, so
``from balance_env.robot import RobotSpec, RobotSpecError, hoap1`` works.

**Robots by name.**  :data:`ROBOTS` is the table of the built-in robots (name -> its
factory); :func:`register_robot` adds one at run time (a ``RobotSpec``, or a factory
of one, built once), :func:`unregister_robot` removes it.  Wherever a robot is taken
(``BalanceEnv(robot=)``, ``gym.make(id, robot=)``, ``make_suite``, ``run_episode``,
``balance-evaluate --robot``, ``balance-train --robot``, the paper run) it may be a
``RobotSpec`` or a name; :func:`get_robot` resolves either, ``None`` being
:data:`DEFAULT_ROBOT`, and :func:`robot_name` gives a robot's registered name.

Rooms: :mod:`.robot_spec` (the frozen description, at the bottom of the package),
:mod:`.mjcf` (the builder, above the standing-posture IK) and this module (named robots).
They are flat modules, not a ``robot/`` package: a package whose ``__init__`` re-exports
the named robots would run the builder, and so the IK and the kinematics, whenever a
low-level module imported the description from it, which is an import cycle.
"""

from __future__ import annotations

import functools
import re
import threading
from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from .errors import BalanceEnvTypeError
from .mjcf import DEFAULT_SERVO, from_mjcf
from .registries import Registry
from .robot_spec import RobotSpec, RobotSpecError

__all__ = [
    "RobotSpec",
    "RobotSpecError",
    "DEFAULT_SERVO",
    "from_mjcf",
    "HOAP1_XML",
    "HOAP1_JOINTS",
    "hoap1",
    "biped25",
    "BIPED25_XML",
    "strider",
    "STRIDER_XML",
    "ROBOTS",
    "DEFAULT_ROBOT",
    "register_robot",
    "unregister_robot",
    "robot_names",
    "get_robot",
    "robot_name",
]

ASSETS = Path(__file__).resolve().parent / "assets"
HOAP1_XML = ASSETS / "hoap1.xml"
BIPED25_XML = ASSETS / "biped25.xml"
STRIDER_XML = ASSETS / "strider.xml"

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

#: Standing posture seed for HOAP-1: knees bent (method.md §5), elbows bent, shoulders
#: 10° off their stops.  The IK moves the hips and ankles so the COG is centred.
HOAP1_STAND_SEED: Mapping[str, float] = {
    "r_hip_pitch": np.deg2rad(-20.0), "r_knee": np.deg2rad(40.0), "r_ankle_pitch": np.deg2rad(-20.0),
    "l_hip_pitch": np.deg2rad(-20.0), "l_knee": np.deg2rad(40.0), "l_ankle_pitch": np.deg2rad(-20.0),
    "r_shoulder_roll": np.deg2rad(-12.0), "l_shoulder_roll": np.deg2rad(12.0),
    "r_elbow": np.deg2rad(-30.0), "l_elbow": np.deg2rad(-30.0),
}


@functools.cache
def hoap1() -> RobotSpec:
    """The built-in Fujitsu HOAP-1 (``assets/hoap1.xml``), joints in HOAP order."""
    return from_mjcf(
        HOAP1_XML,
        trunk="trunk",
        feet=("r_foot", "l_foot"),
        soles=("r_sole", "l_sole"),
        joint_names=HOAP1_JOINTS,
        stand_seed=HOAP1_STAND_SEED,
        name="HOAP-1",
    )


@functools.cache
def biped25() -> RobotSpec:
    """The second robot (``assets/biped25.xml``): a HOAP-2-like 25-DOF humanoid with a
    waist, a neck, wrists and roll–pitch–yaw hips, described by its MJCF alone (sole
    sites, arm servos, floor and standing posture are added by :func:`~balance_env.mjcf.from_mjcf`)."""
    return from_mjcf(BIPED25_XML, trunk="pelvis", feet=("right_foot", "left_foot"), name="biped25")


@functools.cache
def strider() -> RobotSpec:
    """The third robot (``assets/strider.xml``), built by its body names alone: written
    here in the style of public humanoid collections (see the file's header), with
    nothing added for this project."""
    return from_mjcf(STRIDER_XML, trunk="pelvis", feet=("foot_right", "foot_left"), name="strider")


#: The built-in robots: name -> factory (each builds its RobotSpec once per process).
ROBOTS: dict[str, Callable[[], RobotSpec]] = {
    "hoap1": hoap1,
    "biped25": biped25,
    "strider": strider,
}
#: The robot of every default: the env, the suites, the benchmark, the paper run.
DEFAULT_ROBOT = "hoap1"

_REGISTRY: Registry[RobotSpec | Callable[[], RobotSpec]] = Registry("robot", ROBOTS)
_built: dict[str, RobotSpec] = {}
_lock = threading.RLock()


def register_robot(name: str, robot: RobotSpec | Callable[[], RobotSpec]) -> None:
    """Make ``robot`` (a :class:`RobotSpec`, or a zero-argument factory of one, called
    once, at first use) available by ``name`` in this process."""
    if not isinstance(robot, RobotSpec) and not callable(robot):
        raise BalanceEnvTypeError(f"robot {name!r} must be a RobotSpec or a zero-argument function returning "
                                  f"one, got {type(robot).__name__}")
    _REGISTRY.register(name, robot)


def unregister_robot(name: str) -> None:
    """Undo :func:`register_robot` (a built-in robot cannot be removed)."""
    with _lock:
        _REGISTRY.unregister(name)
        _built.pop(name, None)


def robot_names() -> tuple[str, ...]:
    """The robots' names: the built-in ones (:data:`ROBOTS`), then those registered."""
    return _REGISTRY.names()


def get_robot(robot: str | RobotSpec | None = None) -> RobotSpec:
    """The :class:`RobotSpec` of ``robot``: a spec is itself, a name that of its entry
    (built once), ``None`` the :data:`DEFAULT_ROBOT`.  An unknown name is an error
    listing the known ones; anything else a type error."""
    if isinstance(robot, RobotSpec):
        return robot
    if robot is None:
        robot = DEFAULT_ROBOT
    if not isinstance(robot, str):
        raise BalanceEnvTypeError(f"a robot is a RobotSpec or a name ({', '.join(robot_names())}), got "
                                  f"{type(robot).__name__}")
    with _lock:
        if robot not in _built:
            entry = _REGISTRY.get(robot)
            spec = entry if isinstance(entry, RobotSpec) else entry()
            if not isinstance(spec, RobotSpec):
                raise BalanceEnvTypeError(f"robot {robot!r}: its factory returned a {type(spec).__name__}, "
                                          "not a RobotSpec")
            _built[robot] = spec
        return _built[robot]


def _plain(text: str) -> str:
    return re.sub(r"[^a-z0-9]", "", text.lower())


def robot_name(robot: str | RobotSpec | None) -> str:
    """The registered name of ``robot`` (a name is checked and returned, ``None`` is
    :data:`DEFAULT_ROBOT`); a spec that no name gives is known by its own
    ``RobotSpec.name``."""
    if robot is None or isinstance(robot, str):
        get_robot(robot)  # checks it
        return DEFAULT_ROBOT if robot is None else robot
    spec = get_robot(robot)
    with _lock:
        for name, built in _built.items():
            if built is spec:
                return name
    # a robot not looked up by name yet: the names its own name could be (HOAP-1: hoap1)
    for name in robot_names():
        if _plain(name) == _plain(spec.name) and get_robot(name) is spec:
            return name
    return spec.name
