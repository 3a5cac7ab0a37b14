"""The N-step capturability bound (balance_env.capturability) against hand-computed values.

Hand cases use ω = 1 (a COG ``G`` metres above the ground) and round numbers; the
HOAP-1 cases check ``J_0 = J_cap``, monotonicity in N, the reach and the swing time, and
the polygon machinery against an independent linear-programming membership test.
"""

import math

import mujoco
import numpy as np
import pytest
from scipy.optimize import linprog

from balance_env import capturability as cap
from balance_env.benchmark.suites import _mid_single_support
from balance_env.constants import G
from balance_env.errors import BalanceEnvError, BalanceEnvValueError
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.support import capture_impulse, convex_hull, support_polygon

LN2 = math.log(2.0)  # with ω = 1, a step time of ln 2 gives e = e^{−ωT} = 1/2


# ---------------------------------------------------------------------- the scalar model
def test_koolen_distances_by_hand():
    # r = 0.1, l = 0.5, e = 1/2: d_1 = 0.1 + 0.5/2, d_2 = 0.1 + 0.5 (1/2 + 1/4), d_∞ = 0.1 + 0.5
    expected = [0.1, 0.35, 0.475, 0.5375]
    for n, d in enumerate(expected):
        assert cap.capture_distance(n, 0.1, 0.5, LN2, 1.0) == pytest.approx(d, abs=1e-15)
    assert cap.capture_distances(3, 0.1, 0.5, LN2, 1.0) == pytest.approx(expected, abs=1e-15)
    assert cap.capture_distance(math.inf, 0.1, 0.5, LN2, 1.0) == pytest.approx(0.6, abs=1e-15)


def test_recursion_equals_closed_form_and_tends_to_the_limit():
    r, l, t, w = 0.0475, 0.08, 0.24, 6.3
    rec = cap.capture_distances(40, r, l, t, w)
    closed = [cap.capture_distance(n, r, l, t, w) for n in range(41)]
    assert rec == pytest.approx(closed, rel=1e-13)
    assert np.all(np.diff(rec) >= 0) and np.all(np.diff(rec[:10]) > 0)  # monotone in N (flat in rounding)
    assert rec[-1] == pytest.approx(cap.capture_distance(math.inf, r, l, t, w), rel=1e-13)


def test_point_foot():
    # d_0 = 0: the capture point must sit exactly on the foot; each step adds l e^k
    e = math.exp(-2.0 * 0.3)
    assert cap.capture_distance(0, 0.0, 0.2, 0.3, 2.0) == 0.0
    assert cap.capture_distance(1, 0.0, 0.2, 0.3, 2.0) == pytest.approx(0.2 * e, rel=1e-14)
    assert cap.capture_distance(2, 0.0, 0.2, 0.3, 2.0) == pytest.approx(0.2 * (e + e * e), rel=1e-14)
    assert cap.capture_distance(math.inf, 0.0, 0.2, 0.3, 2.0) == pytest.approx(0.2 * e / (1 - e), rel=1e-14)


def test_degenerate_cases():
    assert cap.capture_distance(5, 0.1, 0.0, 0.3, 2.0) == 0.1  # no reach: stepping adds nothing
    assert cap.capture_distance(3, 0.1, 0.2, 0.0, 2.0) == pytest.approx(0.7)  # instant steps: r + N l
    assert cap.capture_distance(math.inf, 0.1, 0.2, 0.0, 2.0) == math.inf


@pytest.mark.parametrize("n", [0, 1, 2, 5, math.inf])
def test_sensitivity_against_finite_differences(n):
    args = dict(cop_reach=0.0475, max_step=0.06, step_time=0.25, omega=6.3)
    s = cap.capture_distance_sensitivity(n, **args)
    assert s.distance == cap.capture_distance(n, **args)
    for key, analytic, h in (("cop_reach", s.d_cop_reach, 1e-6), ("max_step", s.d_max_step, 1e-6),
                             ("step_time", s.d_step_time, 1e-6), ("omega", s.d_omega, 1e-5)):
        up, down = dict(args), dict(args)
        up[key] += h
        down[key] -= h
        fd = (cap.capture_distance(n, **up) - cap.capture_distance(n, **down)) / (2 * h)
        assert analytic == pytest.approx(fd, rel=1e-6, abs=1e-10), key


