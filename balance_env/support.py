"""Support polygons, clamping a point into one, and the capture-point push bound.

A sole is the rectangle ``±half_extents`` about its sole site in the site's frame.
The support polygon is the convex hull of the soles in contact, projected on the
ground (counter-clockwise vertices).  ``J_cap`` is the largest horizontal impulse a
linear inverted pendulum can absorb without stepping (method.md §6):

    J_cap(u) = m ω d(u),   ω = sqrt(g / z_G),

with ``d(u)`` the distance from the COG's ground projection to the polygon's edge
along the push direction ``u``.
"""

from __future__ import annotations

import numpy as np

from ._jit import njit
from .constants import G
from .errors import BalanceEnvValueError

__all__ = [
    "sole_corners",
    "convex_hull",
    "support_polygon",
    "inside",
    "clamp_to_polygon",
    "clamp_to_polygon_v0",
    "shrink_polygon",
    "edge_margin",
    "support_margin",
    "ray_distance",
    "capture_impulse",
    "ConvexPolygon",
]


def sole_corners(pos: np.ndarray, rot: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Ground-projected (x, y) corners (4, 2) of a sole rectangle."""
    hx, hy = half
    local = np.array([[hx, hy, 0.0], [-hx, hy, 0.0], [-hx, -hy, 0.0], [hx, -hy, 0.0]])
    return (pos + local @ np.asarray(rot).T)[:, :2]


def convex_hull(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (Andrew's monotone chain) of 2-D points."""
    pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 2)
    return _hull(pts)


@njit
def _hull(pts):
    n = pts.shape[0]
    order = np.argsort(pts[:, 1], kind="mergesort")
    order = order[np.argsort(pts[order, 0], kind="mergesort")]  # lexicographic (x, y)
    p = pts[order]
    if n <= 2:
        return p.copy()
    chain = np.empty((2 * n, 2))
    m = 0
    for half in range(2):  # lower hull left to right, then upper hull right to left
        start = m
        for c in range(n):
            i = c if half == 0 else n - 1 - c
            while m - start >= 2 and _cross(chain[m - 2], chain[m - 1], p[i]) <= 0.0:
                m -= 1
            chain[m] = p[i]
            m += 1
        m -= 1  # each half's last point starts the other half
    return chain[:m].copy()


@njit
def _cross(o, a, b):
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


@njit
def _sole_points(sole_pos, sole_rot, half_extents, in_contact):
    """Ground-projected corners of the soles in contact (4 per sole)."""
    k = 0
    for s in range(2):
        if in_contact[s]:
            k += 4
    out = np.empty((k, 2))
    r = 0
    for s in range(2):
        if not in_contact[s]:
            continue
        hx, hy = half_extents[s, 0], half_extents[s, 1]
        for cx, cy in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)):
            for j in range(2):
                out[r, j] = sole_pos[s, j] + (cx * sole_rot[s, j, 0] + cy * sole_rot[s, j, 1])
            r += 1
    return out


def support_margin(sole_pos, sole_rot, half_extents, in_contact, p) -> float:
    """Signed distance (m, positive inside) from ``p`` to the support polygon of the
    soles flagged ``in_contact`` ((right, left)): :func:`edge_margin` of
    :func:`support_polygon`, with the hull and margin in one compiled call (for
    per-step metrics).  NaN if any input is NaN."""
    pos, rot, half, pt = (np.asarray(v, dtype=float) for v in (sole_pos, sole_rot, half_extents, p))
    contact = np.asarray(in_contact, dtype=bool)
    if pos.shape != (2, 3) or rot.shape != (2, 3, 3) or half.shape != (2, 2) or contact.shape != (2,) \
            or pt.shape[0] < 2:
        raise BalanceEnvValueError(f"need sole_pos (2, 3), sole_rot (2, 3, 3), half_extents (2, 2), in_contact (2,) "
                                   f"and a point of 2 or 3 numbers; got {pos.shape}, {rot.shape}, {half.shape}, "
                                   f"{contact.shape}, {pt.shape}")
    if not contact.any():
        raise BalanceEnvValueError(f"no sole in contact: there is no support polygon (in_contact="
                                   f"{tuple(contact.tolist())}; at least one of (right, left) must be True)")
    return _support_margin(pos, rot, half, contact, pt)


