"""Issue 5: the compiled (Numba) pieces of the 1 kHz path against independent references.

The balancer's tick, the measurement, the support-polygon metrics and the fall rule are
compiled; each is checked here against a plain NumPy/SciPy/MuJoCo computation of the
same quantity, so that a speed-up can never silently change what is computed.
"""

import ast
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

import balance_env._jit as jit
from balance_env.kinematics import rotation_error
from balance_env.pattern import Pattern
from balance_env.phase1 import PendulumGains, ReferentialCOG
from balance_env.sensors import measure
from balance_env.sim import Push, Simulation, fallen
from balance_env.support import convex_hull, edge_margin, support_margin, support_polygon
from balance_env.wls import constrained_wls


def test_rotation_error_is_the_rotation_vector_of_the_relative_rotation():
    rng = np.random.default_rng(0)
    for i in range(400):
        R_cur = Rotation.random(random_state=i).as_matrix()
        v = rng.normal(size=3)
        v *= [1e-10, 1e-4, 0.5, 3.1][i % 4] / np.linalg.norm(v)
        R_des = Rotation.from_rotvec(v).as_matrix() @ R_cur
        w = rotation_error(R_des, R_cur)
        np.testing.assert_allclose(w, v, rtol=0, atol=1e-12)
        # MuJoCo's own quaternion difference, mapped to the world frame
        q_des, q_cur, w_local = np.empty(4), np.empty(4), np.empty(3)
        mujoco.mju_mat2Quat(q_des, R_des.ravel())
        mujoco.mju_mat2Quat(q_cur, R_cur.ravel())
        mujoco.mju_subQuat(w_local, q_des, q_cur)
        np.testing.assert_allclose(w, R_cur @ w_local, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(rotation_error(np.eye(3), np.eye(3)), np.zeros(3))


def test_convex_hull_matches_qhull():
    rng = np.random.default_rng(1)
    for n in (3, 5, 8, 30, 200):
        pts = rng.normal(size=(n, 2))
        hull = convex_hull(pts)
        ref = pts[ConvexHull(pts).vertices]  # counter-clockwise too
        assert len(hull) == len(ref)
        start = int(np.argmin(np.linalg.norm(ref - hull[0], axis=1)))
        np.testing.assert_array_equal(hull, np.roll(ref, -start, axis=0))
    # duplicates and collinear points are dropped
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0], [1, 1], [0.5, 0.5]], float)
    np.testing.assert_array_equal(convex_hull(square), [[0, 0], [1, 0], [1, 1], [0, 1]])


def test_support_margin_matches_the_polygon_route():
    rng = np.random.default_rng(2)
    half = np.array([[0.0475, 0.0325], [0.0475, 0.0325]])
    for _ in range(200):
        pos = rng.normal(0.0, 0.05, (2, 3))
        rot = np.stack([Rotation.from_euler("zyx", rng.uniform(-0.3, 0.3, 3)).as_matrix() for _ in range(2)])
        p = rng.normal(0.0, 0.06, 3)
        for contact in ((True, True), (True, False), (False, True)):
            ref = edge_margin(support_polygon(pos, rot, half, contact), p)
            assert support_margin(pos, rot, half, np.array(contact), p) == pytest.approx(ref, abs=1e-15)


def test_measurement_reads_the_state(spec):
    sim = Simulation(spec)
    sim.schedule_push(Push(0.0, (0.3, 0.1, 0.0), duration=0.02))
    for _ in range(30):
        sim.step(spec.stand_joint_angles)
    m, d = sim.model, sim.data
    meas = measure(spec, m, d)
    mujoco.mj_subtreeVel(m, d)
    root = spec.root_body_id
    np.testing.assert_array_equal(meas.theta, d.qpos[spec.qpos_adr])
    np.testing.assert_array_equal(meas.dtheta, d.qvel[spec.dof_adr])
    np.testing.assert_array_equal(meas.com, d.subtree_com[root])
    np.testing.assert_array_equal(meas.com_vel, d.subtree_linvel[root])
    sites = list(spec.sole_site_ids)
    np.testing.assert_array_equal(meas.sole_pos, d.site_xpos[sites])
    np.testing.assert_array_equal(meas.sole_rot, d.site_xmat[sites].reshape(2, 3, 3))
    adr, fsr_sites, n_right = spec.fsr_all
    f = d.sensordata[adr]
    np.testing.assert_allclose(meas.sole_force, [f[:n_right].sum(), f[n_right:].sum()], rtol=1e-14)
    np.testing.assert_allclose(meas.zmp, f @ d.site_xpos[fsr_sites] / f.sum(), rtol=0, atol=1e-15)
    assert meas.sole_force.sum() > 0.5 * spec.total_mass * 9.81
    # a fresh buffer every call: nothing aliases the simulation or an earlier reading
    first = meas.com.copy()
    sim.step(spec.stand_joint_angles)
    np.testing.assert_array_equal(meas.com, first)
    assert not np.shares_memory(measure(spec, m, d).com, meas.com)
    # airborne: no sole sensor loaded, so no ZMP
    d.sensordata[:] = 0.0
    assert np.all(np.isnan(measure(spec, m, d).zmp))


