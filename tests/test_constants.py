"""The control tick and gravity are defined once, in :mod:`balance_env.constants`.

Read with ``ast``, not imported: no module of ``balance_env/`` but the constants module
writes gravity as a number (9.81, or 9.8 / 9.80665), and none writes the float 0.001
(also spelled ``1e-3``) except where :data:`NOT_THE_TICK` says why that number is not the
tick.  A ``dt`` / ``*_dt`` parameter with a default of 0.001 fails in particular, with
its own message: the tick's default is ``dt=None`` (meaning
:data:`balance_env.constants.TICK`).  Then, imported: every default that means the tick
resolves to :data:`~balance_env.constants.TICK`, and the robot's model runs at it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import balance_env
from balance_env.constants import TICK, G, tick_or

PACKAGE = Path(balance_env.__file__).resolve().parent
CONSTANTS = "constants.py"
GRAVITY = (9.81, 9.8, 9.80665)

#: (file relative to balance_env/, enclosing function) -> why its literal 0.001 is not the tick.
NOT_THE_TICK = {
    ("phase1.py", "_reference"): "a 1 mm floor on the COG height above the ZMP (keeps ζ finite)",
    ("rewards.py", "Reward.zmp_margin"): "a 1 mN sole-force threshold: which soles are in contact",
    ("benchmark/runner.py", "_Monitor.sample"): "a 1 mN sole-force threshold: which soles are in contact",
    ("capturability.py", "step_limits"): "a 1 mm height: whether the swing sole starts in the air",
}
#: Files other changes own, that still write the tick as a number; remove an entry once fixed.
PENDING: dict[str, str] = {}


def _modules() -> list[Path]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] != "agents":  # an installed copy of agents/ is not the core
            out.append(path)
    return out


def _is(node: ast.AST, values) -> bool:
    return (isinstance(node, ast.Constant) and isinstance(node.value, float)
            and not isinstance(node.value, bool) and node.value in values)


def _tick_name(name: str | None) -> bool:
    return name is not None and (name == "dt" or name.endswith("_dt"))


class _Finder(ast.NodeVisitor):
    """Literal gravity, literal ticks and ``dt=0.001`` defaults, with their enclosing function."""

    def __init__(self):
        self.scope: list[str] = []
        self.gravity: list[tuple[int, str]] = []
        self.ticks: list[tuple[int, str]] = []
        self.defaults: list[tuple[int, str]] = []

    def _scoped(self, node):
        self.scope.append(node.name)
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = node.args
            positional = [*a.posonlyargs, *a.args]
            pairs = list(zip(positional[len(positional) - len(a.defaults):], a.defaults))
            pairs += [(arg, d) for arg, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
            for arg, default in pairs:
                if _tick_name(arg.arg) and _is(default, (TICK,)):
                    self.defaults.append((default.lineno, f"{'.'.join(self.scope)}({arg.arg}=0.001)"))
        self.generic_visit(node)
        self.scope.pop()

    visit_FunctionDef = visit_AsyncFunctionDef = visit_ClassDef = _scoped

    def visit_Constant(self, node):
        where = ".".join(self.scope) or "<module>"
        if _is(node, GRAVITY):
            self.gravity.append((node.lineno, where))
        if _is(node, (TICK,)):
            self.ticks.append((node.lineno, where))


def _found() -> dict[str, _Finder]:
    out = {}
    for path in _modules():
        finder = _Finder()
        finder.visit(ast.parse(path.read_text(), filename=str(path)))
        out[path.relative_to(PACKAGE).as_posix()] = finder
    return out


FOUND = _found()


def test_the_walk_finds_what_it_looks_for():
    f = _Finder()
    f.visit(ast.parse("G = 9.81\ndef step(x, dt=0.001, *, sub_dt=1e-3, tol=0.001):\n    return x * 9.80665\n"
                      "class C:\n    def m(self, period_dt=0.001):\n        return 1e-3\n"))
    assert f.gravity == [(1, "<module>"), (3, "step")]
    assert f.defaults == [(2, "step(dt=0.001)"), (2, "step(sub_dt=0.001)"), (5, "C.m(period_dt=0.001)")]
    assert [w for _, w in f.ticks] == ["step", "step", "step", "C.m", "C.m"]
    assert len(FOUND) > 30 and CONSTANTS in FOUND and "benchmark/runner.py" in FOUND
    assert FOUND[CONSTANTS].gravity and FOUND[CONSTANTS].ticks  # the definitions themselves


def test_gravity_is_written_only_in_the_constants_module():
    bad = [f"balance_env/{rel}:{line} ({where}) writes gravity as a number: use balance_env.constants.G"
           for rel, f in FOUND.items() if rel != CONSTANTS for line, where in f.gravity]
    assert not bad, "\n".join(bad)


def test_no_dt_parameter_defaults_to_the_tick_written_as_a_number():
    bad = [f"balance_env/{rel}:{line} {what}: default to None (meaning balance_env.constants.TICK, "
           f"constants.tick_or(dt)) or to TICK" for rel, f in FOUND.items() if rel != CONSTANTS and rel not in PENDING
           for line, what in f.defaults]
    assert not bad, "\n".join(bad)


def test_the_tick_is_written_only_in_the_constants_module():
    bad = [f"balance_env/{rel}:{line} ({where}) writes 0.001: if it is the control tick, use "
           f"balance_env.constants.TICK; if it is not, say why in NOT_THE_TICK"
           for rel, f in FOUND.items() if rel != CONSTANTS and rel not in PENDING
           for line, where in f.ticks if (rel, where) not in NOT_THE_TICK]
    assert not bad, "\n".join(bad)


def test_the_lists_of_exceptions_are_current():
    """An entry of NOT_THE_TICK or PENDING whose literal is gone is removed."""
    stale = [f"NOT_THE_TICK {key}" for key in NOT_THE_TICK
             if key[0] not in FOUND or key[1] not in {w for _, w in FOUND[key[0]].ticks}]
    stale += [f"PENDING {rel}" for rel in PENDING if rel not in FOUND or not (FOUND[rel].ticks or FOUND[rel].defaults)]
    assert not stale, "remove these entries (nothing there writes 0.001 any more): " + ", ".join(stale)


# ---------------------------------------------------------------------- the values in use
def test_the_constants():
    assert TICK == 0.001 and G == 9.81
    assert tick_or(None) == TICK and tick_or(0.002) == 0.002


def test_the_models_run_at_the_tick_with_the_nominal_gravity(spec, spec2):
    for s in (spec, spec2):
        assert s.template.opt.timestep == TICK
        assert float(np.linalg.norm(s.template.opt.gravity)) == G


def test_defaults_that_mean_the_tick_are_the_tick(spec, stand):
    from balance_env.balancer import Balancer
    from balance_env.controllers import OffsetFilter, make_controller
    from balance_env.footsteps import FootstepPlan, plan_trajectories
    from balance_env.phase1 import PendulumGains, ReferentialCOG
    from balance_env.preview import PreviewController

    assert stand.dt == TICK
    assert stand.fz[0] == spec.total_mass * G
    assert PreviewController.design(0.25).dt == TICK
    assert PreviewController.design(0.25).g == G
    p1 = ReferentialCOG(spec.total_mass, PendulumGains.critically_damped(0.25))
    assert p1.dt == TICK and p1.g == G
    b = Balancer(spec)
    assert b._dt == TICK and b.phase1.dt == TICK
    f = OffsetFilter(make_controller("cog_jacobian", spec), tau=0.05)
    assert f._alpha == TICK / 0.05
    plan = FootstepPlan.forward(spec, n_steps=2)
    assert len(plan_trajectories(plan).support) == len(plan_trajectories(plan, dt=TICK).support)


@pytest.mark.parametrize(("period", "n_sub"), [(0.01, 10), (0.02, 20), (0.001, 1)])
def test_the_env_control_period_counts_ticks(period, n_sub):
    from balance_env import BalanceEnv
    from balance_env.errors import BalanceEnvValueError

    assert BalanceEnv._period_of(period) == (n_sub, n_sub * TICK)
    with pytest.raises(BalanceEnvValueError, match="multiple of 0.001 s"):
        BalanceEnv._period_of(0.0015)
