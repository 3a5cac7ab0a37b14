"""The named patterns (``"stand"``, ``"walk"``) of a robot, built once per process.

:func:`named_pattern` is the one public way to get them: the environment, the
benchmark and the paper reproduction all share the same cached objects.
"""

from __future__ import annotations

import functools

from .errors import BalanceEnvValueError
from .pattern import Pattern, standing_pattern
from .robot_spec import RobotSpec
from .walking import walking_pattern

__all__ = ["PATTERNS", "named_pattern"]

#: The names :func:`named_pattern` knows.
PATTERNS = ("stand", "walk")


@functools.lru_cache(maxsize=8)
def _build(spec: RobotSpec, name: str) -> Pattern:
    return standing_pattern(spec) if name == "stand" else walking_pattern(spec)


def named_pattern(spec: RobotSpec, name: str) -> Pattern:
    """The pattern ``name`` (one of :data:`PATTERNS`) of ``spec``, cached per robot.

    ``"stand"`` holds the standing posture; ``"walk"`` is the default 10-step walk of
    :func:`balance_env.walking.walking_pattern`.  The result is immutable and shared."""
    if not isinstance(name, str) or name not in PATTERNS:
        raise BalanceEnvValueError(f"unknown pattern {name!r}; allowed: {', '.join(PATTERNS)}")
    return _build(spec, name)
