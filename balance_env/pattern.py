"""Pre-designed motion patterns: what the balancer modifies.

A :class:`Pattern` is a table sampled every control tick: ``ᶜᵐᵈθ`` (T, n), ``ᶜᵐᵈx_G``
(T, 3), ``ᶜᵐᵈx_Z`` (T, 3), ``ᶜᵐᵈf_z`` (T,), the support phase (T,) and both sole poses
(T, 2, 3) / (T, 2, 3, 3).  Past its end it either holds its last sample or loops.
It is saved to and loaded from an ``.npz`` file.
"""

from __future__ import annotations

import dataclasses
import functools
from pathlib import Path
from typing import NamedTuple

import mujoco
import numpy as np

from .constants import G, tick_or
from .errors import BalanceEnvFileError, BalanceEnvValueError
from .fileio import atomic_file
from .robot_spec import RobotSpec

__all__ = ["SUPPORT_PHASES", "SUPPORT_CONTACT", "FootTargets", "PatternSample", "Pattern", "standing_pattern"]

#: Support phase codes stored in a pattern.
SUPPORT_PHASES = ("double", "right", "left")
#: Soles in contact, ``(right, left)``, for each support phase.
SUPPORT_CONTACT = {"double": (True, True), "right": (True, False), "left": (False, True)}


class FootTargets(NamedTuple):
    """World poses of the (right, left) soles the pattern wants: positions (2, 3) and
    rotation matrices (2, 3, 3)."""

    pos: np.ndarray
    rot: np.ndarray


class PatternSample(NamedTuple):
    t: float
    theta: np.ndarray
    com: np.ndarray
    zmp: np.ndarray
    fz: float
    support: str
    feet: FootTargets
    support_foot: str
    """The sole phase 2 takes as fixed: the supporting sole in single support; in
    double support the sole nearer the pattern's ZMP (ties: the right)."""

    @property
    def contact(self) -> tuple[bool, bool]:
        """Which soles the pattern has on the ground, ``(right, left)``."""
        return SUPPORT_CONTACT[self.support]


