"""Plain data for YAML: :func:`to_plain` (numpy scalars and arrays, tuples, paths → plain
Python) and :func:`dump_yaml` (the form of every YAML file a run writes).

A leaf module (numpy and yaml only), so that :mod:`.files` and :mod:`.models` share it
without importing each other.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml

__all__ = ["to_plain", "dump_yaml"]


def to_plain(obj):
    """Numpy scalars/arrays, tuples and Paths → plain YAML-able Python."""
    if isinstance(obj, dict):
        return {str(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (str, Path)):
        return str(obj)  # also str subclasses such as torch's TorchVersion
    if obj is None or isinstance(obj, (bool, int, float)):
        return obj
    return repr(obj)


def dump_yaml(data) -> str:
    return yaml.safe_dump(to_plain(data), sort_keys=False, default_flow_style=None, width=110)
