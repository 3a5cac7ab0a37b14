"""Reproduce the paper's simulations (Figs. 5–8): ``python -m balance_env.paper``.

Standing (Figs. 5, 6) and walking (Figs. 7, 8) under random impulses, each run with the
pure method (``cog_jacobian``) and with open loop on the *same* pushes, through the one
closed loop (:class:`balance_env.rollout.Rollout`, fall check every 10 ms after the
period's last tick), assembled as the benchmark's and the env's episodes are
(:func:`balance_env.episode.assemble`, the nominal world).  Writes under ``results/paper/`` (or
``--out``):

* ``fig6_stand_cog.png`` / ``fig8_walk_cog.png``: COG along x, y, z, commanded against
  actual, for both controllers, with the pushes marked;
* ``fig5_stand_strip.png`` / ``fig7_walk_strip.png``: snapshot strips of the pure
  method's run (rendered frames);
* ``stand_<controller>.mp4`` / ``walk_<controller>.mp4``: a video of each run;
* ``paper_runs.json``: the pushes and, per run, whether it fell, the COG tracking RMS
  and the largest COG error — the numbers the README quotes.

``--robot NAME`` runs them on another robot (:func:`balance_env.robot.robot_names`;
default hoap1, the paper's).  ``--docs [DIR]`` copies those files (the ones the README shows: :data:`DOCS_FILES`) into
``docs/`` (or DIR).  Needs ``MUJOCO_GL=egl`` (set by default here) on a headless machine.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import time
from collections.abc import Callable
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from .episode import assemble  # noqa: E402
from .errors import BalanceEnvError  # noqa: E402
from .fileio import atomic_write  # noqa: E402
from .pattern import Pattern  # noqa: E402
from .patterns import named_pattern  # noqa: E402
from .plots import _plt, save_figure  # noqa: E402
from .pushes import PushConfig, PushGenerator  # noqa: E402
from .robot import DEFAULT_ROBOT, RobotSpec, get_robot, robot_names  # noqa: E402
from .rollout import Rollout  # noqa: E402
from .sim import Simulation  # noqa: E402

__all__ = ["FPS", "DOCS_FILES", "DEFAULT_OUT", "run", "reproduce", "copy_to_docs", "main"]

FPS = 25
DEFAULT_OUT = Path("results") / "paper"
#: What ``--docs`` copies into ``docs/`` (the README shows or links them).
DOCS_FILES = ("fig5_stand_strip.png", "fig6_stand_cog.png", "fig7_walk_strip.png", "fig8_walk_cog.png",
              "stand_cog_jacobian.mp4", "stand_open_loop.mp4", "walk_cog_jacobian.mp4", "walk_open_loop.mp4",
              "paper_runs.json")


def _pushes(spec, pattern, duration, config, seed):
    gen = PushGenerator(spec, pattern, config, np.random.default_rng(seed))
    return [pr for pr in gen.due(duration - 0.5)]


def run(spec: RobotSpec, pattern: Pattern, controller: str, duration: float, pushes, frames: bool,
        width: int = 480, height: int = 360, on_check: Callable[[Simulation], None] | None = None) -> dict:
    """One run: COG trajectory (commanded and actual) every 10 ms, frames at :data:`FPS`;
    it goes on 1 s past a fall (for the video).  ``on_check(sim)`` is called at every
    fall check (every 10 ms after the period's last tick, until the fall)."""
    episode = assemble(spec, pattern, controller, None, scripted=[push for push, _ in pushes])
    sim, ro = episode.sim, episode.rollout
    ro.reset()
    renderer = mujoco.Renderer(sim.model, height, width) if frames else None
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
    cam.trackbodyid = spec.trunk_body_id
    cam.distance, cam.azimuth, cam.elevation = 0.8, 120.0, -10.0
    t, com, cmd, imgs = [], [], [], []
    every = int(round(1.0 / FPS / sim.dt))

    def record(r: Rollout, meas, theta) -> None:  # before the tick's sim.step: the state meas came from
        i = r.sim.tick
        if i % 10 == 0:
            t.append(r.sim.time)
            com.append(meas.com)
            cmd.append(pattern.sample(i).com)
        if renderer is not None and i % every == 0:
            renderer.update_scene(r.sim.data, camera=cam)
            imgs.append(renderer.render().copy())

    check = None if on_check is None else (lambda r, status: on_check(r.sim))
    try:
        res = ro.run(duration, on_tick=record, on_check=check, after_fall=1.0)
    finally:
        if renderer is not None:
            renderer.close()
    fell_at = res.time_of_fall if res.fell else None
    com, cmd = np.array(com), np.array(cmd)
    err = np.linalg.norm(com - cmd, axis=1)
    upto = err if fell_at is None else err[np.array(t) < fell_at]
    return {"t": np.array(t), "com": com, "cmd": cmd, "frames": imgs, "fell_at": fell_at,
            "com_rms": float(np.sqrt(np.mean(upto**2))) if upto.size else float("nan"),
            "com_max": float(np.max(upto)) if upto.size else float("nan")}


def plot_loci(runs: dict, pushes, path: Path, title: str) -> None:
    plt = _plt()
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 6.5), sharex=True)
    colors = {"cog_jacobian": "tab:blue", "open_loop": "tab:orange"}
    for k, ax in enumerate(axes):
        first = next(iter(runs.values()))
        ax.plot(first["t"], first["cmd"][:, k] * 1000, color="k", lw=1.0, ls="--", label="commanded")
        for name, r in runs.items():
            lab = name + (f" (fell at {r['fell_at']:.2f} s)" if r["fell_at"] else "")
            ax.plot(r["t"], r["com"][:, k] * 1000, color=colors.get(name), lw=1.1, label=lab)
        for _, rec in pushes:
            ax.axvspan(rec.start, rec.start + rec.duration, color="tab:red", alpha=0.25, lw=0)
        ax.set_ylabel(f"COG {'xyz'[k]} (mm)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("time (s); red bands: pushes")
    fig.suptitle(title, fontsize=11)
    save_figure(fig, path)
    plt.close(fig)


def strip(frames: list, times: list[float], path: Path, pushes, n: int = 8) -> None:
    """Frames just after each push (the reaction), padded with evenly spaced ones."""
    plt = _plt()
    want = [rec.start + 0.15 for _, rec in pushes][: n - 1]
    want += list(np.linspace(0, times[-1], n - len(want) + 2)[1:-1])
    idx = sorted({int(np.argmin(np.abs(np.array(times) - w))) for w in want})[:n]
    n = len(idx)
    fig, axes = plt.subplots(1, n, figsize=(2.0 * n, 2.0))
    for ax, k in zip(axes, idx):
        ax.imshow(frames[k])
        ax.set_title(f"t = {times[k]:.1f} s", fontsize=8)
        ax.axis("off")
    save_figure(fig, path)
    plt.close(fig)


def write_mp4(frames: list, path: Path) -> bool:
    try:
        import imageio.v2 as imageio
    except ImportError:
        print(f"imageio not installed: skipping {path}")
        return False
    tmp = path.with_name(path.stem + ".tmp.mp4")
    with imageio.get_writer(tmp, fps=FPS, codec="libx264", quality=7, macro_block_size=8) as w:
        for f in frames:
            w.append_data(f)
    os.replace(tmp, path)
    return True


def reproduce(out: Path = DEFAULT_OUT, which=("stand", "walk"), seed: int = 1, video: bool = True,
              strips: bool = True, robot: RobotSpec | str | None = None) -> dict:
    """Run, plot and write the simulations ``which`` into ``out``; returns the report
    (what ``paper_runs.json`` holds).  Frames are rendered only for videos or strips.
    ``robot``: a :class:`RobotSpec` or a robot's name (default: HOAP-1)."""
    spec = get_robot(robot)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    report = {}
    settings = {
        "stand": (10.0, PushConfig(magnitude=(0.25, 1.0), unit="jcap", interval=(1.0, 2.0)), "fig6_stand_cog.png",
                  "fig5_stand_strip.png", "Standing under random impulses (cf. the paper's Fig. 6)"),
        "walk": (None, PushConfig(magnitude=(0.1, 0.4), unit="jcap", interval=(1.0, 2.0)), "fig8_walk_cog.png",
                 "fig7_walk_strip.png", "Walking under random impulses (cf. the paper's Fig. 8)"),
    }
    for name in which:
        pattern = named_pattern(spec, name)
        duration, cfg, fig, strip_name, title = settings[name]
        duration = duration or round(pattern.duration + 1.0, 3)
        pushes = _pushes(spec, pattern, duration, cfg, seed)
        runs = {}
        for ctrl in ("cog_jacobian", "open_loop"):
            t0 = time.perf_counter()
            runs[ctrl] = run(spec, pattern, ctrl, duration, pushes, frames=video or strips)
            r = runs[ctrl]
            print(f"{name:5s} {ctrl:13s} fell_at={r['fell_at']} COG rms {1000 * r['com_rms']:.2f} mm, "
                  f"max {1000 * r['com_max']:.2f} mm ({time.perf_counter() - t0:.1f} s)", flush=True)
            if video:
                write_mp4(r["frames"], out / f"{name}_{ctrl}.mp4")
        plot_loci(runs, pushes, out / fig, title)
        if strips:
            r = runs["cog_jacobian"]
            strip(r["frames"], [k / FPS for k in range(len(r["frames"]))], out / strip_name, pushes)
        report[name] = {
            "pushes": [rec.as_dict() for _, rec in pushes],
            "runs": {c: {"fell_at": v["fell_at"], "com_rms_m": v["com_rms"], "com_max_m": v["com_max"]}
                     for c, v in runs.items()},
        }
    atomic_write(out / "paper_runs.json", json.dumps(report, indent=1))
    return report


def copy_to_docs(out: Path, docs: Path = Path("docs")) -> list[Path]:
    """Copy the files of :data:`DOCS_FILES` that ``out`` holds into ``docs`` (each
    written atomically); returns the copies."""
    docs.mkdir(parents=True, exist_ok=True)
    copied = []
    for name in DOCS_FILES:
        src = Path(out) / name
        if src.is_file():
            tmp = docs / f".{name}.tmp"
            shutil.copyfile(src, tmp)
            os.replace(tmp, docs / name)
            copied.append(docs / name)
    return copied


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT}/)")
    ap.add_argument("--docs", nargs="?", const=Path("docs"), type=Path, default=None, metavar="DIR",
                    help="copy the figures, videos and numbers the README shows into DIR (default docs/)")
    ap.add_argument("--only", choices=("stand", "walk"), help="only one of the two simulations")
    ap.add_argument("--seed", type=int, default=1, help="push seed (default 1)")
    ap.add_argument("--robot", default=DEFAULT_ROBOT, metavar="NAME",
                    help=f"the robot: {', '.join(robot_names())} (default {DEFAULT_ROBOT})")
    ap.add_argument("--no-video", action="store_true", help="skip the MP4 files")
    ap.add_argument("--no-strips", action="store_true", help="skip the snapshot strips (no frames rendered "
                    "without videos either)")
    args = ap.parse_args(argv)
    try:
        get_robot(args.robot)
    except BalanceEnvError as exc:
        ap.error(str(exc))
    which = (args.only,) if args.only else ("stand", "walk")
    t0 = time.perf_counter()
    reproduce(args.out, which, args.seed, not args.no_video, not args.no_strips, args.robot)
    print(f"done in {time.perf_counter() - t0:.0f} s; files in {args.out}/")
    if args.docs is not None:
        copied = copy_to_docs(args.out, args.docs)
        print(f"copied {len(copied)} files into {args.docs}/: {', '.join(p.name for p in copied)}")


if __name__ == "__main__":
    main()