@dataclasses.dataclass(frozen=True, eq=False)
class Pattern:
    dt: float
    theta: np.ndarray
    com: np.ndarray
    zmp: np.ndarray
    fz: np.ndarray
    support: np.ndarray
    foot_pos: np.ndarray
    foot_rot: np.ndarray
    end: str = "hold"
    joint_names: tuple[str, ...] = ()

    def __post_init__(self):
        T = len(self.theta)
        if T == 0:
            raise BalanceEnvValueError("a pattern needs at least one sample, got theta with 0 rows")
        shapes = dict(com=(T, 3), zmp=(T, 3), fz=(T,), support=(T,), foot_pos=(T, 2, 3), foot_rot=(T, 2, 3, 3))
        for k, shp in shapes.items():
            if np.shape(getattr(self, k)) != shp:
                raise BalanceEnvValueError(f"pattern field {k!r} has shape {np.shape(getattr(self, k))}, "
                                           f"expected {shp}")
        if self.end not in ("hold", "loop"):
            raise BalanceEnvValueError(f"pattern end must be 'hold' or 'loop', got {self.end!r}")
        for f in ("theta", "com", "zmp", "fz", "support", "foot_pos", "foot_rot"):
            getattr(self, f).setflags(write=False)
        object.__setattr__(self, "_memo", [None, None])

    def __setstate__(self, state: dict) -> None:  # unpickling: a fresh memo
        self.__dict__.update(state)
        object.__setattr__(self, "_memo", [None, None])

    def __len__(self) -> int:
        return len(self.theta)

    @property
    def duration(self) -> float:
        return len(self) * self.dt

    def index(self, tick: int) -> int:
        n = self._n
        if self.end == "loop":
            return tick % n
        return tick if tick < n else n - 1

    @functools.cached_property
    def _n(self) -> int:
        return len(self.theta)

    def sample(self, tick: int) -> PatternSample:
        """The pattern at ``tick`` (its arrays are read-only views).  The two most
        recent samples are memoised: the 1 kHz loop asks for ticks ``i`` and ``i + 1``,
        then ``i + 1`` and ``i + 2``."""
        memo = self._memo
        slot = tick & 1
        hit = memo[slot]
        if hit is not None and hit[0] == tick:
            return hit[1]
        s = self._sample(tick)
        memo[slot] = (tick, s)
        return s

    def _sample(self, tick: int) -> PatternSample:
        k = self.index(tick)
        return PatternSample(
            t=tick * self.dt,
            theta=self.theta[k],
            com=self.com[k],
            zmp=self.zmp[k],
            fz=self._fz_list[k],
            support=self._support_names[k],
            feet=FootTargets(self.foot_pos[k], self.foot_rot[k]),
            support_foot=self._support_foot[k],
        )

    @functools.cached_property
    def _fz_list(self) -> list[float]:
        return [float(f) for f in self.fz]

    @functools.cached_property
    def _support_names(self) -> tuple[str, ...]:
        return tuple(SUPPORT_PHASES[int(s)] for s in self.support)

    @functools.cached_property
    def _support_foot(self) -> tuple[str, ...]:
        d = np.sum((self.foot_pos[:, :, :2] - self.zmp[:, None, :2]) ** 2, axis=2)  # (T, 2)
        double = np.where(d[:, 1] < d[:, 0], "left", "right")
        single = np.array(SUPPORT_PHASES)[self.support.astype(int)]
        return tuple(str(x) for x in np.where(self.support == 0, double, single))

    # ------------------------------------------------------------------ files
    def save(self, path: str | Path) -> None:
        """Write an ``.npz`` atomically (a crash never leaves half a file)."""
        with atomic_file(path, "wb") as f:  # a file object: np.savez must not append ".npz"
            np.savez(f, dt=self.dt, theta=self.theta, com=self.com, zmp=self.zmp, fz=self.fz,
                     support=self.support, foot_pos=self.foot_pos, foot_rot=self.foot_rot,
                     end=self.end, joint_names=np.array(self.joint_names))

    @classmethod
    def load(cls, path: str | Path) -> Pattern:
        path = Path(path)
        if not path.is_file():
            raise BalanceEnvFileError(f"pattern file not found: {path}")
        try:
            with np.load(path, allow_pickle=False) as z:
                return cls(dt=float(z["dt"]), theta=z["theta"], com=z["com"], zmp=z["zmp"], fz=z["fz"],
                           support=z["support"], foot_pos=z["foot_pos"], foot_rot=z["foot_rot"],
                           end=str(z["end"]), joint_names=tuple(str(s) for s in z["joint_names"]))
        except (KeyError, ValueError, OSError, EOFError) as exc:
            raise BalanceEnvValueError(f"{path} is not a valid pattern file (an .npz written by Pattern.save): "
                                       f"{exc}") from exc


def standing_pattern(spec: RobotSpec, dt: float | None = None) -> Pattern:
    """The standing posture held: one sample, held forever; ``dt`` (s) its period
    (``None``: the control tick, :data:`balance_env.constants.TICK`), the vertical force
    ``m g`` (:data:`balance_env.constants.G`)."""
    model = spec.make_model()
    data = mujoco.MjData(model)
    data.qpos[:] = spec.stand_qpos
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    com = data.subtree_com[spec.root_body_id].copy()
    sids = list(spec.sole_site_ids)
    zmp = np.array([com[0], com[1], float(np.mean(data.site_xpos[sids, 2]))])
    return Pattern(
        dt=tick_or(dt),
        theta=spec.stand_joint_angles[None].copy(),
        com=com[None],
        zmp=zmp[None],
        fz=np.array([spec.total_mass * G]),
        support=np.array([0], dtype=np.int8),
        foot_pos=data.site_xpos[sids].copy()[None],
        foot_rot=data.site_xmat[sids].reshape(2, 3, 3).copy()[None],
        end="hold",
        joint_names=spec.joint_names,
    )
