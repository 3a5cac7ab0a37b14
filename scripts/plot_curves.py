"""Learning curves of one or more train.py sweeps (or runs), side by side: the held-out
evaluation fall rate against environment steps, one thin line per seed, the seed mean in
bold (over the seeds' k-th evaluations, at their mean step), and (``--reference``) the
zero action on the same evaluation episodes dashed.

    python scripts/plot_curves.py posture_offset=runs/walk_posture_offset \\
        joint_residual=runs/walk_joint_residual --reference posture_offset,joint_residual \\
        --out docs/learning_curves.png --json docs/learning_curves.json

Each argument is ``LABEL=PATH`` (or a PATH, labelled by its folder name).  The JSON holds
every point of every curve, the zero-action references and, per seed, the final fall
rate and the first step at or below the reference (see agents/curves.py).

``--levels cog_jacobian,cog_jacobian_robust`` also runs those controllers on every seed's
evaluation env (``zero_action_reference(run, controller=...)``), draws their seed-mean
fall rates dotted, and gives per seed the first step at or below each: the steps a
configuration needs to reach, e.g., the pure method's fall rate (issue 13's
steps-to-a-fall-rate).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from balance_env.agents.curves import (  # noqa: E402
    eval_curve,
    reference_key,
    runs_of,
    steps_to_fall_rate,
    zero_action_reference,
)

from balance_env.controllers import CONTROLLERS  # noqa: E402
from balance_env.plots import _plt, save_figure  # noqa: E402


def parse_source(s: str) -> tuple[str, Path]:
    if "=" in s:
        label, _, path = s.partition("=")
        if not label:
            raise SystemExit(f"empty label in {s!r}; expected LABEL=PATH")
        return label, Path(path)
    return Path(s).name, Path(s)


_LEVEL_STYLES = (":", (0, (5, 2, 1, 2)), (0, (1, 4)), (0, (8, 3)))


def _level(run: Path, controller: str, cache: dict) -> dict:
    """``zero_action_reference(run, controller=controller)``, run once for all the runs that
    share an evaluation env (``reference_key``)."""
    key = reference_key(run, controller)
    if key not in cache:
        cache[key] = zero_action_reference(run, controller=controller)
    return cache[key]


def collect(sources: list[tuple[str, Path]], reference: bool | set[str], levels: tuple[str, ...] = ()) -> dict:
    """``reference``: True (every source), False, or the labels that get the zero action;
    ``levels``: controllers run on every seed's evaluation env."""
    out: dict = {}
    cache: dict = {}
    for label, path in sources:
        seeds = {}
        for seed, run in runs_of(path):
            curve = eval_curve(run)
            entry = {"run": str(run), "curve": [[int(s), float(r)] for s, r in curve],
                     "final_step": curve[-1][0] if curve else None,
                     "final_fall_rate": curve[-1][1] if curve else None}
            if reference is True or (reference and label in reference):
                ref = zero_action_reference(run)
                entry["zero_action"] = ref
                entry["steps_to_zero_action_level"] = steps_to_fall_rate(curve, ref["fall_rate"])
            if levels:
                entry["levels"] = {c: _level(run, c, cache) for c in levels}
                entry["steps_to_level"] = {c: steps_to_fall_rate(curve, r["fall_rate"])
                                           for c, r in entry["levels"].items()}
            seeds[str(seed)] = entry
        out[label] = {"path": str(path), "seeds": seeds}
    return out


