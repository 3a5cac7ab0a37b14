"""The N-step capturability bound of HOAP-1, standing and at mid single support of the
default walk (``balance_env.capturability``).

Prints, per push direction (the envelope's 8), ``J_cap``, the LIPM bounds ``J_0`` (no
step), ``J_1``, ``J_2`` and ``J_∞`` (N·s), the statue's factor (its measured critical push
over ``J_cap``, standing) and the bounds scaled by it, and the first step of the binding
case (stance foot, landing displacement, swing time); then the step limits it used
(reach per direction and what stops it, the fastest swing) and, with ``--sensitivity``,
how the bound moves with the COG placement for the reach and a lowered COG.  Takes
seconds (the walk pattern's IK is the slowest part).  Usage::

    python scripts/capturability_table.py [--markdown] [--com-at stance|sole_edge|midway|FRACTION]
        [--lower 0.01] [--lift 0.02] [--sensitivity]
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys

import numpy as np

from balance_env import capturability as cap
from balance_env.benchmark.suites import _mid_single_support
from balance_env.errors import BalanceEnvValueError
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.world import HOAP_JOINT_SPEED_LIMIT

#: The offline planner's swing profile under the 5 rad/s limit (issue 21): step length (m) -> s.
PLANNER_SWING = {0.04: 0.34, 0.06: 0.42, 0.08: 0.58}


def table(header: list[str], rows: list[list[str]], markdown: bool) -> str:
    if markdown:
        lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
        return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])
    widths = [max(len(x) for x in col) for col in zip(header, *rows)]
    fmt = lambda r: "  ".join(x.rjust(w) for x, w in zip(r, widths))  # noqa: E731
    return "\n".join([fmt(header), fmt(["-" * w for w in widths])] + [fmt(r) for r in rows])


def f2(x: float) -> str:
    return "–" if not np.isfinite(x) else f"{x:.2f}"


def bounds_table(b: cap.CaptureBounds, factors: np.ndarray, markdown: bool) -> str:
    n = list(b.steps)
    j1, jinf = n.index(1), n.index(math.inf)
    header = ["direction", "J_cap", "J_0", "J_1", "J_2", "J_∞", "statue ×", "J_1 scaled", "J_∞ scaled",
              "1st step: stance", "Δ (cm)", "swing (s)"]
    rows = []
    for i, a in enumerate(b.directions):
        d = b.step[i, j1]
        step = "–" if not np.all(np.isfinite(d)) else f"({100 * d[0]:+.1f}, {100 * d[1]:+.1f})"
        rows.append([f"{math.degrees(a):.0f}° {cap.DIRECTION_NAMES[i]}", f2(b.j_cap[i]),
                     *(f2(b.impulse[i, n.index(k)]) for k in (0, 1, 2, math.inf)), f"{factors[i]:.2f}",
                     f2(factors[i] * b.impulse[i, j1]), f2(factors[i] * b.impulse[i, jinf]),
                     b.stance[i, j1] or "no step", step, f2(b.swing_time[i, j1])])
    return table(header, rows, markdown)


def limits_table(named: dict[str, cap.StepLimits], markdown: bool) -> str:
    header = ["direction"] + [f"{k}: reach (cm), stopped by, swing (s)" for k in named]
    rows = []
    for i, a in enumerate(cap.DIRECTIONS):
        row = [f"{math.degrees(a):.0f}° {cap.DIRECTION_NAMES[i]}"]
        for lim in named.values():
            k = int(np.argmin(np.abs((lim.directions - a + math.pi) % (2 * math.pi) - math.pi)))
            L = lim.max_step_length[k]
            row.append(f"{100 * L:.1f}, {lim.limited_by[k]}, {f2(lim.min_swing_time(a, L))}")
        rows.append(row)
    return table(header, rows, markdown)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--markdown", action="store_true", help="Markdown tables")
    ap.add_argument("--com-at", default="sole_edge",
                    help="COG placement for the reach: stance, sole_edge, midway or a fraction in [0, 1]")
    ap.add_argument("--lower", type=float, default=0.0, help="lower the COG by this much (m) for the reach")
    ap.add_argument("--lift", type=float, default=0.02, help="swing apex (m)")
    ap.add_argument("--sensitivity", action="store_true", help="also the bound for other COG placements and heights")
    a = ap.parse_args()
    com_at = a.com_at if a.com_at in cap.COM_PLACEMENTS else float(a.com_at)
    md = a.markdown
    spec = hoap1()
    stand, walk = named_pattern(spec, "stand"), named_pattern(spec, "walk")
    z = float(stand.com[0, 2])
    opts = dict(lift=a.lift, com_height=(z - a.lower) if a.lower else None)
    standing = cap.capture_state(spec, stand, 0.0, name="standing", com_at=com_at, **opts)
    later = {o.stance: o.first for o in standing.options}
    t_mid = _mid_single_support(walk)
    walking = cap.capture_state(spec, walk, t_mid, name="walking", com_at=com_at, later=later, **opts)
    b_stand, b_walk = cap.capture_bounds(standing), cap.capture_bounds(walking)
    factors = cap.statue_factors(b_stand, cap.HOAP1_STATUE_LEVELS)
    lim = standing.options[0].first

    print(f"`python scripts/capturability_table.py {shlex.join(sys.argv[1:])}`".replace(" `", "`"))
    print()
    print(f"HOAP-1: m = {spec.total_mass:.2f} kg, COG {z:.4f} m above the soles, ω = {b_stand.omega:.3f} rad/s "
          f"(m ω = {spec.total_mass * b_stand.omega:.2f} kg/s); soles {200 * spec.sole_half_extents[0, 0]:.1f} × "
          f"{200 * spec.sole_half_extents[0, 1]:.1f} cm at {100 * np.linalg.norm(lim.nominal):.1f} cm spacing "
          f"(inward room {100 * lim.inward_limit:.1f} cm); swing: {HOAP_JOINT_SPEED_LIMIT:g} rad/s, "
          f"{lim.joint_acceleration_limit:.0f} rad/s² (torque limit / inertia), apex {100 * a.lift:.0f} cm; "
          f"reach with the COG at {com_at!r}" + (f", {100 * a.lower:.0f} cm lower" if a.lower else "") + ".")
    print()
    print("**Standing** (double support; the first stance foot chosen per direction), N·s; statue × = "
          "statue level / J_cap (docs/results.md envelope)\n")
    print(bounds_table(b_stand, factors, md))
    print()
    print(f"**Walking, mid single support** (t = {t_mid:g} s, right foot standing, left foot mid-swing; "
          f"COG velocity {walking.com_vel[0]:+.3f}, {walking.com_vel[1]:+.3f} m/s, capture point "
          f"{100 * (walking.icp[0] - walking.com[0]):+.2f} cm ahead of the COG), N·s; J_cap at the COG as "
          f"support.capture_impulse on the stance sole; scaled by the standing statue's factor\n")
    print(bounds_table(b_walk, factors, md))
    print()
    print("**Step limits used** (first step: standing from the right foot; walking from mid-swing; later steps "
          "standing-type), swing = the fastest swing to that reach\n")
    print(limits_table({"standing": lim, "walking": walking.options[0].first}, md))
    print()
    rows = []
    for label, kw in (("standing height, COG stance (sole centre)", dict(com_at="stance", com_height=z)),
                      ("standing height, COG sole_edge", dict(com_at="sole_edge", com_height=z)),
                      ("standing height, COG midway", dict(com_at="midway", com_height=z)),
                      ("1 cm lower, COG midway", dict(com_at="midway", com_height=z - 0.01)),
                      ("2 cm lower, COG midway", dict(com_at="midway", com_height=z - 0.02))):
        try:
            sl = cap.step_limits(spec, "right", lift=a.lift, n_directions=8, **kw)
        except BalanceEnvValueError as exc:
            rows.append([label, f"unreachable ({exc})"] + [""] * 5)
            continue
        rows.append([label, f"{100 * sl.max_step_length[0]:.1f}", sl.limited_by[0],
                     *(f2(sl.min_swing_time(0.0, L)) for L in (0.0, 0.02, 0.04, 0.06, 0.08))])
    rows.append(["offline planner (issue 21)", "", "", "", "", *(f2(PLANNER_SWING[L]) for L in (0.04, 0.06, 0.08))])
    print("**Forward step: reach and fastest swing** (s) for step lengths 0 (in place), 2, 4, 6, 8 cm\n")
    print(table(["case", "reach (cm)", "stopped by", "0", "2 cm", "4 cm", "6 cm", "8 cm"], rows, md))
    if a.sensitivity:
        print()
        rows = []
        for label, kw in (("COG stance", dict(com_at="stance")), ("COG sole_edge", dict(com_at="sole_edge")),
                          ("COG midway", dict(com_at="midway")),
                          ("COG midway, 1 cm lower", dict(com_at="midway", com_height=z - 0.01)),
                          ("COG midway, 2 cm lower", dict(com_at="midway", com_height=z - 0.02))):
            try:
                st = cap.capture_state(spec, stand, 0.0, lift=a.lift, **kw)
                lt = {o.stance: o.first for o in st.options}
                wk = cap.capture_state(spec, walk, t_mid, lift=a.lift, later=lt, **kw)
            except BalanceEnvValueError as exc:
                rows.append([label, f"unreachable ({exc})"] + [""] * 7)
                continue
            bs, bw = cap.capture_bounds(st, steps=(1, math.inf)), cap.capture_bounds(wk, steps=(1, math.inf))
            rows.append([label] + [f"{f2(x[i, 0])} / {f2(x[i, 1])}" for x in (bs.impulse, bw.impulse)
                                   for i in (0, 2, 4, 7)])
        dirs = ("0°", "90°", "180°", "315°")
        print("**Sensitivity**: J_1 / J_∞ (N·s, unscaled) for the reach's COG placement and height\n")
        print(table(["reach measured with"] + [f"standing {d}" for d in dirs] + [f"walking {d}" for d in dirs],
                    rows, md))


if __name__ == "__main__":
    main()
