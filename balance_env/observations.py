"""The environment's observation: a flat vector of scaled physical quantities.

Every entry is a physical quantity divided by its scale in :data:`OBSERVATION_SCALES`,
NaN replaced by 0 and ±inf by ±:data:`OBS_CLIP`, then clipped to ``[-OBS_CLIP, OBS_CLIP]``.
Errors are "pattern minus measured" or "measured minus pattern" as stated.

================  =====  ==============================================================
entry             size   quantity (scale)
================  =====  ==============================================================
``com_error``     3      pattern COG − measured COG (m; 0.05)
``com_vel``       3      measured COG velocity (m/s; 0.5)
``zmp``           2      measured ZMP − pattern ZMP, x y (m; 0.05); 0 with no sole loaded
``zmp_ref``       2      the balancer's referential ZMP − pattern ZMP (m; 0.05); 0 in open loop
``trunk_quat``    4      trunk orientation (w, x, y, z), sign chosen so that w >= 0 (1)
``trunk_angvel``  3      trunk angular velocity, trunk frame (rad/s; 5)
``joint_error``   n      measured − pattern joint angles (rad; 0.5)
``joint_vel``     n      joint velocities (rad/s; 10)
``sole_forces``   k      the sole force sensors (k = 8 on HOAP-1; else the 2 sole totals),
                         in units of the robot's weight
``support``       3      one-hot pattern support phase (double, right, left)
``progress``      1      time through the pattern, 0..1 (0 for a held single-sample pattern)
================  =====  ==============================================================

Extras (``observation_extras``; the ``-v2`` ids observe all of them, appended in this
order after the base entries; the ``-v0``/``-v1`` ids none, so their agents keep their
observation):

================  =====  ==============================================================
``com_sole``      3      pattern COG − the measured COG carried with the support sole from
                         its measured pose to its pattern pose (m; 0.05): what the pure
                         method's phase 1 sees.  It differs from ``com_error`` (the world
                         frame) exactly when the support sole has moved or tips
``sole_tilt``     4      roll and pitch of the right then the left sole against the floor
                         (rad; 0.1)
``cog_dx``        3      the balancer's COG displacement of the control period's last tick
                         (phase 1's output plus any residual) minus the pattern's own
                         increment over that tick (m per tick; 5e-5, one unit of the
                         residual action); 0 in open loop
``last_action``   m      the previous action (clipped to [−1, 1]; 0 after a reset), m the
                         action size
================  =====  ==============================================================
"""

from __future__ import annotations

import numpy as np

from .constants import G
from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .pattern import SUPPORT_PHASES, Pattern
from .robot import RobotSpec
from .sensors import Measurement
from .sim import Simulation

__all__ = ["OBSERVATION_SCALES", "OBSERVATION_EXTRAS", "OBS_CLIP", "ObservationLayout", "observation_extras"]

OBSERVATION_SCALES = {
    "com_error": 0.05, "com_vel": 0.5, "zmp": 0.05, "zmp_ref": 0.05, "trunk_quat": 1.0,
    "trunk_angvel": 5.0, "joint_error": 0.5, "joint_vel": 10.0, "sole_forces": 1.0, "support": 1.0,
    "progress": 1.0, "com_sole": 0.05, "sole_tilt": 0.1, "cog_dx": 5e-5, "last_action": 1.0,
}
#: The optional entries, in the order they are appended.
OBSERVATION_EXTRAS = ("com_sole", "sole_tilt", "cog_dx", "last_action")
OBS_CLIP = 10.0


def observation_extras(extras) -> tuple[str, ...]:
    """Check ``observation_extras``: ``()``/``None`` (none), ``"all"`` (every one of
    :data:`OBSERVATION_EXTRAS`) or a sequence of their names; returned in the canonical
    order."""
    if extras is None:
        return ()
    if isinstance(extras, str):
        if extras == "all":
            return OBSERVATION_EXTRAS
        extras = (extras,)
    try:
        names = list(extras)
    except TypeError:
        raise BalanceEnvTypeError(f"observation_extras must be 'all' or a sequence of names from "
                                  f"{OBSERVATION_EXTRAS}, got {extras!r}") from None
    bad = [n for n in names if n not in OBSERVATION_EXTRAS]
    if bad:
        raise BalanceEnvValueError(f"unknown observation_extras {bad}; allowed: {', '.join(OBSERVATION_EXTRAS)} "
                                   f"or 'all'")
    if len(set(names)) != len(names):
        raise BalanceEnvValueError(f"observation_extras repeats a name: {names}")
    return tuple(n for n in OBSERVATION_EXTRAS if n in names)


