"""Parallel speed-up of evaluate.py: the same suite with --workers 1 and --workers N.

Prints both wall times, the speed-up, and whether the two summaries are identical.

    python benchmarks/bench_evaluate.py [--workers 2] [--episodes 8] [--suite stand-levels]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _run(out: Path, workers: int, args) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, str(ROOT / "evaluate.py"), "--quiet", "--no-plots", "--suite", args.suite,
                    "--episodes", str(args.episodes), "--controllers", args.controllers, "--workers", str(workers),
                    "--out", str(out)], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--episodes", type=int, default=8)
    ap.add_argument("--suite", default="stand-levels")
    ap.add_argument("--controllers", default="open_loop,cog_jacobian")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        t1 = _run(Path(tmp) / "w1", 1, args)
        tn = _run(Path(tmp) / "wn", args.workers, args)
        s1 = json.loads((Path(tmp) / "w1" / args.suite / "summary.json").read_text())
        sn = json.loads((Path(tmp) / "wn" / args.suite / "summary.json").read_text())
        s1.pop("wall_s"), sn.pop("wall_s")
    print(f"{args.suite}, {args.episodes} episodes per level, controllers {args.controllers}")
    print(f"--workers 1: {t1:7.1f} s")
    print(f"--workers {args.workers}: {tn:7.1f} s")
    print(f"speed-up: {t1 / tn:.2f}x; identical summaries: {s1 == sn}")


if __name__ == "__main__":
    main()