def test_the_issue_one_step_form():
    # issue 21: J1 = m ω (d + L e^{−ω t_s}) for the 4 cm step at 0.25 s, times the statue's 1.26 → 2.88
    spec = hoap1()
    z = float(named_pattern(spec, "stand").com[0, 2])
    w = math.sqrt(G / z)
    d = spec.sole_half_extents[0, 0]
    j1 = spec.total_mass * w * cap.capture_distance(1, d, 0.04, 0.25, w)
    assert j1 == pytest.approx(spec.total_mass * w * (d + 0.04 * math.exp(-w * 0.25)), rel=1e-14)
    assert 1.26 * j1 == pytest.approx(2.88, abs=0.005)


def test_rest_to_rest_time():
    assert cap.rest_to_rest_time(1.0, 5.0) == pytest.approx(0.2)  # no acceleration limit
    assert cap.rest_to_rest_time(1.0, 5.0, 100.0) == pytest.approx(0.2 + 0.05)  # trapezoid: d/v + v/a
    assert cap.rest_to_rest_time(0.16, 5.0, 100.0) == pytest.approx(0.08)  # triangle: 2 √(d/a)
    assert cap.rest_to_rest_time(0.25, 5.0, 100.0) == pytest.approx(0.1)  # both at d = v²/a


# ---------------------------------------------------------------------- polygons by hand (ω = 1, m = 1)
def _square(h):
    return np.array([[h, h], [-h, h], [-h, -h], [h, -h]], dtype=float)


def _limits(stance, nominal, radius, inward, t):
    """Hand-made step limits: a 16-gon reach of ``radius`` about ``nominal``, cut ``inward``
    towards the stance foot, every swing taking ``t``."""
    dirs = 2 * np.pi * np.arange(16) / 16
    u = np.column_stack([np.cos(dirs), np.sin(dirs)])
    nominal = np.asarray(nominal, dtype=float)
    lat = nominal / np.linalg.norm(nominal) if np.linalg.norm(nominal) else np.zeros(2)
    towards = -u @ lat
    L = np.where(towards > 1e-12, np.minimum(radius, inward / np.where(towards > 1e-12, towards, 1.0)), radius)
    return cap.StepLimits(stance, nominal, dirs, L, ("max_length",) * 16, np.column_stack([np.zeros(16), L]),
                          np.full((16, 2), t), inward, G, 0.0, 0.0, 5.0, math.inf)


def _state(support, options, com=(0.0, 0.0)):
    return cap.CaptureState("hand", np.array([com[0], com[1], G]), np.zeros(3), 0.0, 1.0,
                            convex_hull(support), tuple(options))


def test_polygon_bound_reduces_to_koolen():
    # one square foot (half side 0.1) at the origin, the next foot anywhere within 0.5 of it,
    # e = 1/2: along +x and −y, J_N = m ω d_N of Koolen's recursion
    sole = _square(0.1)
    lim = _limits("right", (0.0, 0.0), 0.5, 0.0, LN2)
    opt = cap.StepOption("right", np.zeros(2), (sole, sole), lim, (lim._replace(stance="left"), lim))
    b = cap.capture_bounds(_state(sole, [opt]), directions=[0.0, -math.pi / 2])
    for n_col, n in enumerate(cap.STEP_COUNTS):
        d = cap.capture_distance(n, 0.1, 0.5, LN2, 1.0)
        assert b.impulse[:, n_col] == pytest.approx([d, d], abs=1e-12), n
    assert b.omega == pytest.approx(1.0)
    assert b.swing_time[0, 1] == pytest.approx(LN2)
    assert b.step[0, 1] == pytest.approx([0.5, 0.0], abs=1e-12)  # the landing: 0.5 straight ahead


def test_sideways_from_double_support_by_hand():
    # feet (half side 0.1) at y = ±0.3, COG at the origin, e = 1/2; a push to the right (−y):
    # no step: the right foot's outer edge, 0.4.  One step: stand on the left foot (centre
    # y = 0.3), the right foot lands up to 1.0 beyond its nominal spot 0.6 away, so along −y
    # the region reaches 0.3 − [(1 − e) 0.1 + e (0.6 + 1.0) + e 0.1] = −0.6: J_1 = 0.6.
    # Standing on the right foot instead, the left foot can only come 0.4 closer: no use.
    right, left = np.array([0.0, -0.3]), np.array([0.0, 0.3])
    sole = _square(0.1)
    lim_l = _limits("left", right - left, 1.0, 0.4, LN2)  # left stands, right swings
    lim_r = _limits("right", left - right, 1.0, 0.4, LN2)  # right stands, left swings
    ds = np.vstack([sole + right, sole + left])
    opts = [cap.StepOption("right", right, (sole, sole), lim_r, (lim_l, lim_r)),
            cap.StepOption("left", left, (sole, sole), lim_l, (lim_r, lim_l))]
    b = cap.capture_bounds(_state(ds, opts), directions=[-math.pi / 2], steps=(0, 1))
    assert b.impulse[0] == pytest.approx([0.4, 0.6], abs=1e-12)
    assert b.stance[0, 1] == "left"
    assert b.step[0, 1] == pytest.approx([0.0, -1.0], abs=1e-12)


