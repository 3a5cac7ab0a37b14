"""Issue 3: the balancer in closed loop on HOAP-1 (and on the second robot)."""

import numpy as np
import pytest

from balance_env.controllers import CONTROLLERS, make_controller
from balance_env.pattern import standing_pattern
from balance_env.sim import Push

from .conftest import run_closed_loop, tilt_deg


def _sole_error(meas):
    m0 = meas[0]
    slide = max(np.linalg.norm(m.sole_pos[:, :2] - m0.sole_pos[:, :2], axis=1).max() for m in meas)
    tilt = max(max(tilt_deg(R) for R in m.sole_rot) for m in meas)
    return slide, tilt


def test_standing_10s_whole_body(spec, stand):
    meas, recs, fell = run_closed_loop(spec, stand, make_controller("cog_jacobian", spec), 10.0)
    assert not fell
    err = np.array([np.linalg.norm(m.com - stand.com[0]) for m in meas[1000:]])
    assert np.sqrt(np.mean(err**2)) < 1e-3
    slide, tilt = _sole_error(meas)
    assert slide < 1e-3 and tilt < 0.5
    assert max(r.residual for r in recs) < 1e-10


def test_measurement_enters_without_feeding_servo_lag_back(spec, stand):
    """Phase 1 carries its own referential displacement, not the measured one (method.md
    §7): the servo's lag then does not re-enter the loop.  Both are run from the same
    start; the referential carry settles with a far smaller COG excursion."""
    excursion = {}
    for source in ("reference", "measured"):
        ctrl = make_controller("cog_jacobian", spec, velocity_source=source)
        meas, _, fell = run_closed_loop(spec, stand, ctrl, 3.0)
        assert not fell
        excursion[source] = max(np.linalg.norm(m.com[:2] - stand.com[0, :2]) for m in meas)
    assert excursion["reference"] * 5 < excursion["measured"]


@pytest.mark.parametrize("impulse", [0.25, 0.5, 0.75, 1.0])
def test_recovers_from_forward_pushes(spec, stand, impulse):
    t_push, dur = 1.0, 0.05
    meas, _, fell = run_closed_loop(spec, stand, make_controller("cog_jacobian", spec), 4.0,
                                    pushes=[Push(t_push, (impulse, 0.0, 0.0), dur)])
    assert not fell
    back = int((t_push + dur + 2.0) * 1000)
    after = meas[back:]
    assert max(np.linalg.norm(m.com - stand.com[0]) for m in after) < 2e-3
    assert max(max(tilt_deg(R) for R in m.sole_rot) for m in after) < 0.5  # soles flat again
    # the push did reach the robot: the measured ZMP ran forward (the ground resisted it)
    assert max(m.zmp[0] - stand.zmp[0, 0] for m in meas[1000:1200] if np.isfinite(m.zmp[0])) > 0.005


def test_world_frame_measurement_is_the_trap(spec, stand):
    """The COG measured in the world also sees the robot tipping over a sole edge; the
    fixed-foot law then turns the ankles and the robot falls from a push that the
    statue (open loop) and the sole-frame balancer survive (method.md §7)."""
    push = [Push(1.0, (1.0, 0.0, 0.0))]
    for name, falls in (("open_loop", False), ("cog_jacobian", False), ("cog_jacobian_world", True)):
        _, _, fell = run_closed_loop(spec, stand, make_controller(name, spec), 3.5, pushes=push)
        assert fell == falls, name


def _survives(spec, stand, name, impulse, direction):
    u = np.array([np.cos(direction), np.sin(direction), 0.0])
    _, _, fell = run_closed_loop(spec, stand, make_controller(name, spec), 3.5,
                                 pushes=[Push(1.0, tuple(impulse * u), 0.05)])
    return not fell


def _largest_survived(spec, stand, name, direction, lo=0.0, hi=4.0, tol=0.05):
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if _survives(spec, stand, name, mid, direction):
            lo = mid
        else:
            hi = mid
    return lo


@pytest.mark.slow
def test_guarded_variant_survives_what_open_loop_survives(spec, stand):
    """In 8 directions, at the bisection's resolution (0.05 N·s): the largest push open
    loop survives, less 0.05 N·s, is survived by the guarded variant and the pure method."""
    tol = 0.05
    for d in np.deg2rad(np.arange(0, 360, 45)):
        j_open = _largest_survived(spec, stand, "open_loop", d, tol=tol)
        assert j_open > 1.0
        assert _survives(spec, stand, "cog_jacobian_guarded", j_open - tol, d), np.rad2deg(d)
        assert _survives(spec, stand, "cog_jacobian", j_open - tol, d), np.rad2deg(d)


@pytest.mark.parametrize("name", [n for n in CONTROLLERS if n != "cog_jacobian_world"])
def test_every_controller_stands_3s(spec, stand, name):
    meas, recs, fell = run_closed_loop(spec, stand, make_controller(name, spec), 3.0)
    assert not fell
    assert np.linalg.norm(meas[-1].com - stand.com[0]) < 1e-3


def test_second_robot_stands_in_closed_loop(spec2):
    pat = standing_pattern(spec2)
    ctrl = make_controller("cog_jacobian", spec2)
    meas, recs, fell = run_closed_loop(spec2, pat, ctrl, 10.0)
    assert not fell
    err = np.array([np.linalg.norm(m.com - pat.com[0]) for m in meas[1000:]])
    assert np.sqrt(np.mean(err**2)) < 1e-3
    slide, tilt = _sole_error(meas)
    assert slide < 1e-3 and tilt < 0.5
    _, _, fell = run_closed_loop(spec2, pat, ctrl, 3.0, pushes=[Push(1.0, (0.5, 0.0, 0.0))])
    assert not fell


def test_nominal_model_is_separate_from_the_world(spec, stand):
    """The world may differ from the controller's belief: +10 % trunk mass in the world."""
    model = spec.make_model()
    model.body_mass[spec.trunk_body_id] *= 1.1
    ctrl = make_controller("cog_jacobian", spec)
    assert ctrl.phase2.model is not model
    meas, _, fell = run_closed_loop(spec, stand, ctrl, 3.0, model=model)
    assert not fell
    assert ctrl.phase2.model.body_mass[spec.trunk_body_id] == spec.body_masses["trunk"]


def test_unknown_controller_and_option(spec):
    with pytest.raises(ValueError, match="unknown controller 'foo'"):
        make_controller("foo", spec)
    with pytest.raises(ValueError, match="bad controller option"):
        make_controller("cog_jacobian", spec, colour="red")
