#!/usr/bin/env python
"""Fall rates and push-recovery envelopes of every controller on identical, seeded
push benchmarks.

Each suite is a deterministic scenario list made from ``--seed`` (see
``balance_env.benchmark``); every controller runs on that same list, and its SHA-256 is
stored with the results.  For each suite, under ``--out/<suite>/``:

  manifest.json    the suite, seed, scenario list and its hash, the code's hash
  episodes.jsonl   one line per (controller, scenario): fallen, time of fall, max COG
                   error, min ZMP margin, peak joint torque (appended and fsync'ed
                   line by line: an interrupted run loses nothing already written)
  summary.json     fall rate per controller and level with a 95 % Wilson interval,
                   critical level (fall rate crossing 50 %), written atomically
  summary.md       the Markdown table that is also printed
  fall_rate.png / envelope.png

With no arguments: the standard comparison (stand-levels and walk-levels, 4 episodes
per level) of open_loop, cog_jacobian and the bundled agents in agents/pretrained/ that
were trained on the suite's pattern.

Examples:
  python evaluate.py
  python evaluate.py --suite envelope --controllers open_loop,cog_jacobian --workers 2
  python evaluate.py --suite stand-levels --episodes 20 --resume
  python evaluate.py --controllers cog_jacobian,ppo:agents/pretrained/stand_residual_ppo/model.zip
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from pathlib import Path

DEFAULT_SUITES = "stand-levels,walk-levels"
PRETRAINED = Path(__file__).resolve().parent / "agents" / "pretrained"


PRESENTATION_ONLY = {"plots.py", "paper.py", "render.py"}


def code_hash() -> str:
    """Hash of the package's sources and assets that decide results (not the plotting
    and rendering modules): results from other code are stale."""
    import balance_env

    root = Path(balance_env.__file__).parent
    h = hashlib.sha256()
    files = [p for p in root.glob("*.py") if p.name not in PRESENTATION_ONLY] + list(root.glob("assets/*.xml"))
    for p in sorted(files):
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def bundled_agents(suite: str | None = None) -> list[str]:
    """``algo:path`` of every agent under agents/pretrained/<name>/ (config.yml + model.zip);
    with ``suite``, only those trained on that suite's pattern (Stand ids for the
    stand-* suites, Walk ids for the walk-* suites; all for the envelope)."""
    import yaml

    out = []
    for cfg_path in sorted(PRETRAINED.glob("*/config.yml")):
        model = cfg_path.parent / "model.zip"
        if not model.is_file():
            continue
        cfg = yaml.safe_load(cfg_path.read_text())
        env_id = str(cfg.get("env_id", ""))
        if suite is not None and suite != "envelope":
            wanted = "Stand" if suite.startswith("stand") else "Walk"
            if wanted not in env_id:
                continue
        algo = str(cfg.get("algo", "ppo"))
        out.append(f"{algo}:{model.relative_to(Path.cwd()) if model.is_relative_to(Path.cwd()) else model}")
    return out


def _task(args):
    controller, scenario_dict, envelope = args
    from balance_env.benchmark import Scenario, envelope_search, run_episode

    sc = Scenario(**{**scenario_dict, "pushes": tuple(scenario_dict["pushes"]),
                     "mass_factors": tuple(scenario_dict["mass_factors"]) if scenario_dict["mass_factors"] else None,
                     "trunk_com_offset": tuple(scenario_dict["trunk_com_offset"])
                     if scenario_dict["trunk_com_offset"] else None})
    res = envelope_search(controller, sc) if envelope else run_episode(controller, sc)
    return controller, scenario_dict["index"], res


def _map(tasks, workers: int, backend: str):
    """Results in task order, as they become available."""
    if backend == "ray":
        try:
            import ray
        except ImportError as exc:
            raise SystemExit("--backend ray needs Ray: pip install 'balance_env[ray]'") from exc
        if not ray.is_initialized():
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        remote = ray.remote(_task)
        refs = [remote.remote(t) for t in tasks]
        for ref in refs:
            yield ray.get(ref)
        return
    if workers <= 1:
        for t in tasks:
            yield _task(t)
        return
    import multiprocessing as mp

    # fork where the platform has it: workers start in milliseconds instead of re-importing
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    with ctx.Pool(workers) as pool:
        yield from pool.imap(_task, tasks, chunksize=1)


def _read_done(path: Path, scenario_hash: str) -> list[dict]:
    """Complete lines of an episodes file (a torn last line is cut off)."""
    if not path.exists():
        return []
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        data = data[: data.rfind(b"\n") + 1]
        with open(path, "r+b") as f:
            f.truncate(len(data))
    out = []
    for line in data.decode().splitlines():
        if line.strip():
            rec = json.loads(line)
            if rec["scenario_hash"] != scenario_hash:
                raise SystemExit(f"{path} holds results of another scenario list ({rec['scenario_hash'][:12]} "
                                 f"vs {scenario_hash[:12]}); refusing to mix them: use another --out")
            out.append(rec)
    return out


def atomic_write(path: Path, text: str) -> None:
    from balance_env.fileio import atomic_write as _write

    _write(path, text)


def run_suite(suite: str, controllers: list[str], episodes: int, seed: int, out: Path, workers: int,
              resume: bool, backend: str, plots: bool, progress: bool = True) -> dict:
    from tqdm import tqdm

    from balance_env.benchmark import make_suite, markdown_table, scenario_hash, summarize

    scenarios = make_suite(suite, episodes, seed)
    h = scenario_hash(scenarios)
    d = out / suite
    d.mkdir(parents=True, exist_ok=True)
    manifest = {"suite": suite, "seed": seed, "episodes": episodes, "scenario_hash": h, "code": code_hash(),
                "scenarios": [s.as_dict() for s in scenarios]}
    mpath, epath = d / "manifest.json", d / "episodes.jsonl"
    if mpath.exists():
        old = json.loads(mpath.read_text())
        if not resume:
            raise SystemExit(f"{d} already holds results; pass --resume to continue them or choose another --out")
        if old["scenario_hash"] != h:
            raise SystemExit(f"{d} holds another scenario list (hash {old['scenario_hash'][:12]}, this run "
                             f"{h[:12]}: suite/seed/episodes differ); refusing to compare: use another --out")
        if old.get("code") != manifest["code"]:
            raise SystemExit(f"{d} was produced by other code ({old.get('code')} vs {manifest['code']}); "
                             "its results would be stale: use another --out")
    else:
        atomic_write(mpath, json.dumps(manifest, indent=1))
    done = _read_done(epath, h) if resume else []
    have = {(r["controller"], r["index"]) for r in done}
    envelope = suite == "envelope"
    tasks = [(c, s.as_dict(), envelope) for c in controllers for s in scenarios if (c, s.index) not in have]
    by_index = {s.index: s for s in scenarios}
    t0 = time.perf_counter()
    bar = tqdm(total=len(tasks) + len(have), initial=len(have), desc=suite, unit="ep", disable=not progress,
               file=sys.stderr)
    with open(epath, "a") as f:
        for controller, index, res in _map(tasks, workers, backend):
            sc = by_index[index]
            rec = {"scenario_hash": h, "suite": suite, "controller": controller, "index": index,
                   "level": sc.level, "pattern": sc.pattern, "pushes": list(sc.pushes), **res}
            f.write(json.dumps(rec) + "\n")
            f.flush()
            os.fsync(f.fileno())
            done.append(rec)
            bar.update(1)
    bar.close()
    summary = summarize([r for r in done if r["controller"] in controllers], h)
    summary["controllers"] = {c: summary["controllers"][c] for c in controllers if c in summary["controllers"]}
    summary.update(suite=suite, seed=seed, episodes=episodes, wall_s=time.perf_counter() - t0)
    table = markdown_table(summary, suite)
    atomic_write(d / "summary.json", json.dumps(summary, indent=1))
    atomic_write(d / "summary.md", f"### {suite} (seed {seed}, scenario hash {h[:12]})\n\n{table}\n")
    if plots:
        from balance_env.plots import plot_envelope, plot_fall_rates

        (plot_envelope if envelope else plot_fall_rates)(summary, d / ("envelope.png" if envelope else "fall_rate.png"))
    print(f"\n### {suite} (seed {seed}, scenario hash {h[:12]})\n\n{table}\n", flush=True)
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default=DEFAULT_SUITES, help=f"comma-separated suites (default {DEFAULT_SUITES})")
    ap.add_argument("--controllers", default=None,
                    help="comma-separated: open_loop, cog_jacobian, legs_only, ankles_only, cog_jacobian_clamped, "
                         "cog_jacobian_world, cog_jacobian_guarded, joint_residual, ppo:PATH, sac:PATH "
                         "(default: open_loop, cog_jacobian and the bundled agents)")
    ap.add_argument("--episodes", type=int, default=4, help="episodes per level (level suites) or in all (default 4)")
    ap.add_argument("--seed", type=int, default=0, help="scenario seed (default 0)")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder (default results/)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="parallel worker processes (default: 2, or 1 on a single core); results do not depend on it")
    ap.add_argument("--backend", choices=("process", "ray"), default="process", help="process pool or a Ray cluster")
    ap.add_argument("--resume", action="store_true", help="continue an interrupted run: done episodes are skipped")
    ap.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)

    from balance_env.benchmark import SUITES, check_controller

    suites = [s.strip() for s in args.suite.split(",") if s.strip()]
    for s in suites:
        if s not in SUITES:
            ap.error(f"unknown suite {s!r}; suites are: {', '.join(SUITES)}")
    default = args.controllers is None
    controllers = (["open_loop", "cog_jacobian", *bundled_agents()] if default
                   else [c.strip() for c in args.controllers.split(",") if c.strip()])
    try:
        for c in controllers:
            check_controller(c)
    except (ValueError, FileNotFoundError) as exc:
        ap.error(str(exc))
    if args.episodes < 1:
        ap.error(f"--episodes must be >= 1, got {args.episodes}")
    if args.workers < 1:
        ap.error(f"--workers must be >= 1, got {args.workers}")
    try:
        for s in suites:
            ctrls = ["open_loop", "cog_jacobian", *bundled_agents(s)] if default else controllers
            run_suite(s, ctrls, args.episodes, args.seed, args.out, args.workers, args.resume,
                      args.backend, not args.no_plots, not args.quiet)
    except KeyboardInterrupt:
        print("\ninterrupted: the episodes written so far are kept; rerun with --resume to continue", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