class ObservationLayout:
    """The observation vector of one robot: :attr:`structure` (name → slice) and
    :meth:`observe` (state → vector)."""

    def __init__(self, spec: RobotSpec, extras=(), action_size: int = 0):
        self.spec = spec
        self.extras = observation_extras(extras)
        n = spec.n_joints
        sizes = [("com_error", 3), ("com_vel", 3), ("zmp", 2), ("zmp_ref", 2), ("trunk_quat", 4),
                 ("trunk_angvel", 3), ("joint_error", n), ("joint_vel", n),
                 ("sole_forces", sum(len(s) for s in spec.fsr_sensors) or 2), ("support", 3), ("progress", 1)]
        extra_sizes = {"com_sole": 3, "sole_tilt": 4, "cog_dx": 3, "last_action": int(action_size)}
        sizes += [(name, extra_sizes[name]) for name in self.extras]
        self.structure: dict[str, slice] = {}
        k = 0
        for name, size in sizes:
            self.structure[name] = slice(k, k + size)
            k += size
        self.size = k
        self._obs = np.zeros(k)

    def observe(self, sim: Simulation, pattern: Pattern, meas: Measurement, record,
                last_action: np.ndarray | None = None) -> np.ndarray:
        """The observation (float32) of ``meas`` at the simulation's tick; ``record`` is the
        controller's last record (``None`` in open loop); ``last_action`` the previous
        action (for the ``last_action`` extra; ``None``: zeros)."""
        spec, s = self.spec, self.structure
        sample = pattern.sample(sim.tick)
        o = self._obs
        sc = OBSERVATION_SCALES
        o[s["com_error"]] = (sample.com - meas.com) / sc["com_error"]
        o[s["com_vel"]] = meas.com_vel / sc["com_vel"]
        zmp = meas.zmp[:2] - sample.zmp[:2] if np.isfinite(meas.zmp[0]) else 0.0
        o[s["zmp"]] = np.asarray(zmp) / sc["zmp"]
        zref = record.zmp_ref[:2] - sample.zmp[:2] if record is not None else 0.0
        o[s["zmp_ref"]] = np.asarray(zref) / sc["zmp_ref"]
        q = meas.trunk_quat
        o[s["trunk_quat"]] = q if q[0] >= 0 else -q
        o[s["trunk_angvel"]] = meas.trunk_angvel / sc["trunk_angvel"]
        o[s["joint_error"]] = (meas.theta - sample.theta) / sc["joint_error"]
        o[s["joint_vel"]] = meas.dtheta / sc["joint_vel"]
        forces = np.concatenate([sim.data.sensordata[a] for a in spec.fsr_adr]) if spec.fsr_adr[0].size \
            else meas.sole_force
        o[s["sole_forces"]] = forces / (spec.total_mass * G)
        sup = np.zeros(3)
        sup[SUPPORT_PHASES.index(sample.support)] = 1.0
        o[s["support"]] = sup
        o[s["progress"]] = min(sim.tick / len(pattern), 1.0) if len(pattern) > 1 else 0.0
        if self.extras:
            self._observe_extras(sim, pattern, sample, meas, record, last_action)
        np.nan_to_num(o, copy=False, nan=0.0, posinf=OBS_CLIP, neginf=-OBS_CLIP)
        return np.clip(o, -OBS_CLIP, OBS_CLIP).astype(np.float32)

    def _observe_extras(self, sim, pattern, sample, meas, record, last_action) -> None:
        s, o, sc = self.structure, self._obs, OBSERVATION_SCALES
        if "com_sole" in s:
            k = 0 if sample.support_foot == "right" else 1
            local = meas.sole_rot[k].T @ (meas.com - meas.sole_pos[k])
            com_sole = sample.feet.pos[k] + sample.feet.rot[k] @ local
            o[s["com_sole"]] = (sample.com - com_sole) / sc["com_sole"]
        if "sole_tilt" in s:
            tilt = np.empty(4)
            for k in range(2):
                r = meas.sole_rot[k]
                tilt[2 * k] = np.arctan2(r[2, 1], r[2, 2])
                tilt[2 * k + 1] = np.arctan2(-r[2, 0], np.hypot(r[2, 1], r[2, 2]))
            o[s["sole_tilt"]] = tilt / sc["sole_tilt"]
        if "cog_dx" in s:
            if record is None:
                o[s["cog_dx"]] = 0.0
            else:
                # the record is the last tick's: from sample(tick - 1) towards sample(tick)
                prev = pattern.sample(max(sim.tick - 1, 0))
                increment = np.asarray(sample.com) - np.asarray(prev.com)
                o[s["cog_dx"]] = (np.asarray(record.dx) - increment) / sc["cog_dx"]
        if "last_action" in s:
            o[s["last_action"]] = 0.0 if last_action is None else last_action