def plot(data: dict, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9.0, 3.6))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    drawn: set[tuple[str, float]] = set()
    for i, (label, d) in enumerate(data.items()):
        c = colours[i % len(colours)]
        curves = [s["curve"] for s in d["seeds"].values() if s["curve"]]
        for cv in curves:
            xs, ys = zip(*cv)
            ax.plot(xs, ys, color=c, alpha=0.35, lw=0.8)
        if curves:
            # the seeds' k-th evaluations, at their mean step: runs resumed before 2026-12-16
            # evaluated off the multiples of eval_freq, so their steps differ by seed
            n = min(len(cv) for cv in curves)
            xs = [float(np.mean([cv[k][0] for cv in curves])) for k in range(n)]
            mean = [float(np.mean([cv[k][1] for cv in curves])) for k in range(n)]
            ax.plot(xs, mean, color=c, lw=2.0, label=f"{label} ({len(curves)} seeds)")
        refs = [s["zero_action"]["fall_rate"] for s in d["seeds"].values() if "zero_action" in s]
        if refs:
            ax.axhline(float(np.mean(refs)), color=c, ls="--", lw=1.0,
                       label=f"{label}: zero action ({np.mean(refs):.2f})")
        for ctrl in dict.fromkeys(k for s in d["seeds"].values() for k in s.get("levels", {})):
            lv = [s["levels"][ctrl]["fall_rate"] for s in d["seeds"].values() if ctrl in s.get("levels", {})]
            level = round(float(np.mean(lv)), 6)
            if (ctrl, level) in drawn:  # sources with the same evaluation env: the same level, drawn once
                continue
            drawn.add((ctrl, level))
            style = _LEVEL_STYLES[(len(drawn) - 1) % len(_LEVEL_STYLES)]
            ax.axhline(level, color="0.35", ls=style, lw=1.0, label=f"{ctrl} on the eval walks ({level:.2f})")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("eval fall rate (held-out episodes)")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    save_figure(fig, path)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sources", nargs="+", help="LABEL=PATH or PATH: a sweep folder or a train.py run folder")
    ap.add_argument("--reference", nargs="?", const="all", default=None, metavar="LABEL,...",
                    help="also run the zero action on each seed's evaluation episodes (costs simulation time): "
                         "for every source, or for the sources with these labels (runs whose zero action is "
                         "the same controller on the same episodes need it once)")
    ap.add_argument("--levels", default="", metavar="CONTROLLER,...",
                    help="controllers (balance_env.controllers.CONTROLLERS) run on every seed's evaluation env; "
                         "their fall rates are drawn dotted and each seed's first step at or below them is given")
    ap.add_argument("--out", type=Path, default=Path("learning_curves.png"), help="PNG path")
    ap.add_argument("--json", type=Path, default=None, help="also write the curves and references here")
    args = ap.parse_args(argv)
    sources = [parse_source(s) for s in args.sources]
    reference: bool | set[str] = False
    if args.reference == "all":
        reference = True
    elif args.reference:
        reference = set(args.reference.split(","))
        unknown = reference - {label for label, _ in sources}
        if unknown:
            raise SystemExit(f"--reference: no source labelled {', '.join(sorted(unknown))}; labels: "
                             f"{', '.join(label for label, _ in sources)}")
    levels = tuple(c for c in args.levels.split(",") if c)
    unknown = [c for c in levels if c not in CONTROLLERS]
    if unknown:
        raise SystemExit(f"--levels: unknown controller(s) {', '.join(unknown)}; known: {', '.join(CONTROLLERS)}")
    data = collect(sources, reference, levels)
    plot(data, args.out)
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.json.with_suffix(args.json.suffix + ".tmp")
        tmp.write_text(json.dumps(data, indent=1) + "\n")
        tmp.replace(args.json)
    for label, d in data.items():
        for seed, s in d["seeds"].items():
            ref = s.get("zero_action")
            last = "none" if s["final_fall_rate"] is None else f"{s['final_fall_rate']:.2f}"
            print(f"{label} seed {seed}: {len(s['curve'])} evaluations, last {last} at step "
                  f"{s['final_step']}" + (f"; zero action {ref['fall_rate']:.2f} ({ref['falls']}/{ref['episodes']})"
                                          if ref else ""))
            for ctrl, lv in s.get("levels", {}).items():
                print(f"    {ctrl} on its walks {lv['fall_rate']:.2f} ({lv['falls']}/{lv['episodes']}); "
                      f"first reached at step {s['steps_to_level'][ctrl]}")


if __name__ == "__main__":
    main()
