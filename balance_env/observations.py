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
"""

from __future__ import annotations

import numpy as np

from .pattern import SUPPORT_PHASES, Pattern
from .robot import RobotSpec
from .sensors import Measurement
from .sim import Simulation

__all__ = ["OBSERVATION_SCALES", "OBS_CLIP", "ObservationLayout"]

OBSERVATION_SCALES = {
    "com_error": 0.05, "com_vel": 0.5, "zmp": 0.05, "zmp_ref": 0.05, "trunk_quat": 1.0,
    "trunk_angvel": 5.0, "joint_error": 0.5, "joint_vel": 10.0, "sole_forces": 1.0, "support": 1.0,
    "progress": 1.0,
}
OBS_CLIP = 10.0


class ObservationLayout:
    """The observation vector of one robot: :attr:`structure` (name → slice) and
    :meth:`observe` (state → vector)."""

    def __init__(self, spec: RobotSpec):
        self.spec = spec
        n = spec.n_joints
        sizes = [("com_error", 3), ("com_vel", 3), ("zmp", 2), ("zmp_ref", 2), ("trunk_quat", 4),
                 ("trunk_angvel", 3), ("joint_error", n), ("joint_vel", n),
                 ("sole_forces", sum(len(s) for s in spec.fsr_sensors) or 2), ("support", 3), ("progress", 1)]
        self.structure: dict[str, slice] = {}
        k = 0
        for name, size in sizes:
            self.structure[name] = slice(k, k + size)
            k += size
        self.size = k
        self._obs = np.zeros(k)

    def observe(self, sim: Simulation, pattern: Pattern, meas: Measurement, record) -> np.ndarray:
        """The observation (float32) of ``meas`` at the simulation's tick; ``record`` is the
        controller's last record (``None`` in open loop)."""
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
        o[s["sole_forces"]] = forces / (spec.total_mass * 9.81)
        sup = np.zeros(3)
        sup[SUPPORT_PHASES.index(sample.support)] = 1.0
        o[s["support"]] = sup
        o[s["progress"]] = min(sim.tick / len(pattern), 1.0) if len(pattern) > 1 else 0.0
        np.nan_to_num(o, copy=False, nan=0.0, posinf=OBS_CLIP, neginf=-OBS_CLIP)
        return np.clip(o, -OBS_CLIP, OBS_CLIP).astype(np.float32)
