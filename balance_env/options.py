"""Building the small frozen option dataclasses (push and world configs) from dicts."""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

T = TypeVar("T")

__all__ = ["from_dict"]


def from_dict(cls: type[T], value: dict[str, Any], label: str) -> T:
    """``cls(**value)``, with a clear error naming unknown keys and the allowed ones;
    lists become tuples (JSON and YAML give lists for ranges)."""
    allowed = {f.name for f in dataclasses.fields(cls)}
    bad = set(value) - allowed
    if bad:
        raise ValueError(f"unknown {label} option(s) {sorted(bad)}; allowed: {sorted(allowed)}")
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})
