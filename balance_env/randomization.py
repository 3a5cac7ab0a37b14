"""Training-time domain randomisation: mixtures of worlds, and the named training
distributions drawn from the benchmark suites' families.

A :class:`WorldMixture` is a list of :class:`~balance_env.world.WorldConfig` (with
weights); every reset picks one component, then draws a world from it.  ``BalanceEnv``
takes one as ``world=`` (or a plain list of configs / dicts: equal weights).

:data:`TRAINING_WORLDS` names the distributions the learned layer trains on:
the same families as the discriminating suites (:mod:`balance_env.benchmark.suites`),
on the ``-v2`` ids' realistic base (:data:`~balance_env.world.REALISTIC_WORLD`: creep-free
contact, estimated COG).  They are *distributions*, not the suites' scenario lists: an
agent trained on them meets worlds of the same kind as the suites', from its own seeds,
never the suites' scenarios themselves.

===============  =====================================================================
``model_error``  link masses and inertias × U[0.9, 1.1], every link's COM ± 3 mm per
                 axis, the trunk's COM shifted 25 mm in a uniform horizontal direction
                 (the model-error suites' robot)
``soft_servo``   servos kp × U[0.2, 0.5] (400–1000 N m/rad), kv/kp kept (the
                 soft-servo suites' robot)
``nominal``      the nominal robot (the sustained-push suite's)
``mixed``        the three above, weights 0.4, 0.4, 0.2
===============  =====================================================================
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .robot_spec import RobotSpec
from .world import REALISTIC_WORLD, WorldConfig, WorldSample

__all__ = ["WorldMixture", "TRAINING_WORLDS", "training_world"]


@dataclasses.dataclass(frozen=True)
class WorldMixture:
    """A mixture of world distributions: each reset picks component ``k`` with
    probability ``weights[k]`` (one uniform number against the cumulative weights;
    nothing drawn with a single component), then draws from it.

    Attributes:
        components: the :class:`WorldConfig` s (or their dicts), at least one.
        weights: one positive weight per component (normalised); default equal.
    """

    components: tuple[WorldConfig, ...]
    weights: tuple[float, ...] | None = None

    def __post_init__(self):
        comps = self.components
        if isinstance(comps, (str, bytes, Mapping)) or not isinstance(comps, Sequence) or len(comps) == 0:
            raise BalanceEnvValueError(f"a world mixture needs a non-empty list of world configs, got {comps!r}")
        object.__setattr__(self, "components", tuple(WorldConfig.coerce(c) for c in comps))
        w = self.weights
        if w is None:
            w = (1.0,) * len(comps)
        try:
            w = tuple(float(x) for x in w)
        except (TypeError, ValueError):
            raise BalanceEnvValueError(f"world mixture weights must be numbers, got {self.weights!r}") from None
        if len(w) != len(comps) or not all(np.isfinite(x) and x > 0 for x in w):
            raise BalanceEnvValueError(f"world mixture weights must be {len(comps)} positive finite numbers "
                                       f"(one per component), got {self.weights!r}")
        total = sum(w)
        object.__setattr__(self, "weights", tuple(x / total for x in w))

    @classmethod
    def coerce(cls, value) -> WorldMixture:
        """A :class:`WorldMixture`, a list of configs/dicts (equal weights), or a dict
        ``{"components": [...], "weights": [...]}``."""
        if isinstance(value, cls):
            return value
        if isinstance(value, Mapping):
            bad = set(value) - {"components", "weights"}
            if bad:
                raise BalanceEnvValueError(f"unknown world mixture key(s) {sorted(bad)}; allowed: components, weights")
            return cls(value.get("components", ()), value.get("weights"))
        if isinstance(value, (list, tuple)):
            return cls(tuple(value))
        raise BalanceEnvTypeError(f"a world mixture must be a WorldMixture, a list or a dict, got "
                                  f"{type(value).__name__}")

    def choose(self, rng: np.random.Generator) -> WorldConfig:
        """The component for one episode (one uniform draw; none with one component)."""
        if len(self.components) == 1:
            return self.components[0]
        u = float(rng.uniform())
        acc = 0.0
        for comp, w in zip(self.components, self.weights):
            acc += w
            if u < acc:
                return comp
        return self.components[-1]

    def draw(self, spec: RobotSpec, rng: np.random.Generator, **kw: Any) -> WorldSample:
        """One world: :meth:`choose` a component, then its :meth:`WorldConfig.draw`."""
        return self.choose(rng).draw(spec, rng, **kw)

    def as_dict(self) -> dict:
        return {"components": [c.as_dict() for c in self.components], "weights": list(self.weights)}


_MODEL_ERROR = {**REALISTIC_WORLD, "mass_scale": 0.1, "link_com_offset": 0.003, "trunk_com_shift": 0.025}
_SOFT_SERVO = {**REALISTIC_WORLD, "kp_scale": (0.2, 0.5)}
_NOMINAL = dict(REALISTIC_WORLD)

#: The named training distributions (a :class:`WorldMixture` dict each).
TRAINING_WORLDS: dict[str, dict] = {
    "model_error": {"components": [_MODEL_ERROR]},
    "soft_servo": {"components": [_SOFT_SERVO]},
    "nominal": {"components": [_NOMINAL]},
    "mixed": {"components": [_MODEL_ERROR, _SOFT_SERVO, _NOMINAL], "weights": [0.4, 0.4, 0.2]},
}


def training_world(name: str) -> WorldMixture:
    """The training distribution ``name`` of :data:`TRAINING_WORLDS`."""
    if name not in TRAINING_WORLDS:
        raise BalanceEnvValueError(f"unknown training world {name!r}; known: {', '.join(TRAINING_WORLDS)}")
    return WorldMixture.coerce(TRAINING_WORLDS[name])
