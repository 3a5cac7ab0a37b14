"""The robot description: everything the controller needs to know about a humanoid.

:class:`RobotSpec` is immutable: the compiled (possibly completed) model and the names
and indices the controller uses, i.e. the actuated joints in order, the trunk, the two
feet and their sole sites, the sole rectangles, the sole force sensors, limits, masses
and a standing posture.  Every simulation or controller gets its own copy of the
compiled ``MjModel`` with :meth:`RobotSpec.make_model` (the world may then be perturbed
without touching the controller's nominal model).

This module is the bottom of the package: it depends on nothing else in it, and the
kinematics, sensors, posture IK and patterns depend on it.  A spec is built from an MJCF
by :func:`balance_env.mjcf.from_mjcf` (also reachable as ``RobotSpec.from_mjcf``), which
sits above the standing-posture IK it needs; the named robots are in :mod:`.robot`.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from collections.abc import Mapping, Sequence
from typing import NamedTuple

import mujoco
import numpy as np

from .errors import BalanceEnvValueError

__all__ = ["RobotSpec", "RobotSpecError"]


class RobotSpecError(BalanceEnvValueError):
    """An MJCF or an argument does not describe a usable humanoid."""


@dataclasses.dataclass(frozen=True, eq=False)
class RobotSpec:
    """Immutable description of a position-controlled humanoid.

    Build it with :func:`balance_env.mjcf.from_mjcf` (``RobotSpec.from_mjcf``) or a named
    robot (:func:`balance_env.robot.hoap1`), not directly.  Index arrays are
    in the order of :attr:`joint_names`; side tuples are ``(right, left)``.
    ``lower`` / ``upper`` are the controller's joint limits (rad): the joint's range, or
    for a hinge without one its servo's ``ctrlrange``, else ±π.
    """

    name: str
    template: mujoco.MjModel = dataclasses.field(repr=False)
    trunk: str
    feet: tuple[str, str]
    soles: tuple[str, str]
    joint_names: tuple[str, ...]
    fsr_sensors: tuple[tuple[str, ...], tuple[str, ...]]
    stand_joint_angles: np.ndarray
    # ---- derived, filled by the MJCF builder -------------------------------------------------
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
        qa, da = self.free_qpos_adr, self.free_dof_adr
        return _Index(_as_index(self.qpos_adr), _as_index(self.dof_adr), np.array(self.sole_site_ids),
                      slice(qa + 3, qa + 7), slice(da + 3, da + 6))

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
        """Number of actuated joints (the length of :attr:`joint_names`)."""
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


def freeze(spec: RobotSpec) -> None:
    """Make the arrays of a finished spec read-only (the builder's last step)."""
    for f in dataclasses.fields(spec):
        v = getattr(spec, f.name)
        if isinstance(v, np.ndarray):
            v.setflags(write=False)
        elif isinstance(v, tuple):
            for x in v:
                if isinstance(x, np.ndarray):
                    x.setflags(write=False)