def test_without_a_possible_step_only_the_foot_counts():
    sole = _square(0.1)
    lim = _limits("right", (0.0, 0.3), 0.5, 0.1, LN2)
    never = lim._replace(swing_time=np.full((16, 2), np.nan))  # no landing is reachable
    opt = cap.StepOption("right", np.zeros(2), (sole, sole), never, (never, never))
    b = cap.capture_bounds(_state(sole, [opt]), directions=[0.0])
    assert b.impulse[0] == pytest.approx([0.1] * 4, abs=1e-12)
    assert list(b.stance[0]) == [""] * 4
    # a capture point outside the foot is not capturable without a push either
    opt = cap.StepOption("right", np.zeros(2), (sole, sole), lim, (lim, lim))
    b = cap.capture_bounds(_state(sole, [opt], com=(0.5, 0.0)), steps=(0, 1))
    assert np.all(b.impulse == 0.0)


# ---------------------------------------------------------------------- HOAP-1
@pytest.fixture(scope="module")
def spec():
    return hoap1()


@pytest.fixture(scope="module")
def standing(spec):
    return cap.capture_state(spec, named_pattern(spec, "stand"), 0.0, name="standing")


@pytest.fixture(scope="module")
def standing_bounds(standing):
    return cap.capture_bounds(standing)


@pytest.fixture(scope="module")
def walking(spec, standing):
    walk = named_pattern(spec, "walk")
    later = {o.stance: o.first for o in standing.options}
    return cap.capture_state(spec, walk, _mid_single_support(walk), name="walking", later=later)


def test_n0_is_j_cap_standing(spec, standing):
    rng = np.random.default_rng(0)
    dirs = np.concatenate([cap.DIRECTIONS, rng.uniform(0, 2 * np.pi, 8)])
    b = cap.capture_bounds(standing, directions=dirs, steps=(0,))
    pat = named_pattern(spec, "stand")
    poly = support_polygon(pat.foot_pos[0], pat.foot_rot[0], spec.sole_half_extents, (True, True))
    for i, a in enumerate(dirs):
        u = np.array([np.cos(a), np.sin(a)])
        j = capture_impulse(poly, pat.com[0], u, spec.total_mass, ground_z=standing.ground_z)
        assert b.impulse[i, 0] == pytest.approx(j, rel=1e-12)
        assert b.j_cap[i] == pytest.approx(j, rel=1e-12)
    assert b.impulse[0, 0] == pytest.approx(1.95, abs=0.01)  # method.md §6: about 2 N·s forward


def test_monotone_in_n(standing_bounds, walking):
    for b in (standing_bounds, cap.capture_bounds(walking)):
        assert b.steps == (0, 1, 2, math.inf)
        assert np.all(np.diff(b.impulse, axis=1) >= -1e-12)
        assert np.all(b.impulse[:, 0] > 0)


def test_standing_bound_shape(standing_bounds):
    b = standing_bounds
    j = dict(zip(np.round(np.degrees(b.directions)).astype(int), b.impulse))
    assert j[0][1] > j[0][0] + 0.3  # a forward step helps
    assert j[90][3] == pytest.approx(j[90][0])  # sideways from double support no step helps (see docs)
    assert j[0][3] == pytest.approx(j[180][3], rel=0.05)  # near fore–aft symmetry
    assert j[45][1] == pytest.approx(j[315][1], rel=1e-3)  # left–right symmetry of HOAP-1 (to the IK's march)
    f = cap.statue_factors(b)
    assert f[0] == pytest.approx(2.45 / b.j_cap[0])
    assert cap.scaled_bounds(b, f).impulse[0, 0] == pytest.approx(2.45)


