"""The environment's action modes: what an agent's action in ``[-1, 1]`` does.

An :class:`ActionMode` knows its action space, the scale options it takes, and how an
action acts on the controller: :meth:`ActionMode.apply` sets the controller's knobs
(gains, weights) and returns the keyword arguments for every tick's
``controller.step`` of the control period.  A zero action is the pure method exactly.

=================  ========================================================================
``gains``          6 numbers: phase-1 ``k_p`` (x, y, z) then ``k_d`` (x, y, z), each the
                   nominal gain times ``gain_range ** a`` (log scale; default range ×¼…×4)
``weights``        n numbers: the diagonal of ``W``, one per joint (``robot.joint_names``
                   order), each the nominal weight times ``weight_range ** a`` (×0.1…×10)
``gains_weights``  both: the 6 gains first, then the n weights
``residual``       3 numbers: added to the COG-displacement part of ``u`` every tick,
                   ``a · residual_scale`` metres per tick (default 5e-5 m/tick, i.e. up to
                   5 cm/s of extra COG velocity command)
``joint_residual`` n numbers, no balancer: ``ʳᵉᶠθ = ᶜᵐᵈθ + a · joint_residual_scale`` rad
                   (default 0.1 rad), clipped to the joint limits.  The pure-RL baseline.
``joint_offset``   n numbers, one per joint (``robot.joint_names`` order), the balancer
                   running as in every other mode: the servo targets are the balancer's
                   ``ʳᵉᶠθ + a · joint_offset_scale`` rad (default 0.1 rad, the same
                   authority as ``joint_residual``, so the two learn on equal terms),
                   clipped to the joint limits.  The balancer's own ``ʳᵉᶠθ`` is not moved
                   by the offset (it acts on the servos only), so the agent can do what
                   the mass-concentrated model ignores: swing the hips or arms for angular
                   momentum, stiffen or yield a joint, lean against a model error.
``residual_joint_offset``  both: the 3 COG residuals first, then the n joint offsets.
``posture_offset`` n numbers: ``a · joint_offset_scale`` rad added to the pattern posture
                   ``ᶜᵐᵈθ`` that phase 2 stays nearest to, so the feet and the COG
                   displacement constraints still hold and the offset acts only in
                   their null space (trunk, arms, and the legs' free directions).  Raw
                   ``joint_offset`` on the legs tilts the soles: 0.003 rad held constant
                   makes a third of the training walks fall (README).
``residual_posture_offset``  both: the 3 COG residuals first, then the n posture offsets.
                   The combined mode whose two parts both act inside the method (phase 1's
                   COG displacement, phase 2's target posture), so that neither tilts a
                   sole the way a raw joint offset does.
=================  ========================================================================

Per joint rather than per group (trunk/hips, arms, legs): a group would tie, e.g., the
two hip pitches together, and a push from the side needs them apart; the agent's network
learns any grouping it needs.

**Adding a mode.**  Subclass :class:`ActionMode` (``name``, ``size``, ``apply``) and
declare what it needs: ``uses_balancer`` (the controller is a
:class:`~balance_env.balancer.Balancer` whose knobs it sets; False: it runs without
one, open loop by default), ``offset_filter`` (its ``theta_offset`` reaches the servos,
so the env's ``action_filter`` low-passes it) and ``scale_defaults`` (the scale options
it reads, with their defaults: those of :data:`ACTION_SCALE_DEFAULTS`, or its own, which
``BalanceEnv`` / ``gym.make`` then take as keyword arguments); then
:func:`register_action_mode` it.  :func:`action_mode_names` lists every mode,
:data:`ACTION_MODES` the built-in ones.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from .controllers import Controller
from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .options import real
from .registries import Registry

__all__ = ["ActionMode", "ACTION_MODES", "ACTION_SCALE_DEFAULTS", "make_action_mode", "register_action_mode",
           "unregister_action_mode", "action_mode_names", "action_mode_class"]

#: The scale options and their defaults.
ACTION_SCALE_DEFAULTS = {"gain_range": 4.0, "weight_range": 10.0, "residual_scale": 5e-5,
                         "joint_residual_scale": 0.1, "joint_offset_scale": 0.1}
_SCALE_LOWER = {"gain_range": 1.0, "weight_range": 1.0, "residual_scale": 0.0, "joint_residual_scale": 0.0,
                "joint_offset_scale": 0.0}


class ActionMode:
    """One action mode.

    Attributes:
        name: its name (:func:`action_mode_names`).
        uses_balancer: True: the controller is a :class:`~balance_env.balancer.Balancer`
            (the env's default ``cog_jacobian``); False (``joint_residual``): the mode
            runs without one, the controller is ``open_loop`` or a registered controller
            that is not a Balancer.
        offset_filter: whether its ``theta_offset`` goes to the servos, so that the env's
            ``action_filter`` (:class:`~balance_env.controllers.OffsetFilter`) applies.
        scale_defaults: the scale options it reads and their defaults; a name outside
            :data:`ACTION_SCALE_DEFAULTS` is an option of its own (``>= 0``).
        scales: the scale options it was given (all of :data:`ACTION_SCALE_DEFAULTS` and
            its own ones; each mode reads its own).
    """

    name: ClassVar[str] = ""
    uses_balancer: ClassVar[bool] = True
    offset_filter: ClassVar[bool] = False
    scale_defaults: ClassVar[Mapping[str, float]] = {}

    def __init__(self, n_joints: int, **scales: Any):
        self.n_joints = n_joints
        own = {k: v for k, v in self.scale_defaults.items() if k not in ACTION_SCALE_DEFAULTS}
        unknown = sorted(set(scales) - set(ACTION_SCALE_DEFAULTS) - set(own))
        if unknown:
            raise BalanceEnvValueError(f"unknown scale option(s) {unknown} of action_mode {self.name!r}; allowed: "
                                       f"{', '.join([*ACTION_SCALE_DEFAULTS, *own])}")
        merged = {**ACTION_SCALE_DEFAULTS, **own, **scales}
        self.scales = {k: real(merged[k], k, lo=_SCALE_LOWER.get(k, 0.0)) for k in (*ACTION_SCALE_DEFAULTS, *own)}
        self.space = gym.spaces.Box(-1.0, 1.0, shape=(self.size(),), dtype=np.float32)

    def size(self) -> int:
        raise NotImplementedError

    def apply(self, controller: Controller, a: np.ndarray) -> dict[str, Any]:
        """Act on ``controller`` with the (checked, clipped) action ``a``; returns the
        keyword arguments for ``controller.step`` during this control period."""
        return {}


class _Gains(ActionMode):
    name = "gains"
    scale_defaults = {"gain_range": ACTION_SCALE_DEFAULTS["gain_range"]}

    def size(self) -> int:
        return 6

    def _apply_gains(self, ctrl, a) -> None:
        scale = self.scales["gain_range"] ** a[:6]  # times the nominal gains (the env never calls set_gains)
        ctrl.scale_gains(scale[:3], scale[3:6])

    def apply(self, controller, a):
        self._apply_gains(controller, a)
        return {}


class _Weights(ActionMode):
    name = "weights"
    scale_defaults = {"weight_range": ACTION_SCALE_DEFAULTS["weight_range"]}

    def size(self) -> int:
        return self.n_joints

    def _apply_weights(self, ctrl, w) -> None:
        ctrl.set_weights(ctrl.nominal_weights * self.scales["weight_range"] ** w)

    def apply(self, controller, a):
        self._apply_weights(controller, a)
        return {}


class _GainsWeights(_Gains, _Weights):
    name = "gains_weights"
    scale_defaults = {k: ACTION_SCALE_DEFAULTS[k] for k in ("gain_range", "weight_range")}

    def size(self) -> int:
        return 6 + self.n_joints

    def apply(self, controller, a):
        self._apply_gains(controller, a)
        self._apply_weights(controller, a[6:])
        return {}


class _Residual(ActionMode):
    name = "residual"
    scale_defaults = {"residual_scale": ACTION_SCALE_DEFAULTS["residual_scale"]}

    def size(self) -> int:
        return 3

    def apply(self, controller, a):
        return {"dx_residual": a * self.scales["residual_scale"]}


class _PerJoint(ActionMode):
    """n numbers, one per joint: ``a * scales[scale]`` handed to the controller as ``keyword``."""

    keyword = ""
    scale = ""

    def size(self) -> int:
        return self.n_joints

    def apply(self, controller, a):
        return {self.keyword: a * self.scales[self.scale]}


class _JointResidual(_PerJoint):
    name = "joint_residual"
    uses_balancer = False
    offset_filter = True
    keyword, scale = "theta_offset", "joint_residual_scale"
    scale_defaults = {"joint_residual_scale": ACTION_SCALE_DEFAULTS["joint_residual_scale"]}


class _JointOffset(_PerJoint):
    name = "joint_offset"
    offset_filter = True
    keyword, scale = "theta_offset", "joint_offset_scale"
    scale_defaults = {"joint_offset_scale": ACTION_SCALE_DEFAULTS["joint_offset_scale"]}


class _ResidualJointOffset(ActionMode):
    name = "residual_joint_offset"
    offset_filter = True
    scale_defaults = {k: ACTION_SCALE_DEFAULTS[k] for k in ("residual_scale", "joint_offset_scale")}

    def size(self) -> int:
        return 3 + self.n_joints

    def apply(self, controller, a):
        return {"dx_residual": a[:3] * self.scales["residual_scale"],
                "theta_offset": a[3:] * self.scales["joint_offset_scale"]}


class _PostureOffset(_PerJoint):
    name = "posture_offset"
    keyword, scale = "posture_offset", "joint_offset_scale"
    scale_defaults = {"joint_offset_scale": ACTION_SCALE_DEFAULTS["joint_offset_scale"]}


class _ResidualPostureOffset(ActionMode):
    name = "residual_posture_offset"
    scale_defaults = {k: ACTION_SCALE_DEFAULTS[k] for k in ("residual_scale", "joint_offset_scale")}

    def size(self) -> int:
        return 3 + self.n_joints

    def apply(self, controller, a):
        return {"dx_residual": a[:3] * self.scales["residual_scale"],
                "posture_offset": a[3:] * self.scales["joint_offset_scale"]}


_MODES: dict[str, type[ActionMode]] = {m.name: m for m in (_Gains, _Weights, _GainsWeights, _Residual,
                                                           _JointResidual, _JointOffset, _ResidualJointOffset,
                                                           _PostureOffset, _ResidualPostureOffset)}
#: The built-in action modes' names (:func:`action_mode_names`: with the registered ones).
ACTION_MODES = tuple(_MODES)

_REGISTRY: Registry[type[ActionMode]] = Registry("action_mode", _MODES, listing="allowed")


def _check_mode(name: str, mode) -> None:
    if not (isinstance(mode, type) and issubclass(mode, ActionMode)):
        raise BalanceEnvTypeError(f"action mode {name!r}: register a subclass of balance_env.actions.ActionMode, "
                                  f"got {mode!r}")
    if mode.size is ActionMode.size:
        raise BalanceEnvTypeError(f"action mode {name!r} ({mode.__name__}) does not define size()")
    for k, v in mode.scale_defaults.items():
        if not isinstance(k, str):
            raise BalanceEnvTypeError(f"action mode {name!r}: scale option names are strings, got {k!r}")
        real(v, k, lo=_SCALE_LOWER.get(k, 0.0))
        if k in ACTION_SCALE_DEFAULTS and v != ACTION_SCALE_DEFAULTS[k]:
            # the env passes the shared options itself, with these defaults: another one would never apply
            raise BalanceEnvValueError(f"action mode {name!r}: {k!r} is a shared scale option, its default is "
                                       f"{ACTION_SCALE_DEFAULTS[k]!r} (ACTION_SCALE_DEFAULTS), not {v!r}; declare "
                                       "an option of the mode's own for another default")
    if not isinstance(mode.uses_balancer, bool) or not isinstance(mode.offset_filter, bool):
        raise BalanceEnvTypeError(f"action mode {name!r}: uses_balancer and offset_filter must be booleans")


def register_action_mode(mode: type[ActionMode]) -> type[ActionMode]:
    """Make the :class:`ActionMode` subclass ``mode`` available under ``mode.name``
    (``BalanceEnv(action_mode=)``, ``gym.make``, an agent's ``action_mode``); returns it,
    so it may decorate the class.  A name taken is a
    :class:`~balance_env.registries.DuplicateNameError`."""
    name = getattr(mode, "name", None)
    _check_mode(str(name), mode)
    return _REGISTRY.register(name, mode)


def unregister_action_mode(name: str) -> None:
    """Undo :func:`register_action_mode` (a built-in mode cannot be removed)."""
    _REGISTRY.unregister(name)


def action_mode_names() -> tuple[str, ...]:
    """Every action mode's name: :data:`ACTION_MODES`, then those registered."""
    return _REGISTRY.names()


def action_mode_class(name: str) -> type[ActionMode]:
    """The :class:`ActionMode` subclass of ``name`` (its declarations: ``uses_balancer``,
    ``offset_filter``, ``scale_defaults``)."""
    return _REGISTRY.get(name)


def make_action_mode(name: str, n_joints: int, **scales: Any) -> ActionMode:
    """The action mode ``name`` for a robot of ``n_joints`` joints, with its scale options
    (:data:`ACTION_SCALE_DEFAULTS` and the mode's own ``scale_defaults``)."""
    return _REGISTRY.get(name)(n_joints, **scales)