def test_fall_rule_sees_a_body_on_the_floor(spec):
    sim = Simulation(spec)
    z0 = float(spec.stand_qpos[2])
    sim.step(spec.stand_joint_angles)
    assert sim.data.ncon > 0 and not fallen(spec, sim.model, sim.data, z0)
    # the upright robot sunk 6 cm into the floor: shins touch it, trunk level
    q = spec.stand_qpos.copy()
    q[2] -= 0.06
    sim.reset(q)
    mujoco.mj_forward(sim.model, sim.data)
    bodies = sim.model.geom_bodyid[sim.data.contact.geom]
    assert np.any((bodies != 0) & ~np.isin(bodies, spec.foot_body_ids))
    assert fallen(spec, sim.model, sim.data, 0.0)  # height and tilt rules disabled: contact alone


def test_pattern_memo_returns_what_a_fresh_sample_would(stand):
    rng = np.random.default_rng(3)
    T = 50
    pat = Pattern(dt=0.001, theta=rng.normal(size=(T, 20)), com=rng.normal(size=(T, 3)),
                  zmp=rng.normal(size=(T, 3)), fz=rng.normal(size=T), support=rng.integers(0, 3, T).astype(np.int8),
                  foot_pos=rng.normal(size=(T, 2, 3)), foot_rot=rng.normal(size=(T, 2, 3, 3)), end="loop")
    for tick in list(range(120)) + list(rng.integers(0, 200, 100)):
        for t in (int(tick), int(tick) + 1):
            a, b = pat.sample(t), pat._sample(t)
            assert a.t == b.t and a.support == b.support and a.support_foot == b.support_foot and a.fz == b.fz
            for x, y in ((a.theta, b.theta), (a.com, b.com), (a.zmp, b.zmp), (a.feet.pos, b.feet.pos),
                         (a.feet.rot, b.feet.rot)):
                np.testing.assert_array_equal(x, y)


def test_scaled_gains_equal_setting_the_scaled_gains():
    g = PendulumGains.critically_damped(0.2)
    kp_s, kd_s = np.array([0.5, 2.0, 1.3]), np.array([3.0, 0.25, 1.0])
    a, b = ReferentialCOG(6.5, g), ReferentialCOG(6.5, g)
    a.scale_gains(kp_s, kd_s)
    b.set_gains(PendulumGains(kp=tuple(np.asarray(g.kp) * kp_s), kd=tuple(np.asarray(g.kd) * kd_s)))
    np.testing.assert_array_equal(a.K, b.K)
    np.testing.assert_array_equal(a.D, b.D)
    assert a.gains == b.gains
    a.set_gains(g)
    assert a.gains == g


def test_wls_zero_row_is_damped_not_a_crash():
    # A W⁻¹ Aᵀ is singular (a zero row): the Cholesky factorisation fails and the damped solve takes over
    A = np.array([[1.0, 2.0, 0.0], [0.0, 0.0, 0.0]])
    b = np.array([1.0, 0.5])
    res = constrained_wls(np.zeros(3), np.ones(3), A, b)
    assert res.damping > 0.0 and np.all(np.isfinite(res.x))
    assert A[0] @ res.x == pytest.approx(1.0, abs=1e-5)
    assert res.residual == pytest.approx(0.5, abs=1e-6)


def test_compiled_entry_points_check_their_inputs(spec, stand):
    from balance_env.pattern import FootTargets
    from balance_env.phase2 import WholeBodySolver

    solver = WholeBodySolver(spec)
    s = stand.sample(0)
    th = spec.stand_joint_angles
    ref = solver.solve(th, th, np.zeros(3), "right", s.feet)
    # plain lists are converted (the same answer), wrong shapes and non-numbers are errors naming them
    lists = solver.solve(list(th), list(th), [0.0, 0.0, 0.0], "right", FootTargets(s.feet.pos.tolist(), s.feet.rot))
    np.testing.assert_array_equal(lists.theta_ref, ref.theta_ref)
    with pytest.raises(ValueError, match=r"shape \(20,\).*got \(5,\)"):
        solver.solve(th[:5], th, np.zeros(3), "right", s.feet)
    with pytest.raises(ValueError, match=r"feet must be positions \(2, 3\)"):
        solver.solve(th, th, np.zeros(3), "right", FootTargets(np.zeros((3, 3)), s.feet.rot))
    with pytest.raises(TypeError, match="array of numbers"):
        solver.solve(th, th, ["a", 0, 0], "right", s.feet)
    with pytest.raises(ValueError, match="support foot must be 'right' or 'left'"):
        solver.solve(th, th, np.zeros(3), "middle", s.feet)
    p1 = ReferentialCOG(spec.total_mass, PendulumGains.critically_damped(0.2))
    p1.reset(np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match=r"must have shape \(3,\), got \(2,\)"):
        p1.step(np.zeros(2), np.zeros(3), np.zeros(3), 60.0)