@njit
def _support_margin(sole_pos, sole_rot, half_extents, in_contact, p) -> float:
    poly = _hull(_sole_points(sole_pos, sole_rot, half_extents, in_contact))
    k = poly.shape[0]
    best = np.inf
    for i in range(k):
        a, b = poly[i], poly[(i + 1) % k]
        nx, ny = b[1] - a[1], -(b[0] - a[0])  # outward normal of a CCW polygon
        norm = np.sqrt(nx * nx + ny * ny)
        d = ((a[0] - p[0]) * nx + (a[1] - p[1]) * ny) / norm
        if d < best or d != d:  # NaN propagates
            best = d
    return best


def support_polygon(sole_pos, sole_rot, half_extents, in_contact=(True, True)) -> np.ndarray:
    """Support polygon (k, 2) of the soles flagged ``in_contact`` ((right, left))."""
    corners = [sole_corners(sole_pos[k], sole_rot[k], half_extents[k]) for k in range(2) if in_contact[k]]
    if not corners:
        raise BalanceEnvValueError(f"no sole in contact: there is no support polygon (in_contact="
                                   f"{tuple(bool(c) for c in in_contact)}; at least one of (right, left) must be True)")
    return convex_hull(np.vstack(corners))


def _edges(poly: np.ndarray):
    a = poly
    b = np.roll(poly, -1, axis=0)
    d = b - a
    n = np.stack([d[:, 1], -d[:, 0]], axis=1)  # outward normal for a CCW polygon
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return a, b, n


class ConvexPolygon:
    """A counter-clockwise convex polygon with its edge normals precomputed, for the
    per-tick margin and clamp queries."""

    def __init__(self, vertices: np.ndarray):
        self.vertices = np.asarray(vertices, dtype=float)
        self._a, self._b, self._n = _edges(self.vertices)
        self._offset = np.einsum("ij,ij->i", self._a, self._n)

    def margin(self, p) -> float:
        """Signed distance from ``p`` to the boundary (positive inside)."""
        return float(np.min(self._offset - self._n @ np.asarray(p)[:2]))

    def clamp(self, p, margin: float = 0.0) -> np.ndarray:
        """The nearest point to ``p`` of the polygon shrunk by ``margin``."""
        if self.margin(p) >= margin:
            return np.asarray(p, dtype=float)[:2].copy()
        return clamp_to_polygon(self.vertices, p, margin)

    def clamp_v0(self, p, margin: float = 0.0) -> np.ndarray:
        """:meth:`clamp` by :func:`clamp_to_polygon_v0` (the clamped phase 1's)."""
        if self.margin(p) >= margin:
            return np.asarray(p, dtype=float)[:2].copy()
        return clamp_to_polygon_v0(self.vertices, p, margin)


def edge_margin(poly: np.ndarray, p: np.ndarray) -> float:
    """Signed distance from ``p`` to the polygon's boundary: positive inside."""
    a, _, n = _edges(poly)
    return float(np.min(np.einsum("ij,ij->i", a - np.asarray(p)[:2], n)))


def inside(poly: np.ndarray, p: np.ndarray, margin: float = 0.0) -> bool:
    """Is ``p`` inside the polygon by at least ``margin``?"""
    return edge_margin(poly, p) >= margin