def test_one_step_forward_is_the_issue_form(standing, standing_bounds):
    # the binding constraint is the new foot's toe: J_1 = m ω (d + Δx e^{−ω T}) with the
    # bound's own first step Δx and swing time T, d the sole's half length
    b = standing_bounds
    dx, t = b.step[0, 1, 0], b.swing_time[0, 1]
    d = standing.options[0].soles[0][:, 0].max()
    assert b.impulse[0, 1] == pytest.approx(b.mass * b.omega * cap.capture_distance(1, d, dx, t, b.omega), rel=1e-9)


def test_walking_state(walking):
    assert [o.stance for o in walking.options] == ["right"]
    assert walking.com_vel[0] > 0.0 and walking.icp[0] > walking.com[0]
    b = cap.capture_bounds(walking, steps=(0, 1))
    assert b.impulse[0, 0] < b.j_cap[0]  # the capture point is ahead of the COG
    assert b.impulse[2, 1] > 3 * b.impulse[2, 0]  # left, towards the swing foot: the step is what counts


def _in_minkowski(x, parts):
    """Is x = Σ w_i Σ_j λ_ij v_ij (λ_i ≥ 0, Σ_j λ_ij = 1) for parts [(w_i, vertices_i)], plus a
    constant part (w = None: an offset)?  An LP feasibility test."""
    offset = sum(v for w, v in parts if w is None)
    polys = [(w, v) for w, v in parts if w is not None]
    n = sum(len(v) for _, v in polys)
    A_eq = np.zeros((2 + len(polys), n))
    b_eq = np.zeros(2 + len(polys))
    col = 0
    for i, (w, v) in enumerate(polys):
        A_eq[:2, col: col + len(v)] = w * v.T
        A_eq[2 + i, col: col + len(v)] = 1.0
        b_eq[2 + i] = 1.0
        col += len(v)
    b_eq[:2] = x - offset
    return linprog(np.zeros(n), A_eq=A_eq, b_eq=b_eq, bounds=(0, None), method="highs").status == 0


def test_one_step_ray_exit_against_linear_programming(standing, standing_bounds):
    # just inside the exit point the push is capturable by one step (some stance, some swing
    # time of the grid: CoP in the stance sole, the landing in the reach, the new sole); just
    # beyond, by no combination, nor by the support polygon
    b, w = standing_bounds, standing.omega
    for i in (0, 1, 2, 4):
        u = np.array([np.cos(b.directions[i]), np.sin(b.directions[i])])
        t = b.impulse[i, 1] / (b.mass * w)
        found = []
        for sign in (-1, 1):
            x = standing.icp + (t + sign * 1e-6) * u
            hit = _in_minkowski(x, [(1.0, standing.support)])
            for opt in standing.options:
                for T in cap._time_grid(32, opt.first):
                    R, e = opt.first.region(T), math.exp(-w * T)
                    if len(R) and _in_minkowski(x, [(None, opt.stance_centre), (1 - e, opt.soles[0]), (e, R),
                                                    (e, opt.soles[1])]):
                        hit = True
                        break
            found.append(hit)
        assert found == [True, False], (i, found)


def test_reach_is_positive_and_within_the_leg(spec, standing):
    model = spec.nominal_model
    data = mujoco.MjData(model)
    data.qpos[:] = spec.stand_qpos
    data.qpos[spec.qpos_adr[list(spec.leg_joints[1])]] = 0.0  # left leg straight
    mujoco.mj_kinematics(model, data)
    hip = data.xanchor[model.dof_jntid[spec.dof_adr[spec.leg_joints[1][0]]]]
    leg = float(np.linalg.norm(hip - data.site_xpos[spec.sole_site_ids[1]]))
    assert 0.2 < leg < 0.3
    for opt in standing.options:
        lim = opt.first
        assert np.all(lim.max_step_length >= 0) and np.all(lim.max_step_length < leg)
        assert lim.max_step_length[0] > 0.05 and lim.max_step_length[8] > 0.05  # forward, backward
        # the landing region respects the reach and the inward (no-crossing) limit
        R = lim.region()
        lat = lim.nominal / np.linalg.norm(lim.nominal)
        assert np.all(np.linalg.norm(R - lim.nominal, axis=1) <= lim.max_step_length.max() + 1e-12)
        assert np.all((R - lim.nominal) @ -lat <= lim.inward_limit + 1e-12)
    # inward room: spacing 7.8 cm minus the sole width 6.5 cm
    assert standing.options[0].first.inward_limit == pytest.approx(0.078 - 2 * spec.sole_half_extents[0, 1], abs=1e-6)


