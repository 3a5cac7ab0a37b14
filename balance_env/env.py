"""Gymnasium environment: HOAP-1 with the COG-Jacobian balancer inside.

The balancer runs at 1 kHz; the agent acts every ``control_period`` (default 10 ms).
The agent does not replace the balancer: depending on ``action_mode`` it sets its
gains, its joint weights, or adds a residual to its constraint target, and a zero
action is the pure method exactly (same trajectory, bit for bit).

Action modes (every action in ``[-1, 1]``):

=================  ========================================================================
``gains``          6 numbers: phase-1 ``k_p`` (x, y, z) then ``k_d`` (x, y, z), each the
                   nominal gain times ``gain_range ** a`` (log scale; default range ×¼…×4)
``weights``        n numbers: the diagonal of ``W``, one per joint (``robot.joint_names``
                   order), each the nominal weight times ``weight_range ** a`` (×0.1…×10)
``gains_weights``  both: the 6 gains first, then the n weights
``residual``       3 numbers: added to the COG-displacement part of ``u`` every tick,
                   ``a · residual_scale`` metres per tick (default 5e-5 m/tick, i.e. up to
                   5 cm/s of extra COG velocity command)
``joint_residual`` n numbers, no balancer: ``ʳᵉᶠθ = ᶜᵐᵈθ + a · joint_residual_scale`` rad
                   (default 0.1 rad), clipped to the joint limits.  The pure-RL baseline.
=================  ========================================================================

Termination (``fallen``): the trunk below 60 % of its nominal height, tilted more than
45°, or any body but the feet touching the floor (checked after every control step);
a physics blow-up also ends the episode, with ``info["sim_unstable"] = True``.

Reward per control step (``REWARD_TERMS``)::

    r = 1                                        alive
      + 0.5 · exp(−(‖ᶜᵐᵈx_G − x_G‖ / 1 cm)²)      COG tracking
      + 0.25 · exp(−(‖ʳᵉᶠθ − ᶜᵐᵈθ‖ / 0.1 rad)²)   closeness to the pattern (the paper's objective)
      + 0.25 · clip(ZMP margin / 2 cm, −1, 1)     measured ZMP inside the support polygon
      − 10 on the step that falls

Observation: see :attr:`BalanceEnv.observation_structure` (name → slice) and
``OBSERVATION_SCALES``: every entry is a physical quantity divided by its scale and
clipped to ``[-10, 10]``.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from .balancer import Balancer
from .controllers import CONTROLLERS, make_controller
from .options import from_dict
from .pattern import SUPPORT_PHASES, Pattern, standing_pattern
from .pushes import PushConfig, PushGenerator, PushRecord, make_push
from .robot import RobotSpec, hoap1
from .sim import Push, Simulation, SimulationUnstable, fallen
from .support import support_margin

__all__ = ["BalanceEnv", "WorldConfig", "ACTION_MODES", "REWARD_TERMS", "OBSERVATION_SCALES"]

ACTION_MODES = ("gains", "weights", "gains_weights", "residual", "joint_residual")
PATTERNS = ("stand", "walk")
REWARD_TERMS = {"alive": 1.0, "com": 0.5, "pattern": 0.25, "zmp_margin": 0.25, "fall": -10.0}
OBSERVATION_SCALES = {
    "com_error": 0.05, "com_vel": 0.5, "zmp": 0.05, "zmp_ref": 0.05, "trunk_quat": 1.0,
    "trunk_angvel": 5.0, "joint_error": 0.5, "joint_vel": 10.0, "sole_forces": 1.0, "support": 1.0,
    "progress": 1.0,  # time through the pattern, 0..1 (0 for a held single-sample pattern)
}
OBS_CLIP = 10.0


@dataclasses.dataclass(frozen=True)
class WorldConfig:
    """How the simulated robot differs from the controller's nominal model.

    Attributes:
        mass_scale: each link's mass is multiplied by ``1 + U(−mass_scale, mass_scale)``.
        com_offset: the trunk's COM is shifted by ``U(−com_offset, com_offset)`` (m) per axis.
        com_noise: std (m) of Gaussian noise on the measured COG, per tick.
        zmp_noise: std (m) of Gaussian noise on the measured ZMP, per tick.
        joint_noise: std (rad) of Gaussian noise on the measured joint angles, per tick.
    """

    mass_scale: float = 0.0
    com_offset: float = 0.0
    com_noise: float = 0.0
    zmp_noise: float = 0.0
    joint_noise: float = 0.0

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"world.{f.name} must be a finite number >= 0, got {v!r}")
        if self.mass_scale >= 1:
            raise ValueError(f"world.mass_scale must be < 1, got {self.mass_scale}")

    @classmethod
    def coerce(cls, value) -> WorldConfig:
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            return from_dict(cls, value, "world")
        raise TypeError(f"world must be None, a WorldConfig or a dict, got {type(value).__name__}")

    @property
    def noisy(self) -> bool:
        return bool(self.com_noise or self.zmp_noise or self.joint_noise)


@functools.lru_cache(maxsize=8)
def _cached_pattern(spec: RobotSpec, name: str) -> Pattern:
    if name == "stand":
        return standing_pattern(spec)
    from .walking import walking_pattern

    return walking_pattern(spec)


class BalanceEnv(gym.Env):
    """A humanoid on a floor, a pattern, random pushes, and the balancer as baseline.

    Args:
        robot: the :class:`RobotSpec` (default: HOAP-1).
        pattern: ``"stand"``, ``"walk"`` or a :class:`Pattern`.
        action_mode: one of :data:`ACTION_MODES`.
        controller: a balancer controller name (:data:`balance_env.controllers.CONTROLLERS`)
            for the balancer modes; ``joint_residual`` always uses ``open_loop``.
        control_period: seconds between agent actions (a multiple of the 1 ms tick).
        episode_duration: seconds until truncation (the registered ids also set
            ``max_episode_steps``); default: the pattern's length plus 1 s for
            walking, 10 s for standing.
        pushes: ``None`` (no random pushes), a :class:`PushConfig` or a dict of one.
        world: a :class:`WorldConfig` or a dict (default: the nominal world, no noise).
        gain_range, weight_range: the log-scale spans of the gains / weights actions.
        residual_scale: metres per tick of COG displacement at ``|a| = 1``.
        joint_residual_scale: radians at ``|a| = 1`` in ``joint_residual`` mode.
        render_mode: ``"rgb_array"`` or ``"human"``.
        width, height: rendered image size.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    def __init__(
        self,
        robot: RobotSpec | None = None,
        pattern: str | Pattern = "stand",
        action_mode: str = "residual",
        controller: str | None = None,
        control_period: float = 0.01,
        episode_duration: float | None = None,
        pushes: PushConfig | dict | None = None,
        world: WorldConfig | dict | None = None,
        gain_range: float = 4.0,
        weight_range: float = 10.0,
        residual_scale: float = 5e-5,
        joint_residual_scale: float = 0.1,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
        **unknown: Any,
    ):
        if unknown:
            allowed = [p for p in inspect.signature(BalanceEnv.__init__).parameters if p not in ("self", "unknown")]
            raise TypeError(f"unknown BalanceEnv argument(s) {sorted(unknown)}; allowed: {allowed}")
        robot = hoap1() if robot is None else robot
        if not isinstance(robot, RobotSpec):
            raise TypeError(f"robot must be a RobotSpec, got {type(robot).__name__}")
        if len(robot.feet) != 2 or min(robot.foot_body_ids) < 0 or min(robot.sole_site_ids) < 0:
            raise ValueError(f"robot {robot.name!r} must have two feet with sole sites, got feet={robot.feet!r}")
        self.spec_robot = robot
        if action_mode not in ACTION_MODES:
            raise ValueError(f"unknown action_mode {action_mode!r}; allowed: {', '.join(ACTION_MODES)}")
        self.action_mode = action_mode
        if isinstance(pattern, str):
            if pattern not in PATTERNS:
                raise ValueError(f"unknown pattern {pattern!r}; allowed: {', '.join(PATTERNS)} or a Pattern")
            self.pattern_name = pattern
            self.pattern = _cached_pattern(robot, pattern)
        elif isinstance(pattern, Pattern):
            self.pattern_name = "custom"
            self.pattern = pattern
        else:
            raise TypeError(f"pattern must be 'stand', 'walk' or a Pattern, got {type(pattern).__name__}")
        if self.pattern.theta.shape[1] != robot.n_joints:
            raise ValueError(f"pattern has {self.pattern.theta.shape[1]} joints, robot has {robot.n_joints}")
        if action_mode == "joint_residual":
            if controller not in (None, "open_loop"):
                raise ValueError(f"action_mode 'joint_residual' runs without a balancer; controller must be "
                                 f"None or 'open_loop', got {controller!r}")
            controller = "open_loop"
        else:
            controller = "cog_jacobian" if controller is None else controller
            balancers = [c for c in CONTROLLERS if c != "open_loop"]
            if controller not in balancers:
                raise ValueError(f"unknown controller {controller!r} for action_mode {action_mode!r}; "
                                 f"allowed: {', '.join(balancers)}")
        self.controller_name = controller
        dt = 0.001
        if not (isinstance(control_period, (int, float)) and np.isfinite(control_period) and control_period > 0):
            raise ValueError(f"control_period must be a positive number of seconds, got {control_period!r}")
        n_sub = int(round(control_period / dt))
        if n_sub < 1 or abs(n_sub * dt - control_period) > 1e-9:
            raise ValueError(f"control_period must be a positive multiple of {dt} s, got {control_period!r}")
        self.n_sub = n_sub
        self.control_period = n_sub * dt
        if episode_duration is None:
            episode_duration = self.pattern.duration + 1.0 if len(self.pattern) > 1 else 10.0
        if not (np.isfinite(episode_duration) and episode_duration > 0):
            raise ValueError(f"episode_duration must be > 0 s, got {episode_duration!r}")
        self.episode_steps = int(round(episode_duration / self.control_period))
        self.push_config = PushConfig.coerce(pushes)
        self.world = WorldConfig.coerce(world)
        for name, v, lo in (("gain_range", gain_range, 1.0), ("weight_range", weight_range, 1.0),
                            ("residual_scale", residual_scale, 0.0),
                            ("joint_residual_scale", joint_residual_scale, 0.0)):
            if not (np.isfinite(v) and v >= lo):
                raise ValueError(f"{name} must be a finite number >= {lo}, got {v!r}")
        self.gain_range, self.weight_range = float(gain_range), float(weight_range)
        self.residual_scale, self.joint_residual_scale = float(residual_scale), float(joint_residual_scale)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"unknown render_mode {render_mode!r}; allowed: {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)

        n = robot.n_joints
        dims = {"gains": 6, "weights": n, "gains_weights": 6 + n, "residual": 3, "joint_residual": n}
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(dims[action_mode],), dtype=np.float32)
        sizes = [("com_error", 3), ("com_vel", 3), ("zmp", 2), ("zmp_ref", 2), ("trunk_quat", 4),
                 ("trunk_angvel", 3), ("joint_error", n), ("joint_vel", n),
                 ("sole_forces", sum(len(s) for s in robot.fsr_sensors) or 2), ("support", 3), ("progress", 1)]
        self.observation_structure: dict[str, slice] = {}
        k = 0
        for name, size in sizes:
            self.observation_structure[name] = slice(k, k + size)
            k += size
        self.observation_space = gym.spaces.Box(-OBS_CLIP, OBS_CLIP, shape=(k,), dtype=np.float32)
        self._obs = np.zeros(k)

        self.controller = make_controller(controller, robot)
        self.sim: Simulation | None = None
        self._nominal_trunk_z = float(self._trunk_z_of(robot))
        self._renderer = None
        self._renderer_model = None
        self._viewer = None
        self._push_gen: PushGenerator | None = None
        self._push_log: list[PushRecord] = []
        self._rng_noise = np.random.default_rng(0)
        self._last_rec = None
        self._last_theta = None
        self._steps = 0
        self._fallen = False

    @staticmethod
    def _trunk_z_of(spec: RobotSpec) -> float:
        m = spec.template
        return spec.stand_qpos[m.jnt_qposadr[m.body_jntadr[spec.trunk_body_id]] + 2]

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode.

        ``options`` may fix the episode exactly (the benchmark uses this, so that the
        scenario and not the environment's random draws decides it):
        ``mass_factors`` (per body, ``model.nbody`` numbers multiplying the masses),
        ``trunk_com_offset`` (3 numbers, m) and ``pushes`` (a list of dicts with
        ``start`` (s), ``impulse`` (3 numbers, N·s) and optionally ``duration``); given
        ``pushes`` replace the random ones for this episode."""
        super().reset(seed=seed)
        options = dict(options or {})
        allowed = {"mass_factors", "trunk_com_offset", "pushes"}
        if set(options) - allowed:
            raise ValueError(f"unknown reset option(s) {sorted(set(options) - allowed)}; allowed: {sorted(allowed)}")
        rng = self.np_random
        spec = self.spec_robot
        model = spec.make_model()
        if "mass_factors" in options:
            f = np.asarray(options["mass_factors"], dtype=float)
            if f.shape != (model.nbody,) or not np.all(np.isfinite(f)) or np.any(f <= 0):
                raise ValueError(f"mass_factors must be {model.nbody} positive numbers, got shape {f.shape}")
            model.body_mass[:] *= f
        elif self.world.mass_scale > 0:
            for b in range(1, model.nbody):
                model.body_mass[b] *= 1.0 + rng.uniform(-self.world.mass_scale, self.world.mass_scale)
        if "trunk_com_offset" in options:
            model.body_ipos[spec.trunk_body_id] += np.asarray(options["trunk_com_offset"], dtype=float)
        elif self.world.com_offset > 0:
            model.body_ipos[spec.trunk_body_id] += rng.uniform(-self.world.com_offset, self.world.com_offset, 3)
        self._rng_noise = np.random.default_rng(rng.integers(2**63))
        self.sim = Simulation(spec, model)
        self._push_log = []
        self._push_gen = PushGenerator(spec, self.pattern, self.push_config, rng) if self.push_config else None
        if "pushes" in options:
            self._push_gen = None
            for p in options["pushes"]:
                self._scripted_push(p)
        if isinstance(self.controller, Balancer):
            self.controller = make_controller(self.controller_name, spec)
        meas = self._measure()
        self.controller.reset(meas, self.pattern.sample(0))
        self._last_rec = None
        self._last_theta = np.asarray(self.pattern.sample(0).theta, dtype=float)
        self._steps = 0
        self._fallen = False
        if self.render_mode == "human":
            self.render()
        return self._observation(meas), self._info(meas, unstable=False)

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        a = self._check_action(action)
        self._apply_action(a)
        spec, sim, pattern = self.spec_robot, self.sim, self.pattern
        unstable = False
        meas = None
        theta_off = a * self.joint_residual_scale if self.action_mode == "joint_residual" else None
        dx_res = a * self.residual_scale if self.action_mode == "residual" else None
        try:
            for _ in range(self.n_sub):
                self._schedule_pushes()
                tick = sim.tick
                meas = self._measure()
                now, nxt = pattern.sample(tick), pattern.sample(tick + 1)
                if theta_off is not None:
                    theta = np.clip(nxt.theta + theta_off, spec.lower, spec.upper)
                    rec = None
                elif dx_res is not None:
                    theta, rec = self.controller.step(meas, now, nxt, dx_residual=dx_res)
                else:
                    theta, rec = self.controller.step(meas, now, nxt)
                self._last_rec, self._last_theta = rec, theta
                sim.step(theta)
            meas = self._measure()
            fell = fallen(spec, sim.model, sim.data, self._nominal_trunk_z)
        except SimulationUnstable:
            unstable, fell = True, True
        self._steps += 1
        self._fallen = fell
        obs = self._observation(meas) if not unstable else np.zeros(self.observation_space.shape, np.float32)
        reward = self._reward(meas, fell) if not unstable else REWARD_TERMS["fall"]
        terminated = bool(fell)
        truncated = (not terminated) and self._steps >= self.episode_steps
        info = self._info(meas, unstable)
        if self.render_mode == "human":
            self.render()
        return obs, float(reward), terminated, truncated, info

    # ------------------------------------------------------------------ actions
    def _check_action(self, action) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError) as exc:
            n = self.action_space.shape[0]
            raise ValueError(f"action must be an array of {n} numbers, got {action!r}") from exc
        if a.shape != self.action_space.shape:
            raise ValueError(f"action has shape {a.shape}; action_mode {self.action_mode!r} needs shape "
                             f"{self.action_space.shape}")
        if not np.all(np.isfinite(a)):
            bad = np.flatnonzero(~np.isfinite(a)).tolist()
            raise ValueError(f"action must be finite, got NaN/inf at indices {bad}")
        return np.clip(a, -1.0, 1.0)

    def _apply_action(self, a: np.ndarray) -> None:
        ctrl = self.controller
        if not isinstance(ctrl, Balancer):
            return
        mode = self.action_mode
        if mode in ("gains", "gains_weights"):
            scale = self.gain_range ** a[:6]  # times the nominal gains (the env never calls set_gains)
            ctrl.scale_gains(scale[:3], scale[3:6])
        if mode in ("weights", "gains_weights"):
            w = a[6:] if mode == "gains_weights" else a
            ctrl.set_weights(ctrl.nominal_weights * self.weight_range ** w)

    def push(self, impulse_xyz, duration: float = 0.05) -> PushRecord:
        """Apply an exact impulse (N·s, world frame, at the trunk) from the next step."""
        if self.sim is None:
            raise RuntimeError("call reset() before push()")
        imp = np.asarray(impulse_xyz, dtype=float)
        if imp.shape != (3,) or not np.all(np.isfinite(imp)):
            raise ValueError(f"impulse_xyz must be 3 finite numbers (N·s), got {impulse_xyz!r}")
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"duration must be > 0 s, got {duration!r}")
        self._scripted_push({"start": self.sim.time, "impulse": imp, "duration": duration})
        return self._push_log[-1]

    def _scripted_push(self, p: dict) -> None:
        imp = np.asarray(p["impulse"], dtype=float)
        duration = float(p.get("duration", 0.05))
        mag = float(np.linalg.norm(imp[:2]))
        _, rec = make_push(self.spec_robot, self.pattern, float(p["start"]), mag,
                           float(np.arctan2(imp[1], imp[0])), "Ns", duration)
        rec = rec._replace(impulse=tuple(float(v) for v in imp))
        self.sim.schedule_push(Push(float(p["start"]), tuple(imp), duration))
        self._push_log.append(rec)

    def _schedule_pushes(self) -> None:
        if self._push_gen is None:
            return
        for push, rec in self._push_gen.due(self.sim.time):
            self.sim.schedule_push(push)
            self._push_log.append(rec)

    # ------------------------------------------------------------------ measurement
    def _measure(self):
        meas = self.sim.measure()
        w = self.world
        if w.noisy:
            r = self._rng_noise
            meas = meas._replace(
                com=meas.com + r.normal(0.0, w.com_noise, 3) if w.com_noise else meas.com,
                zmp=meas.zmp + r.normal(0.0, w.zmp_noise, 3) if w.zmp_noise else meas.zmp,
                theta=meas.theta + r.normal(0.0, w.joint_noise, meas.theta.shape) if w.joint_noise else meas.theta,
            )
        return meas

    def _observation(self, meas) -> np.ndarray:
        spec, s = self.spec_robot, self.observation_structure
        sample = self.pattern.sample(self.sim.tick)
        o = self._obs
        sc = OBSERVATION_SCALES
        o[s["com_error"]] = (sample.com - meas.com) / sc["com_error"]
        o[s["com_vel"]] = meas.com_vel / sc["com_vel"]
        zmp = meas.zmp[:2] - sample.zmp[:2] if np.isfinite(meas.zmp[0]) else 0.0
        o[s["zmp"]] = np.asarray(zmp) / sc["zmp"]
        zref = self._last_rec.zmp_ref[:2] - sample.zmp[:2] if self._last_rec is not None else 0.0
        o[s["zmp_ref"]] = np.asarray(zref) / sc["zmp_ref"]
        q = meas.trunk_quat
        o[s["trunk_quat"]] = q if q[0] >= 0 else -q
        o[s["trunk_angvel"]] = meas.trunk_angvel / sc["trunk_angvel"]
        o[s["joint_error"]] = (meas.theta - sample.theta) / sc["joint_error"]
        o[s["joint_vel"]] = meas.dtheta / sc["joint_vel"]
        forces = np.concatenate([self.sim.data.sensordata[a] for a in spec.fsr_adr]) if spec.fsr_adr[0].size \
            else meas.sole_force
        o[s["sole_forces"]] = forces / (spec.total_mass * 9.81)
        sup = np.zeros(3)
        sup[SUPPORT_PHASES.index(sample.support)] = 1.0
        o[s["support"]] = sup
        o[s["progress"]] = min(self.sim.tick / len(self.pattern), 1.0) if len(self.pattern) > 1 else 0.0
        np.nan_to_num(o, copy=False, nan=0.0, posinf=OBS_CLIP, neginf=-OBS_CLIP)
        return np.clip(o, -OBS_CLIP, OBS_CLIP).astype(np.float32)

    def _reward(self, meas, fell: bool) -> float:
        sample = self.pattern.sample(self.sim.tick)
        t = REWARD_TERMS
        e = float(np.linalg.norm(sample.com - meas.com))
        r = t["alive"] + t["com"] * np.exp(-((e / 0.01) ** 2))
        dev = float(np.linalg.norm(np.asarray(self._last_theta) - sample.theta))
        r += t["pattern"] * np.exp(-((dev / 0.1) ** 2))
        r += t["zmp_margin"] * float(np.clip(self._zmp_margin(meas, sample) / 0.02, -1.0, 1.0))
        if fell:
            r += t["fall"]
        return float(r)

    def _zmp_margin(self, meas, sample) -> float:
        if not np.isfinite(meas.zmp[0]):
            return -0.02
        contact = meas.sole_force > 1e-3
        if not contact.any():
            return -0.02
        return support_margin(meas.sole_pos, meas.sole_rot, self.spec_robot.sole_half_extents, contact, meas.zmp)

    def _info(self, meas, unstable: bool) -> dict:
        info: dict[str, Any] = {
            "time": self.sim.time,
            "fallen": bool(self._fallen),
            "is_success": not self._fallen,  # so far; at the episode's end: "did not fall"
            "sim_unstable": bool(unstable),
            "pushes": [p.as_dict() for p in self._push_log],
        }
        if meas is not None:
            sample = self.pattern.sample(self.sim.tick)
            info["com_error"] = float(np.linalg.norm(sample.com - meas.com))
            info["com"] = meas.com.copy()
        if self._last_rec is not None:
            info["constraint_residual"] = float(self._last_rec.residual)
        return info

    # ------------------------------------------------------------------ rendering
    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if self.sim is None:
            raise RuntimeError("call reset() before render()")
        if self.render_mode == "rgb_array":
            if self._renderer is None or self._renderer_model is not self.sim.model:
                if self._renderer is not None:
                    self._renderer.close()
                self._renderer = mujoco.Renderer(self.sim.model, self.height, self.width)
                self._renderer_model = self.sim.model
            cam = self._camera()
            self._renderer.update_scene(self.sim.data, camera=cam)
            return self._renderer.render()
        if self._viewer is None:
            from mujoco import viewer

            try:
                self._viewer = viewer.launch_passive(self.sim.model, self.sim.data)
            except Exception as exc:  # no display
                raise RuntimeError(f"render_mode='human' needs a display: {exc}") from exc
        self._viewer.sync()
        return None

    def _camera(self):
        m = self.sim.model
        cid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, "track")
        if cid >= 0:
            return cid
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = self.spec_robot.trunk_body_id
        cam.distance, cam.azimuth, cam.elevation = 1.2, 135.0, -15.0
        return cam

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