def test_copies_and_pickles_step_like_the_original():
    # the compiled path keeps views of its MjData: a copy must re-make them for its own data
    import copy
    import pickle

    import gymnasium as gym

    env = gym.make("balance_env:balance_env/HOAP1Stand-v0", action_mode="residual")
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.uniform(-1, 1, 3))
    twin = copy.deepcopy(env.unwrapped)
    thawed = pickle.loads(pickle.dumps(env.unwrapped))
    for _ in range(30):
        a = rng.uniform(-1, 1, 3)
        o1 = env.unwrapped.step(a)[0]
        np.testing.assert_array_equal(twin.step(a)[0], o1)
        np.testing.assert_array_equal(thawed.step(a)[0], o1)


def test_degenerate_inputs_give_nan_or_inf_not_exceptions(spec):
    # NumPy's rules inside the compiled code: 1/0 = inf, NaN in → NaN out
    p1 = ReferentialCOG(spec.total_mass, PendulumGains.critically_damped(0.2))
    p1.reset(np.zeros(3), np.zeros(3))
    with np.errstate(all="ignore"):
        out = p1.step(np.array([0.01, 0.0, 0.2]), np.zeros(3), np.zeros(3), 0.0)  # ζ = 0: no vertical force
    assert not np.all(np.isfinite(out.zmp_ref[:2]))
    A = np.array([[1.0, np.nan, 0.0]])
    res = constrained_wls(np.zeros(3), np.ones(3), A, np.ones(1))
    assert np.all(np.isnan(res.x)) and np.isnan(res.residual)
    half = np.array([[0.05, 0.03], [0.05, 0.03]])
    rot = np.stack([np.eye(3), np.eye(3)])
    pos = np.array([[0.0, -0.04, 0.0], [0.0, 0.04, 0.0]])
    assert np.isnan(support_margin(pos, rot, half, [True, True], [np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="no sole in contact"):
        support_margin(pos, rot, half, [False, False], np.zeros(3))
    with pytest.raises(ValueError, match=r"half_extents \(2, 2\)"):
        support_margin(pos, rot, half[0], [True, True], np.zeros(3))


def test_rotation_error_takes_nine_numbers_and_refuses_other_shapes():
    R = Rotation.from_rotvec([0.1, -0.2, 0.3]).as_matrix()
    np.testing.assert_allclose(rotation_error(R.ravel(), np.eye(3)), [0.1, -0.2, 0.3], atol=1e-14)
    with pytest.raises(ValueError, match="3×3"):
        rotation_error(np.eye(2), np.eye(3))


def test_gain_scales_are_checked_and_copied():
    g = PendulumGains.critically_damped(0.2)
    p1 = ReferentialCOG(6.5, g)
    s = np.ones(3)
    p1.scale_gains(s, s)
    s[:] = 2.0  # the caller's array changes afterwards: nothing leaks in
    assert p1.gains == g
    for bad in (np.array([1.0, -1.0, 1.0]), np.array([1.0, np.nan, 1.0]), np.ones(2)):
        with pytest.raises(ValueError, match="gain scales"):
            p1.scale_gains(bad, np.ones(3))


def test_kernel_cache_is_dropped_when_any_kernel_module_changes(tmp_path, monkeypatch):
    from balance_env import _jit

    cache = tmp_path / "__pycache__"
    cache.mkdir()
    (cache / "phase2._solve_kernel-1.py311.nbi").write_text("stale")
    (cache / "phase2._solve_kernel-1.py311.1.nbc").write_text("stale")
    (cache / "other.pyc").write_text("kept")
    assert _jit.check_cache(cache)  # no stamp yet: everything compiled goes
    assert sorted(p.name for p in cache.iterdir()) == ["numba-sources.sha1", "other.pyc"]
    (cache / "wls.wls_kernel-1.py311.nbi").write_text("fresh")
    assert not _jit.check_cache(cache)  # sources unchanged: the cache stays
    assert (cache / "wls.wls_kernel-1.py311.nbi").exists()
    monkeypatch.setattr(_jit, "sources_fingerprint", lambda: "edited")  # e.g. wls.py changed
    assert _jit.check_cache(cache)
    assert not (cache / "wls.wls_kernel-1.py311.nbi").exists()


def test_kernel_modules_list_every_module_with_compiled_functions():
    # the cache fingerprint (balance_env._jit) must cover every module that defines a kernel
    here = Path(jit.__file__).resolve().parent
    with_kernels = set()
    for path in here.rglob("*.py"):
        tree = ast.parse(path.read_text())
        if any(isinstance(d, ast.Name) and d.id == "njit" for node in ast.walk(tree)
               if isinstance(node, ast.FunctionDef) for d in node.decorator_list):
            with_kernels.add(".".join(path.relative_to(here).with_suffix("").parts))
    assert with_kernels | {"_jit"} == set(jit.KERNEL_MODULES)