def test_swing_time_grows_with_step_length(standing):
    lim = standing.options[0].first
    for d in (0, 8):  # forward, backward
        L, t = lim.lengths[d], lim.swing_time[d]
        ok = np.isfinite(L)
        assert np.sum(ok) > 10
        # with the COG following the step (sole_edge) short steps cost about the same as a step
        # in place (the lift dominates); longer ones grow steadily
        t = t[ok]
        assert np.all(np.diff(t[len(t) // 2:]) > 0)
        assert t[-1] > t[0] + 0.05
    times = [lim.min_swing_time(0.0, L) for L in (0.0, 0.02, 0.04, 0.08, 0.10)]
    assert np.all(np.diff(times) >= 0) and 0.05 < times[0] < times[-1] < 1.0
    assert math.isnan(lim.min_swing_time(0.0, 0.5))  # beyond the reach
    assert lim.reach(0.0) == pytest.approx(lim.max_step_length[0], abs=1e-12)


def test_lower_cog_opens_the_reach(spec, standing):
    z = standing.com[2] - standing.ground_z
    high = cap.step_limits(spec, "right", com_at="midway", n_directions=4)
    low = cap.step_limits(spec, "right", com_at="midway", com_height=z - 0.02, n_directions=4)
    assert low.max_step_length[0] > high.max_step_length[0] + 0.05
    assert low.min_swing_time(0.0, 0.04) < high.min_swing_time(0.0, 0.04)  # a bent knee lifts the foot faster


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize("call, words", [
    (lambda: cap.capture_distance(-1, 0.1, 0.5, 0.3, 1.0), ["n must be", "integer >= 0", "-1"]),
    (lambda: cap.capture_distance(1.5, 0.1, 0.5, 0.3, 1.0), ["n must be", "1.5"]),
    (lambda: cap.capture_distance(1, -0.1, 0.5, 0.3, 1.0), ["cop_reach", ">= 0", "-0.1"]),
    (lambda: cap.capture_distance(1, 0.1, 0.5, 0.3, 0.0), ["omega", "> 0", "0.0"]),
    (lambda: cap.capture_distance(1, 0.1, 0.5, math.nan, 1.0), ["step_time", "finite"]),
    (lambda: cap.capture_distances(math.inf, 0.1, 0.5, 0.3, 1.0), ["n_max", "finite"]),
    (lambda: cap.rest_to_rest_time(1.0, 0.0), ["joint speed limit", "> 0"]),
    (lambda: cap.step_limits(hoap1(), "middle"), ["stance", "'right' or 'left'", "middle"]),
    (lambda: cap.step_limits(hoap1(), "right", com_at="over"), ["com_at", "'sole_edge'", "'over'"]),
    (lambda: cap.step_limits(hoap1(), "right", com_at=1.5), ["com_at", "<= 1", "1.5"]),
    (lambda: cap.step_limits(hoap1(), "right", qpos=np.zeros(3)), ["qpos", "finite numbers"]),
    (lambda: cap.capture_state(hoap1(), named_pattern(hoap1(), "stand"), -1.0), ["t must be", ">= 0", "-1.0"]),
])
def test_bad_input_names_the_value(call, words):
    with pytest.raises(BalanceEnvError) as exc:
        call()
    assert isinstance(exc.value, (ValueError, TypeError))
    for w in words:
        assert w in str(exc.value), (w, str(exc.value))


def test_bad_bounds_input(standing, standing_bounds):
    with pytest.raises(BalanceEnvValueError, match="directions must be one or more finite angles"):
        cap.capture_bounds(standing, directions=[math.nan])
    with pytest.raises(BalanceEnvValueError, match=r"steps must be a step count.*-1"):
        cap.capture_bounds(standing, steps=(0, -1))
    with pytest.raises(BalanceEnvValueError, match=r"no statue level for the direction 0°.*\[90\.0\]"):
        cap.statue_factors(standing_bounds, {90: 3.76})
    with pytest.raises(BalanceEnvValueError, match="statue level at 0°"):
        cap.statue_factors(standing_bounds, {0: -1.0})
    with pytest.raises(BalanceEnvValueError, match="factors must be 8 finite numbers > 0"):
        cap.scaled_bounds(standing_bounds, [1.0, 2.0])
