#!/usr/bin/env python
"""A picture strip of a capture step from standing (issue 21, item 5).

Runs ``--controller`` (default the stepper, ``cog_jacobian_damped_step``) and, beside it,
the locked-joint statue's stand-in (``--reference``, default ``cog_jacobian_damped``), on
the standing pattern in the stepping suites' world (``suites.STEP_WORLD``: realistic,
estimated sensing, the 5 rad/s speed limit) with one 50 ms forward push of ``--level`` ×
the statue's critical push (default 1.3× = 3.19 N·s, which topples the statue) at 1.5 s,
and renders both from the side at ``--times`` (s after the push).  Drawn on the floor:
the measured capture point (red), the support polygon of the soles in contact (blue
lines) and the planned landing spot (green).  Writes ``stepping_strip.png`` (top row the
stepper, bottom row the reference) into ``--out``; with ``--mp4``, also
``stepping_step.mp4``: both side by side from 1.3 s to 3.5 s at 50 frames/s (imageio-ffmpeg,
the ``[video]`` extra).

    MUJOCO_GL=egl python scripts/stepping_strip.py --out docs/ [--mp4]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

import imageio.v3 as iio  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from balance_env.benchmark.suites import STEP_WORLD  # noqa: E402
from balance_env.capturability import HOAP1_STATUE_LEVELS  # noqa: E402
from balance_env.controllers import make_controller  # noqa: E402
from balance_env.episode import assemble  # noqa: E402
from balance_env.patterns import named_pattern  # noqa: E402
from balance_env.pushes import make_push  # noqa: E402
from balance_env.render import make_free_camera  # noqa: E402
from balance_env.robot import hoap1  # noqa: E402
from balance_env.support import sole_corners, support_polygon  # noqa: E402

PUSH_AT = 1.5


def _add(scene, kind, size, pos, rgba, mat=None) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, kind, np.asarray(size, float), np.asarray(pos, float),
                        (np.eye(3) if mat is None else mat).reshape(-1), np.asarray(rgba, np.float32))
    scene.ngeom += 1


def _line(scene, a, b, rgba) -> None:
    if scene.ngeom >= scene.maxgeom:
        return
    g = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).reshape(-1),
                        np.asarray(rgba, np.float32))
    mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.002, np.asarray(a, float), np.asarray(b, float))
    scene.ngeom += 1


def frames(spec, name: str, impulse: float, times: list[float], width: int, height: int) -> list[np.ndarray]:
    pat = named_pattern(spec, "stand")
    push, _ = make_push(spec, pat, PUSH_AT, impulse, 0.0, "Ns", 0.05)
    ctrl = make_controller(name, spec)
    ep = assemble(spec, pat, ctrl, STEP_WORLD, sensor_rng=np.random.default_rng(0), scripted=[push])
    ep.rollout.reset()
    sim = ep.sim
    renderer = mujoco.Renderer(sim.model, height=height, width=width)
    cam = make_free_camera((0.05, 0.0, 0.2), 0.9, 90.0, -12.0)
    out, t_prev = [], 0.0
    for dt in times:
        ep.rollout.run(PUSH_AT + dt - t_prev, after_fall=10.0)
        t_prev = PUSH_AT + dt
        meas = ep.rollout.sense(sim)
        renderer.update_scene(sim.data, cam)
        scene = renderer.scene
        z = 0.001
        state = getattr(getattr(ctrl, "state", None), "capture_point", None)
        xi = state if state is not None else meas.com[:2] + meas.com_vel[:2] / np.sqrt(9.81 / 0.247)
        _add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, (0.008, 0, 0), (xi[0], xi[1], z + 0.008), (0.9, 0.1, 0.1, 1))
        contact = tuple(bool(f > 1.0) for f in meas.sole_force)
        if any(contact):
            poly = support_polygon(meas.sole_pos, meas.sole_rot, spec.sole_half_extents, contact)
            for a, b in zip(poly, np.roll(poly, -1, axis=0)):
                _line(scene, (*a, z), (*b, z), (0.1, 0.3, 0.9, 1))
        landing = getattr(getattr(ctrl, "state", None), "landing", None)
        if landing is not None and np.all(np.isfinite(landing)):
            for a, b in zip(c := sole_corners(np.array([*landing, 0.0]), np.eye(3), spec.sole_half_extents[0]),
                            np.roll(c, -1, axis=0)):
                _line(scene, (*a, z), (*b, z), (0.1, 0.7, 0.2, 1))
        out.append(renderer.render().copy())
    renderer.close()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller", default="cog_jacobian_damped_step")
    ap.add_argument("--reference", default="cog_jacobian_damped")
    ap.add_argument("--level", type=float, default=1.3, help="× the statue's critical forward push (2.45 N·s)")
    ap.add_argument("--times", default="0,0.1,0.2,0.3,0.5,1.0", help="seconds after the push")
    ap.add_argument("--size", default="320x320")
    ap.add_argument("--out", type=Path, default=Path("results"))
    ap.add_argument("--mp4", action="store_true", help="also the video stepping_step.mp4")
    a = ap.parse_args(argv)
    spec = hoap1()
    w, h = (int(v) for v in a.size.split("x"))
    times = [float(t) for t in a.times.split(",")]
    impulse = a.level * HOAP1_STATUE_LEVELS[0.0]
    rows = [np.concatenate(frames(spec, n, impulse, times, w, h), axis=1) for n in (a.controller, a.reference)]
    a.out.mkdir(parents=True, exist_ok=True)
    path = a.out / "stepping_strip.png"
    iio.imwrite(path, np.concatenate(rows, axis=0))
    print(f"{path}: {a.controller} (top) and {a.reference} (bottom), {impulse:.2f} N·s forward at {PUSH_AT} s; "
          f"frames at +{', +'.join(map(str, times))} s")
    if a.mp4:
        video = [-0.2 + k * 0.02 for k in range(111)]  # 1.3 s .. 3.5 s, 50 frames/s
        both = [frames(spec, n, impulse, video, w, h) for n in (a.controller, a.reference)]
        clip = np.stack([np.concatenate(pair, axis=1) for pair in zip(*both)])
        mp4 = a.out / "stepping_step.mp4"
        iio.imwrite(mp4, clip, fps=50, codec="libx264")
        print(f"{mp4}: {len(clip)} frames, {a.controller} (left) and {a.reference} (right)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
