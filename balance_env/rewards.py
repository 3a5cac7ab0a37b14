"""The environment's reward: weighted terms, each reported in ``info["reward_<name>"]``.

Per control step, with the weights ``w`` (defaults :data:`REWARD_TERMS`)::

    r = w_alive                                           alive      (every step)
      + w_com        · exp(−(‖ᶜᵐᵈx_G − x_G‖ / 1 cm)²)      com        COG tracking
      + w_pattern    · exp(−(‖ʳᵉᶠθ − ᶜᵐᵈθ‖ / 0.1 rad)²)   pattern    closeness to the pattern
      + w_zmp_margin · clip(ZMP margin / 2 cm, −1, 1)     zmp_margin measured ZMP inside the support polygon
      + w_fall       (on the step that falls only; w_fall < 0)   fall

The ZMP margin is the signed distance (m) of the measured ZMP inside the polygon of the
loaded soles (−2 cm when no sole is loaded or the ZMP is undefined).  **Healthy / fallen
rule**: the step is healthy unless :func:`balance_env.sim.fallen` holds after its last
tick (trunk below 60 % of its standing height, tilted over 45°, or a body other than
the feet on the floor); a physics blow-up counts as a fall and its reward is ``w_fall``
alone.  The terms are added in the order above.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .options import real
from .pattern import PatternSample
from .robot import RobotSpec
from .sensors import Measurement
from .support import support_margin

__all__ = ["REWARD_TERMS", "Reward"]

#: The default weight of every term.
REWARD_TERMS = {"alive": 1.0, "com": 0.5, "pattern": 0.25, "zmp_margin": 0.25, "fall": -10.0}


class Reward:
    """The weighted reward terms; ``weights`` overrides any of :data:`REWARD_TERMS`."""

    def __init__(self, spec: RobotSpec, weights: dict[str, Any] | None = None):
        if weights is not None and not isinstance(weights, dict):
            raise BalanceEnvTypeError(f"reward_weights must be a dict of term -> weight, got {weights!r}")
        weights = dict(weights or {})
        bad = set(weights) - set(REWARD_TERMS)
        if bad:
            raise BalanceEnvValueError(f"unknown reward term(s) {sorted(bad)}; allowed: {list(REWARD_TERMS)}")
        self.spec = spec
        self.weights = {k: real(weights.get(k, v), f"reward_weights[{k!r}]") for k, v in REWARD_TERMS.items()}

    def terms(self, meas: Measurement, sample: PatternSample, theta_ref: np.ndarray, fell: bool) -> dict[str, float]:
        """Each weighted term of one step (``fall`` is 0 unless ``fell``)."""
        w = self.weights
        e = float(np.linalg.norm(sample.com - meas.com))
        dev = float(np.linalg.norm(np.asarray(theta_ref) - sample.theta))
        return {
            "alive": w["alive"],
            "com": w["com"] * np.exp(-((e / 0.01) ** 2)),
            "pattern": w["pattern"] * np.exp(-((dev / 0.1) ** 2)),
            "zmp_margin": w["zmp_margin"] * float(np.clip(self.zmp_margin(meas) / 0.02, -1.0, 1.0)),
            "fall": w["fall"] if fell else 0.0,
        }

    def unstable_terms(self) -> dict[str, float]:
        """The terms of a step on which the physics blew up: the fall alone."""
        return {k: (self.weights["fall"] if k == "fall" else 0.0) for k in REWARD_TERMS}

    @staticmethod
    def total(terms: dict[str, float]) -> float:
        """The sum in the documented order (alive first)."""
        r = terms["alive"] + terms["com"]
        r += terms["pattern"]
        r += terms["zmp_margin"]
        if terms["fall"]:
            r += terms["fall"]
        return float(r)

    def zmp_margin(self, meas: Measurement) -> float:
        """Signed distance (m) of the measured ZMP inside the loaded soles' polygon."""
        if not np.isfinite(meas.zmp[0]):
            return -0.02
        contact = meas.sole_force > 1e-3
        if not contact.any():
            return -0.02
        return support_margin(meas.sole_pos, meas.sole_rot, self.spec.sole_half_extents, contact, meas.zmp)
