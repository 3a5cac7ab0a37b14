"""Every error ``balance_env`` raises on purpose is a :class:`~balance_env.errors.BalanceEnvError`.

Read with ``ast``: no ``raise`` statement in a module of ``balance_env/`` names a bare
built-in exception (``ValueError``, ``TypeError``, ``KeyError``, ``RuntimeError``,
``FileNotFoundError``, ``OSError``, ``IndexError``, ``Exception``); the package's classes
(:mod:`balance_env.errors`) subclass those built-ins, so ``except ValueError`` still
catches them.  ``NotImplementedError`` (an abstract method) and ``AttributeError`` (the
``__getattr__`` protocol) are what Python expects there and stay.  No exception class
defined in the package derives from a built-in exception without also deriving from a
``BalanceEnv*`` class (the root, ``BalanceEnvError(Exception)``, aside).  Then a few of
the errors, raised: their class, the built-in they still are, and a message naming the
bad value and what is allowed.
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import balance_env
from balance_env.constants import TICK
from balance_env.errors import (
    BalanceEnvError,
    BalanceEnvFileError,
    BalanceEnvRuntimeError,
    BalanceEnvTypeError,
    BalanceEnvValueError,
)

PACKAGE = Path(balance_env.__file__).resolve().parent
BARE = {"ValueError", "TypeError", "KeyError", "RuntimeError", "FileNotFoundError", "OSError", "IndexError",
        "LookupError", "Exception"}
BUILTIN_ERRORS = BARE | {"ArithmeticError", "AttributeError", "NotImplementedError", "PermissionError"}


def _modules() -> dict[str, ast.Module]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] != "agents":  # an installed copy of agents/ is not the core
            out[rel.as_posix()] = ast.parse(path.read_text(), filename=str(path))
    return out


MODULES = _modules()


def _name(node: ast.AST | None) -> str | None:
    """``ValueError`` for ``ValueError``, ``ValueError(...)`` and ``builtins.ValueError(...)``."""
    if isinstance(node, ast.Call):
        node = node.func
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        return node.attr
    return None


def _bare_raises(tree: ast.Module) -> list[tuple[int, str]]:
    return sorted((n.lineno, _name(n.exc)) for n in ast.walk(tree)
                  if isinstance(n, ast.Raise) and n.exc is not None and _name(n.exc) in BARE)


def test_the_walk_finds_bare_raises():
    tree = ast.parse("def f(x):\n    if x:\n        raise ValueError('x')\n    raise TypeError\n"
                     "def g():\n    try:\n        pass\n    except OSError:\n        raise\n"
                     "    raise builtins.KeyError(1) from None\n"
                     "def h():\n    raise BalanceEnvValueError('fine')\n")
    assert _bare_raises(tree) == [(3, "ValueError"), (4, "TypeError"), (10, "KeyError")]
    assert len(MODULES) > 30 and "errors.py" in MODULES and "benchmark/cli.py" in MODULES


def test_no_module_raises_a_bare_builtin_error():
    bad = [f"balance_env/{rel}:{line} raises {name}: raise the BalanceEnv{name.removesuffix('Error')}Error "
           f"of balance_env.errors (it is a {name} too), naming the bad value and what is allowed"
           for rel, tree in MODULES.items() for line, name in _bare_raises(tree)]
    assert not bad, "\n".join(bad)


def test_every_exception_class_of_the_package_is_a_balance_env_error():
    bad = []
    for rel, tree in MODULES.items():
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef) and (rel, node.name) != ("errors.py", "BalanceEnvError"):
                bases = [_name(b) or "" for b in node.bases]
                if any(b in BUILTIN_ERRORS for b in bases) and not any(b.startswith("BalanceEnv") for b in bases):
                    bad.append(f"balance_env/{rel}:{node.lineno} class {node.name}({', '.join(bases)})")
    assert not bad, "exception classes outside the BalanceEnvError hierarchy:\n" + "\n".join(bad)


# ---------------------------------------------------------------------- raised
def _raises(cls, builtin, match, fn, *args, **kwargs):
    with pytest.raises(cls, match=match) as info:
        fn(*args, **kwargs)
    assert isinstance(info.value, BalanceEnvError) and isinstance(info.value, builtin)
    return str(info.value)


def test_planner_errors(spec):
    from balance_env.footsteps import Footstep, FootstepPlan
    from balance_env.preview import PreviewController

    _raises(BalanceEnvValueError, ValueError, r"ds_fraction must lie in \(0, 1\), got 1.5",
            FootstepPlan.forward, spec, ds_fraction=1.5)
    start = FootstepPlan.forward(spec).start
    _raises(BalanceEnvValueError, ValueError, r"at least one step, got steps=\(\)", FootstepPlan, start=start, steps=())
    _raises(BalanceEnvValueError, ValueError, "'right' or 'left', got 'middle'",
            FootstepPlan, start=start, steps=(Footstep("middle", 0.04, 0.0, 0.0),))
    _raises(BalanceEnvValueError, ValueError, "q_x must be finite and non-negative, got -1.0",
            PreviewController.design, 0.25, q_x=-1.0)
    _raises(BalanceEnvValueError, ValueError, r"horizon must be at least one period dt = 0.001 s, got 0.0001 s",
            PreviewController.design, 0.25, horizon=1e-4)
    preview = PreviewController.design(0.25, horizon=0.1)
    _raises(BalanceEnvValueError, ValueError, "non-finite values", preview.track, np.array([0.0, np.nan]))


def test_controller_errors(spec):
    from balance_env.kinematics import rotation_error
    from balance_env.phase1 import PendulumGains, ReferentialCOG
    from balance_env.phase2 import _as_arrays
    from balance_env.support import support_margin, support_polygon
    from balance_env.wls import constrained_wls

    _raises(BalanceEnvValueError, ValueError, r"kp must be 3 finite non-negative gains \(x, y, z\), got \(1, 2\)",
            PendulumGains, kp=(1, 2), kd=(0, 0, 0))
    gains = PendulumGains.critically_damped(0.25)
    _raises(BalanceEnvValueError, ValueError, r"mass \(kg\) and dt \(s\) must be positive, got mass=6.5, dt=0.0",
            ReferentialCOG, 6.5, gains, 0.0)
    _raises(BalanceEnvValueError, ValueError, "kp_scale=.*kd_scale=", ReferentialCOG(6.5, gains).scale_gains,
            [1, 1, -1], [1, 1, 1])
    p1 = ReferentialCOG(6.5, gains, clamp=True)
    p1.reset(np.zeros(3), np.zeros(3))
    _raises(BalanceEnvValueError, ValueError, "got polygon=None", p1.step, np.zeros(3), np.zeros(3), np.zeros(3), 60.0)
    _raises(BalanceEnvTypeError, TypeError, "expected an array of numbers", _as_arrays, ["a", "b"])
    _raises(BalanceEnvValueError, ValueError, r"must be 3×3 \(or 9 numbers\)", rotation_error, np.eye(2), np.eye(3))
    _raises(BalanceEnvValueError, ValueError, "shape mismatch", constrained_wls, np.zeros(3), np.ones(3),
            np.zeros((2, 2)), np.zeros(2))
    pos, rot, half = np.zeros((2, 3)), np.stack([np.eye(3)] * 2), np.full((2, 2), 0.05)
    _raises(BalanceEnvValueError, ValueError, r"in_contact=\(False, False\)", support_polygon, pos, rot, half,
            (False, False))
    _raises(BalanceEnvValueError, ValueError, r"in_contact=\(False, False\)", support_margin, pos, rot, half,
            np.array([False, False]), np.zeros(2))


def test_pattern_errors(tmp_path, stand):
    from balance_env.pattern import Pattern

    _raises(BalanceEnvFileError, FileNotFoundError, "pattern file not found", Pattern.load, tmp_path / "none.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not an npz")
    _raises(BalanceEnvValueError, ValueError, "not a valid pattern file", Pattern.load, bad)
    import dataclasses

    _raises(BalanceEnvValueError, ValueError, "'hold' or 'loop', got 'stop'", dataclasses.replace, stand, end="stop")


def test_walking_ik_that_does_not_converge(spec):
    from balance_env.walking import _solve_ik, _Targets

    stand_pos = np.array([[0.0, -0.04, 0.0], [0.0, 0.04, 0.0]])
    targets = _Targets(stand_pos[None], np.stack([np.eye(3)] * 2)[None], np.array([[0.0, 0.0, 5.0]]),
                       np.eye(3)[None])  # a COG 5 m up: out of reach
    msg = _raises(BalanceEnvRuntimeError, RuntimeError, "walking IK did not converge", _solve_ik, spec, targets,
                  1e-9, 2, TICK)
    assert "ik_max_iter=2" in msg