def clamp_to_polygon_v0(poly: np.ndarray, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """The clamp the clamped phase 1 (``cog_jacobian_clamped``, ``_guarded``) has used since
    it was written, kept so that their recorded results stand: like :func:`clamp_to_polygon`,
    except that with ``margin > 0`` a point beyond a *corner* of the shrunk polygon comes
    back unclamped (the nearest points of the moved edges are tested against the other
    moved edges, which a point past a corner never passes).  Found 2026-12-22; fixing it
    for phase 1 changes ``cog_jacobian_clamped``'s golden episodes (one of its 24 differs),
    a deliberate change left for when its results are regenerated (docs/stepping.md)."""
    p = np.asarray(p, dtype=float)[:2]
    a, b, n = _edges(poly)
    shrunk_a = a - margin * n
    shrunk_b = b - margin * n
    if np.min(np.einsum("ij,ij->i", shrunk_a - p, n)) >= 0.0:
        return p.copy()
    best, best_d = p, np.inf
    for k in range(len(poly)):
        d = shrunk_b[k] - shrunk_a[k]
        t = np.clip(np.dot(p - shrunk_a[k], d) / max(np.dot(d, d), 1e-18), 0.0, 1.0)
        q = shrunk_a[k] + t * d
        if np.min(np.einsum("ij,ij->i", shrunk_a - q, n)) >= -1e-12:
            dist = np.linalg.norm(q - p)
            if dist < best_d:
                best, best_d = q, dist
    return np.array(best)


def shrink_polygon(poly: np.ndarray, margin: float) -> np.ndarray:
    """The convex polygon ``poly`` (CCW) with every edge moved inwards by ``margin`` (m):
    its vertices are where consecutive moved edges meet (collinear neighbours keep their
    vertex, moved along the normal); (0, 2) if nothing is left."""
    poly = np.asarray(poly, dtype=float)
    if margin <= 0.0:
        return poly.copy()
    a, _, n = _edges(poly)
    c = np.einsum("ij,ij->i", a, n) - margin  # moved edge k: n_k · x = c_k
    out = []
    for k in range(len(poly)):
        i = k - 1  # vertex k joins edge k-1 and edge k
        det = n[i, 0] * n[k, 1] - n[i, 1] * n[k, 0]
        if abs(det) < 1e-12:
            out.append(poly[k] - margin * n[k])
        else:
            out.append(np.array([(c[i] * n[k, 1] - c[k] * n[i, 1]) / det, (n[i, 0] * c[k] - n[k, 0] * c[i]) / det]))
    pts = np.array(out)
    keep = [q for q in pts if np.min(c - n @ q) >= -1e-9]
    return convex_hull(np.array(keep)) if keep else np.zeros((0, 2))


def clamp_to_polygon(poly: np.ndarray, p: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """The point of the polygon, shrunk by ``margin``, nearest to ``p`` (x, y).

    The polygon is shrunk first (:func:`shrink_polygon`), so a point beyond a corner
    comes back to the shrunk corner (:func:`clamp_to_polygon_v0`, the clamped phase 1's,
    returns it unclamped)."""
    p = np.asarray(p, dtype=float)[:2]
    a, b, n = _edges(poly)
    if np.min(np.einsum("ij,ij->i", a - margin * n - p, n)) >= 0.0:
        return p.copy()
    if margin > 0.0:
        poly = shrink_polygon(poly, margin)
        if len(poly) == 0:
            return np.asarray(np.mean(np.asarray(a), axis=0), dtype=float)
        if len(poly) < 3:
            return _nearest_on_segments(poly, p)
        a, b, n = _edges(poly)
    return _nearest_on_segments(poly, p, a, b)


def _nearest_on_segments(poly: np.ndarray, p: np.ndarray, a: np.ndarray | None = None,
                         b: np.ndarray | None = None) -> np.ndarray:
    """The nearest point to ``p`` on the boundary of ``poly`` (its edges ``a[k] -> b[k]``)."""
    if a is None:
        a, b = poly, np.roll(poly, -1, axis=0)
    best, best_d = p, np.inf
    for k in range(len(a)):
        d = b[k] - a[k]
        t = np.clip(np.dot(p - a[k], d) / max(np.dot(d, d), 1e-18), 0.0, 1.0)
        q = a[k] + t * d
        dist = float(np.hypot(*(q - p)))
        if dist < best_d:
            best, best_d = q, dist
    return np.array(best)


def ray_distance(poly: np.ndarray, origin: np.ndarray, direction: np.ndarray) -> float:
    """Distance from ``origin`` (inside) along the unit ``direction`` to the boundary."""
    o = np.asarray(origin, dtype=float)[:2]
    u = np.asarray(direction, dtype=float)[:2]
    u = u / np.linalg.norm(u)
    a, _, n = _edges(poly)
    best = np.inf
    for k in range(len(poly)):
        un = np.dot(u, n[k])
        if un > 1e-12:
            best = min(best, np.dot(a[k] - o, n[k]) / un)
    return float(best)


def capture_impulse(poly: np.ndarray, com: np.ndarray, direction: np.ndarray, mass: float,
                    g: float = G, ground_z: float = 0.0) -> float:
    """``J_cap`` (N·s) for a horizontal push along ``direction`` (method.md §6); ``g``
    the nominal model's gravity (m/s²)."""
    omega = np.sqrt(g / (com[2] - ground_z))
    return float(mass * omega * max(ray_distance(poly, com, direction), 0.0))
