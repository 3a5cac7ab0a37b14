"""Bundle one seed of a finished train.py sweep as a pretrained agent, chosen by the rule
fixed before the results were known: the **median seed** by the final held-out fall
rate, i.e. the middle element of the seeds sorted by (final fall rate, seed number).
The final fall rate is each seed's ``final_model.zip`` on its run's own held-out
evaluation episodes (the training distribution, seeds disjoint from training and the
suites; :func:`balance_env.agents.curves.policy_evaluation`), not the last logged
``eval/fall_rate``: that one is of the model before the last PPO update, and after a
resume it can lie up to ``eval_freq`` steps before the end.  Both are recorded.

    python scripts/bundle_agent.py runs/walk_posture_offset --name walk_posture_offset_ppo

writes ``agents/pretrained/<name>_seed<k>/``: ``model.zip`` (the run's final model),
``vecnormalize.pkl``, ``config.yml``, ``result.yml``, ``progress.csv`` (the merged CSV
log), ``training_curves.png`` and ``selection.yml`` (the rule, every seed's final fall
rate and step, the chosen seed, the sweep's command).  ``ppo:<name>_seed<k>`` then
loads it, and the benchmark aggregates agents named ``*_seed<k>`` per configuration.
Refuses a sweep whose seeds have not all finished (``result.yml`` status ``completed``)
or have different totals (``n_timesteps``; the last rollout overshoots it by less than
one rollout), and an existing target (``--force`` replaces it).
"""

from __future__ import annotations

import argparse
import csv
import shutil
import sys
import tempfile
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from balance_env.agents.curves import (  # noqa: E402
    eval_curve,
    policy_evaluation,
    read_progress,
    runs_of,
    training_budget,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))  # scripts/: plot_training
from balance_env.agents.files import dump_yaml  # noqa: E402
from balance_env.agents.loading import PRETRAINED_DIR  # noqa: E402
from plot_training import main as plot_main  # noqa: E402

RULE = ("median seed by the final held-out fall rate (final_model.zip on the run's own evaluation episodes): "
        "the middle element of the seeds sorted by (final fall rate, seed)")


def choose(sweep: Path, evaluate=policy_evaluation) -> tuple[int, Path, list[dict]]:
    """(chosen seed, its run folder, one row per seed); ``evaluate(run)`` gives a seed's
    final ``{"fall_rate", "falls", "episodes"}``."""
    rows = []
    for seed, run in runs_of(sweep):
        result = yaml.safe_load((run / "result.yml").read_text()) if (run / "result.yml").is_file() else {}
        if (result or {}).get("status") != "completed":
            raise SystemExit(f"{run}: not finished (result.yml status {(result or {}).get('status')!r}); "
                             f"resume the sweep first: train.py --resume {sweep}")
        target = yaml.safe_load((run / "config.yml").read_text()).get("n_timesteps")
        if target is None or (result.get("num_timesteps") or 0) < target:
            raise SystemExit(f"{run}: {result.get('num_timesteps')} steps, short of the run's total {target}")
        rows.append({"seed": seed, "run": str(run), "num_timesteps": result.get("num_timesteps"),
                     "n_timesteps": target})
    if len({r["n_timesteps"] for r in rows}) != 1:  # the last rollout may overshoot the total, differently
        raise SystemExit(f"the seeds have different totals: { {r['seed']: r['n_timesteps'] for r in rows} }")
    for r in rows:
        run = Path(r["run"])
        curve = eval_curve(run)
        final = evaluate(run)
        budget = training_budget(run)  # result.yml's wall time is its last segment's only
        r.update({"final_fall_rate": final["fall_rate"], "final_falls": final["falls"],
                  "final_episodes": final["episodes"],
                  "last_logged_step": curve[-1][0] if curve else None,
                  "last_logged_fall_rate": curve[-1][1] if curve else None,
                  "wall_time_s": round(budget["wall_time_s"], 1), "segments": budget["segments"]})
    ordered = sorted(rows, key=lambda r: (r["final_fall_rate"], r["seed"]))
    pick = ordered[(len(ordered) - 1) // 2]
    return pick["seed"], Path(pick["run"]), rows


def write_progress(run: Path, path: Path) -> None:
    data = read_progress(run)
    steps = sorted({s for pts in data.values() for s, _ in pts})
    keys = ["time/total_timesteps"] + sorted(k for k in data if k != "time/total_timesteps")
    table = {k: dict(v) for k, v in data.items()}
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for s in steps:
            w.writerow([s] + [table[k].get(s, "") for k in keys[1:]])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", type=Path, help="a finished train.py seed sweep folder (sweep.yml, seed_<k>/)")
    ap.add_argument("--name", required=True, help="configuration name; the agent is <name>_seed<k>")
    ap.add_argument("--dest", type=Path, default=PRETRAINED_DIR, help="folder of the bundled agents")
    ap.add_argument("--force", action="store_true", help="replace an existing bundled agent of that name")
    args = ap.parse_args(argv)
    seed, run, rows = choose(args.sweep)
    target = args.dest / f"{args.name}_seed{seed}"
    if target.exists() and not args.force:
        raise SystemExit(f"{target} exists; pass --force to replace it")
    sweep_manifest = yaml.safe_load((args.sweep / "sweep.yml").read_text())
    with tempfile.TemporaryDirectory(dir=args.dest) as tmp:
        tmp = Path(tmp)
        shutil.copy2(run / "final_model.zip", tmp / "model.zip")
        for name in ("vecnormalize.pkl", "config.yml", "result.yml"):
            shutil.copy2(run / name, tmp / name)
        if (run / "config_edits.yml").is_file():  # a config corrected after training, and why
            shutil.copy2(run / "config_edits.yml", tmp / "config_edits.yml")
        write_progress(run, tmp / "progress.csv")
        (tmp / "selection.yml").write_text(dump_yaml({
            "rule": RULE, "chosen_seed": seed, "sweep": str(args.sweep), "command": sweep_manifest.get("command"),
            "seeds": rows}))
        plot_main([str(tmp), "--out", str(tmp / "training_curves.png")])
        if target.exists():
            shutil.rmtree(target)
        tmp.rename(target)
        tmp.mkdir()  # so that TemporaryDirectory's cleanup finds its folder
    for r in sorted(rows, key=lambda r: r["seed"]):
        mark = "  <- bundled" if r["seed"] == seed else ""
        print(f"seed {r['seed']}: final fall rate {r['final_fall_rate']:.3f} "
              f"({r['final_falls']}/{r['final_episodes']}) at {r['num_timesteps']} steps; "
              f"last logged {r['last_logged_fall_rate']:.2f} at {r['last_logged_step']}{mark}")
    print(f"wrote {target}")


if __name__ == "__main__":
    main()
