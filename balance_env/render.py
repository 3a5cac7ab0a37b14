"""Rendering: the env's frames and window (:class:`EnvRenderer`) and offscreen pictures
of a model (:class:`OffscreenRenderer`, :func:`render_frame`).

The env's renderer, for ``render_mode="rgb_array"`` or ``"human"``::

    r = EnvRenderer(spec, "rgb_array", width=480, height=360)
    rgb = r.render(sim.model, sim.data, {"time": 1.2, "controller": "cog_jacobian",
                                         "push": (20.0, 0.0, 0.0)})   # (360, 480, 3) uint8
    r.close()

It follows the trunk with a tracking camera, and the overlay writes the sim time and the
controller's name and draws an arrow at the trunk for the push acting now (direction and
size, :data:`ARROW_M_PER_N`).  The arrow is a scene geom (``mjv_connector``) and the text
MuJoCo's own ``mjr_overlay``, so frames need nothing beyond MuJoCo.  The env builds a new
``MjModel`` at every reset; :meth:`EnvRenderer.render` takes the current model and data
each call and re-binds its GL context (or window) to them.

``"human"`` draws into a window through Gymnasium's ``WindowViewer``, in the caller's
thread, so ``close()`` really has finished with GL when it returns.  (MuJoCo's
``viewer.launch_passive`` renders in a daemon thread that ``close()`` only asks to stop:
at interpreter exit ``glfw.terminate`` ran under that thread and the process segfaulted,
e.g. under Xvfb.)  Without a display, :func:`check_human_display` raises
:class:`~balance_env.errors.BalanceEnvRuntimeError` instead of letting GLFW or MuJoCo
abort the process.

Offscreen pictures for documentation and debugging, without a window::

    with OffscreenRenderer(model, width=640, height=480) as r:
        cam = make_free_camera(lookat=(0, 0, 0.24), distance=1.2, azimuth=180, elevation=-5)
        rgb = r.render(data, cam)          # (480, 640, 3) uint8

or, for a one-off frame, :func:`render_frame` (it reuses one cached renderer per model
and image size).

OpenGL backend: MuJoCo picks its GL platform from the ``MUJOCO_GL`` environment variable
when ``mujoco`` is first imported.  On a headless machine (no X display) set
``MUJOCO_GL=egl`` (GPU / Mesa EGL) or ``MUJOCO_GL=osmesa`` (software) *before* the first
``import mujoco``, e.g. ``MUJOCO_GL=egl python scripts/render_robot.py``.  This module
deliberately does not set it: a library must not choose the GL platform for the program
that imports it (scripts may do ``os.environ.setdefault("MUJOCO_GL", "egl")`` before
importing mujoco).  The human window uses GLFW whatever ``MUJOCO_GL`` says.

Image size: an offscreen buffer is limited by the model's ``<visual><global offwidth
offheight>`` (HOAP-1's file sets 1280 x 960; MuJoCo's default is 640 x 480).  A larger
request raises :class:`~balance_env.errors.BalanceEnvValueError`.

The module is above 400 lines because it holds both renderers and the display check,
which share the camera, size and GL-platform rules stated here once.
"""

from __future__ import annotations

import numbers
import os
import sys
import warnings
from collections import OrderedDict
from collections.abc import Mapping, Sequence

import glfw
import mujoco
import numpy as np
from gymnasium.envs.mujoco.mujoco_rendering import WindowViewer

from .errors import BalanceEnvKeyError, BalanceEnvRuntimeError, BalanceEnvTypeError, BalanceEnvValueError

__all__ = [
    "EnvRenderer", "RENDER_MODES", "OVERLAY_KEYS", "ARROW_M_PER_N", "check_human_display",
    "human_display_available", "OffscreenRenderer", "make_free_camera", "render_frame",
    "close_cached_renderers",
]

#: The modes :class:`EnvRenderer` draws.
RENDER_MODES = ("rgb_array", "human")
#: The keys an overlay dict may have (see :meth:`EnvRenderer.render`).
OVERLAY_KEYS = ("time", "controller", "push", "push_point")
#: Push arrow length per newton of push force (m/N): a 1 N·s push over 50 ms (20 N) is 0.3 m.
ARROW_M_PER_N = 0.015
#: Longest push arrow (m); longer ones are drawn at this length (the text gives the size).
ARROW_MAX_LENGTH = 0.5
ARROW_WIDTH = 0.02  # shaft radius (m)
ARROW_RGBA = np.array([0.9, 0.1, 0.1, 1.0], dtype=np.float32)
#: The tracking camera used when the model has no camera named ``"track"``.
TRACK_CAMERA = {"distance": 1.2, "azimuth": 135.0, "elevation": -15.0}
MAX_GEOM = 1000  # scene capacity (the robot's geoms plus the arrow)

_UNIX_DISPLAY = sys.platform.startswith(("linux", "freebsd", "openbsd", "netbsd"))


# ---------------------------------------------------------------------- the display check
def _display_problem() -> str | None:
    """Why a GLFW window cannot open here, or ``None`` when it can.

    On X11/Wayland systems an unset ``DISPLAY`` and ``WAYLAND_DISPLAY`` settle it without
    touching GLFW.  Otherwise ``glfw.init()`` is tried: it returns false (it does not
    abort) when the display cannot be opened; going on to open a window after that is
    what aborts the process, so the failure is reported here instead.  A successful init
    is left in place (GLFW counts no references, and terminating it here would close
    other windows)."""
    if _UNIX_DISPLAY and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "neither DISPLAY nor WAYLAND_DISPLAY is set"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            ok = glfw.init()
        except glfw.GLFWError as exc:  # glfw.ERROR_REPORTING = "raise"
            return f"GLFW could not initialize ({exc})"
    if not ok:
        reasons = "; ".join(str(w.message) for w in caught) or "no reason given"
        return f"GLFW could not initialize ({reasons})"
    return None


def human_display_available() -> bool:
    """Whether ``render_mode="human"`` can open a window here (never aborts the process)."""
    return _display_problem() is None


def check_human_display() -> None:
    """Raise :class:`~balance_env.errors.BalanceEnvRuntimeError` when no window can open.

    The message says what is needed: a display (an X or Wayland session, or a virtual
    one: ``xvfb-run python ...``), or ``render_mode="rgb_array"`` with ``MUJOCO_GL=egl``
    for frames without a window."""
    problem = _display_problem()
    if problem is not None:
        raise BalanceEnvRuntimeError(
            f"render_mode='human' needs a display, and there is none: {problem}. Run it in a desktop "
            f"session or under a virtual display (xvfb-run python ...), or use render_mode='rgb_array' "
            f"with MUJOCO_GL=egl (or osmesa) for frames without a window"
        )


# ---------------------------------------------------------------------- overlay helpers
def _vector3(value, what: str) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise BalanceEnvTypeError(f"{what} must be 3 numbers, got {value!r}") from exc
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise BalanceEnvValueError(f"{what} must be 3 finite numbers, got {value!r}")
    return v


def _check_overlay(overlay: Mapping | None) -> dict:
    """The overlay dict with its values checked and converted (empty for ``None``)."""
    if overlay is None:
        return {}
    if not isinstance(overlay, Mapping):
        raise BalanceEnvTypeError(f"overlay must be None or a dict, got {type(overlay).__name__}")
    unknown = sorted(str(k) for k in overlay if k not in OVERLAY_KEYS)
    if unknown:
        raise BalanceEnvKeyError(f"unknown overlay key(s) {unknown}; allowed: {', '.join(OVERLAY_KEYS)}")
    out: dict = {}
    t = overlay.get("time")
    if t is not None:
        if isinstance(t, bool) or not isinstance(t, numbers.Real) or not np.isfinite(t):
            raise BalanceEnvValueError(f"overlay 'time' must be a finite number of seconds, got {t!r}")
        out["time"] = float(t)
    name = overlay.get("controller")
    if name is not None:
        if not isinstance(name, str):
            raise BalanceEnvTypeError(f"overlay 'controller' must be a str, got {type(name).__name__}")
        out["controller"] = name
    for key in ("push", "push_point"):
        if overlay.get(key) is not None:
            out[key] = _vector3(overlay[key], f"overlay {key!r}")
    return out


def _overlay_text(ov: dict) -> tuple[str, str]:
    """The overlay's two text columns (labels, values)."""
    rows = []
    if "time" in ov:
        rows.append(("time", f"{ov['time']:.2f} s"))
    if "controller" in ov:
        rows.append(("controller", ov["controller"]))
    if "push" in ov and np.any(ov["push"]):  # a zero force is no push
        rows.append(("push", f"{np.linalg.norm(ov['push']):.1f} N"))
    return "\n".join(r[0] for r in rows), "\n".join(r[1] for r in rows)


def _push_arrow(ov: dict, data: mujoco.MjData, trunk_body_id: int) -> tuple[np.ndarray, np.ndarray] | None:
    """The push arrow's (tail, tip), world frame (m): it ends at the push point (default:
    the trunk origin) and points along the force, :data:`ARROW_M_PER_N` long per newton."""
    force = ov.get("push")
    norm = 0.0 if force is None else float(np.linalg.norm(force))
    if norm == 0.0:
        return None
    tip = ov["push_point"] if "push_point" in ov else np.array(data.xpos[trunk_body_id], dtype=float)
    length = min(ARROW_M_PER_N * norm, ARROW_MAX_LENGTH)
    return tip - force / norm * length, tip


def _init_arrow(geom: mujoco.MjvGeom, ends: tuple[np.ndarray, np.ndarray]) -> None:
    mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(), ARROW_RGBA)
    mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_ARROW, ARROW_WIDTH, ends[0], ends[1])


def _structure(model: mujoco.MjModel) -> tuple:
    """What a scene and GL context depend on: models equal here can share them."""
    return (model.nbody, model.ngeom, model.nsite, model.ncam, model.nlight, model.nmat, model.ntex,
            model.nmesh, model.nmeshvert, model.nhfield, model.nskin, model.nflex,
            bytes(model.geom_type), bytes(model.geom_dataid))


def _check_size(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise BalanceEnvTypeError(f"{name} must be an int number of pixels, got {value!r}")
    if value <= 0:
        raise BalanceEnvValueError(f"{name} must be a positive number of pixels, got {value!r}")
    return int(value)


def _check_buffer(model: mujoco.MjModel, width: int, height: int) -> None:
    g = model.vis.global_
    if width > g.offwidth or height > g.offheight:
        raise BalanceEnvValueError(
            f"image size {width} x {height} exceeds the model's offscreen buffer {g.offwidth} x {g.offheight} "
            f"(<visual><global offwidth offheight>); allowed: width <= {g.offwidth}, height <= {g.offheight}"
        )


def _font_scale(height: int) -> mujoco.mjtFontScale:
    """MuJoCo's smallest text (scale 100, 18 px rows) below 600 px of frame height."""
    return mujoco.mjtFontScale.mjFONTSCALE_100 if height < 600 else mujoco.mjtFontScale.mjFONTSCALE_150


class _Offscreen:
    """One GL context, MuJoCo render context and scene for offscreen RGB frames."""

    def __init__(self, model: mujoco.MjModel, width: int, height: int):
        self.gl = mujoco.GLContext(width, height)
        try:
            self.gl.make_current()
            self.con = mujoco.MjrContext(model, _font_scale(height))
        except mujoco.FatalError as exc:
            self.gl.free()
            raise BalanceEnvRuntimeError(
                f"offscreen rendering could not create an OpenGL context ({exc}); on a machine without a "
                f"display set MUJOCO_GL=egl (or osmesa) before mujoco is first imported "
                f"(MUJOCO_GL is {os.environ.get('MUJOCO_GL')!r} here)"
            ) from exc
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.con)
        self.scn = mujoco.MjvScene(model, MAX_GEOM)
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self.opt, self.pert = mujoco.MjvOption(), mujoco.MjvPerturb()

    def render(self, model, data, cam, text: tuple[str, str], arrow: tuple | None) -> np.ndarray:
        self.gl.make_current()
        mujoco.mjv_updateScene(model, data, self.opt, self.pert, cam, mujoco.mjtCatBit.mjCAT_ALL, self.scn)
        if arrow is not None and self.scn.ngeom < self.scn.maxgeom:
            _init_arrow(self.scn.geoms[self.scn.ngeom], arrow)
            self.scn.ngeom += 1
        mujoco.mjr_render(self.rect, self.scn, self.con)
        if text[0]:
            mujoco.mjr_overlay(mujoco.mjtFont.mjFONT_SHADOW, mujoco.mjtGridPos.mjGRID_TOPLEFT, self.rect,
                               text[0], text[1], self.con)
        rgb = np.empty((self.rect.height, self.rect.width, 3), dtype=np.uint8)
        mujoco.mjr_readPixels(rgb, None, self.rect, self.con)
        return np.flipud(rgb).copy()  # OpenGL's rows run bottom-up

    def close(self) -> None:
        self.con.free()
        self.gl.free()


def _window_gone(viewer: WindowViewer) -> bool:
    """Whether the user closed the window (its close button, or ESC: Gymnasium's viewer
    then terminates GLFW, and every GLFW call afterwards reports "not initialized")."""
    if viewer.window is None:
        return True
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            closing = glfw.window_should_close(viewer.window)
        except glfw.GLFWError:
            return True
    return bool(closing) or any(issubclass(w.category, glfw.GLFWError) for w in caught)


class EnvRenderer:
    """The env's frames (``"rgb_array"``) or window (``"human"``), with a video overlay.

    Arguments are checked here (so a bad ``width`` fails when the env is made) and, for
    ``"human"``, the display (:func:`check_human_display`); GL resources are made at the
    first :meth:`render`.

    Args:
        spec: the robot (a :class:`~balance_env.robot.RobotSpec`): its trunk is the
            camera's target and its ``template`` model bounds the image size.
        mode: ``"rgb_array"`` or ``"human"``.
        width, height: image (or window) size in pixels.
        camera: a camera name from the model; default: the model's ``"track"`` camera if
            it has one, else a camera tracking the trunk (:data:`TRACK_CAMERA`).
    """

    def __init__(self, spec, mode: str, width: int = 480, height: int = 360, camera: str | None = None):
        template = getattr(spec, "template", None)
        if not isinstance(template, mujoco.MjModel) or not isinstance(getattr(spec, "trunk_body_id", None), int):
            raise BalanceEnvTypeError(f"spec must be a RobotSpec, got {type(spec).__name__}")
        if mode not in RENDER_MODES:
            raise BalanceEnvValueError(f"unknown render mode {mode!r}; allowed: {', '.join(RENDER_MODES)}")
        self.mode = mode
        self.width, self.height = _check_size("width", width), _check_size("height", height)
        if mode == "rgb_array":
            _check_buffer(template, self.width, self.height)
        self.trunk_body_id = spec.trunk_body_id
        self.camera = self._make_camera(template, camera)
        if mode == "human":
            check_human_display()
        self._offscreen: _Offscreen | None = None
        self._viewer: WindowViewer | None = None
        self._structure: tuple | None = None
        self._window_closed = False
        self._closed = False

    def _make_camera(self, model: mujoco.MjModel, name: str | None) -> mujoco.MjvCamera:
        cam = mujoco.MjvCamera()
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "track" if name is None else name)
        if name is not None and cid < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
            raise BalanceEnvKeyError(f"model has no camera named {name!r}; its cameras: {names}")
        if cid >= 0:
            cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_FIXED, cid
        else:
            cam.type, cam.fixedcamid = mujoco.mjtCamera.mjCAMERA_TRACKING, -1
            cam.trackbodyid = self.trunk_body_id
            cam.distance = TRACK_CAMERA["distance"]
            cam.azimuth, cam.elevation = TRACK_CAMERA["azimuth"], TRACK_CAMERA["elevation"]
        return cam

    def render(self, model: mujoco.MjModel, data: mujoco.MjData, overlay: Mapping | None = None):
        """Draw ``data`` (call ``mj_forward`` or step first); never writes to model or data.

        Args:
            model, data: the current simulation (a model swapped at reset is picked up).
            overlay: ``None`` or a dict with any of :data:`OVERLAY_KEYS`: ``"time"`` (s),
                ``"controller"`` (a name), ``"push"`` (the push force acting now, N,
                world frame, or ``None``) and ``"push_point"`` (where it acts, world
                frame, m; default: the trunk origin).

        Returns:
            ``"rgb_array"``: a new ``(height, width, 3)`` uint8 array; ``"human"``: ``None``.
        """
        if self._closed:
            raise BalanceEnvRuntimeError("EnvRenderer is closed; make a new one to render again")
        if not isinstance(model, mujoco.MjModel) or not isinstance(data, mujoco.MjData):
            raise BalanceEnvTypeError(f"render needs an MjModel and an MjData, got {type(model).__name__} "
                                      f"and {type(data).__name__}")
        ov = _check_overlay(overlay)
        structure = _structure(model)
        same = structure == self._structure
        self._structure = structure
        arrow = _push_arrow(ov, data, self.trunk_body_id)
        if self.mode == "rgb_array":
            if self._offscreen is None or not same:
                _check_buffer(model, self.width, self.height)
                if self._offscreen is not None:
                    self._offscreen.close()
                    self._offscreen = None
                self._offscreen = _Offscreen(model, self.width, self.height)
            return self._offscreen.render(model, data, self.camera, _overlay_text(ov), arrow)
        self._render_window(model, data, ov, arrow, same)
        return None

    def _render_window(self, model, data, ov: dict, arrow, same: bool) -> None:
        if self._window_closed:
            return
        v = self._viewer
        if v is not None and _window_gone(v):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", glfw.GLFWError)
                v.close()
            self._viewer, self._window_closed = None, True
            warnings.warn("the render window was closed; human rendering stops for this env", stacklevel=3)
            return
        if v is None or not same:
            if v is not None:
                v.close()
            v = self._viewer = WindowViewer(model, data, self.width, self.height, MAX_GEOM)
            for attr in ("type", "fixedcamid", "trackbodyid", "distance", "azimuth", "elevation"):
                setattr(v.cam, attr, getattr(self.camera, attr))
        else:  # same structure: keep the window (and the user's camera), show the new model
            v.model, v.data = model, data
        text = _overlay_text(ov)
        if text[0]:
            v.add_overlay(mujoco.mjtGridPos.mjGRID_BOTTOMRIGHT, text[0], text[1])  # clear of the menu
        if arrow is not None:
            g = mujoco.MjvGeom()
            _init_arrow(g, arrow)
            v.add_marker(type=mujoco.mjtGeom.mjGEOM_ARROW, pos=np.array(g.pos, dtype=float),
                         mat=np.array(g.mat, dtype=float).ravel(), size=np.array(g.size, dtype=float),
                         rgba=ARROW_RGBA)
        v.render()

    def close(self) -> None:
        """Free the GL context / close the window.  Idempotent."""
        if self._offscreen is not None:
            self._offscreen.close()
            self._offscreen = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self._closed = True

    def __enter__(self) -> EnvRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# ---------------------------------------------------------------------- offscreen pictures
Camera = str | int | mujoco.MjvCamera


def make_free_camera(
    lookat: Sequence[float],
    distance: float,
    azimuth: float,
    elevation: float,
) -> mujoco.MjvCamera:
    """A free camera orbiting ``lookat``.

    Args:
        lookat: the point (world frame, m) the camera looks at.
        distance: camera distance from ``lookat`` (m), > 0.
        azimuth: heading of the viewing direction in degrees, counter-clockwise from
            +x about +z: 0 looks along +x (camera on the -x side), 90 looks along +y
            (camera on -y), 180 looks along -x (camera on +x, i.e. in front of a robot
            facing +x).
        elevation: pitch of the viewing direction in degrees; negative looks down.
    """
    lookat = np.asarray(lookat, dtype=float).reshape(-1)
    if lookat.shape != (3,):
        raise BalanceEnvValueError(f"lookat must be 3 numbers, got {lookat!r}")
    if not distance > 0:
        raise BalanceEnvValueError(f"distance must be > 0, got {distance!r}")
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.fixedcamid = -1
    cam.trackbodyid = -1
    cam.lookat[:] = lookat
    cam.distance = float(distance)
    cam.azimuth = float(azimuth)
    cam.elevation = float(elevation)
    return cam


class OffscreenRenderer:
    """Renders RGB frames of one model; one :class:`mujoco.Renderer` per image size.

    The underlying renderers (each with its own GL context) are created on first use of
    a size and reused.  Call :meth:`close` (or use the object as a context manager) to
    free the GL resources.

    Args:
        model: the model to draw.
        width, height: default image size (pixels).
        scene_option: optional :class:`mujoco.MjvOption` (geom groups, frames, ...);
            MuJoCo's defaults when omitted.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        width: int = 640,
        height: int = 480,
        scene_option: mujoco.MjvOption | None = None,
    ) -> None:
        self.model = model
        self.width = int(width)
        self.height = int(height)
        self.scene_option = scene_option
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._closed = False

    def _renderer(self, width: int, height: int) -> mujoco.Renderer:
        if self._closed:
            raise BalanceEnvRuntimeError("OffscreenRenderer is closed")
        key = (int(width), int(height))
        r = self._renderers.get(key)
        if r is None:
            if key[0] <= 0 or key[1] <= 0:
                raise BalanceEnvValueError(f"image size must be positive, got {key[0]} x {key[1]}")
            _check_buffer(self.model, key[0], key[1])
            r = mujoco.Renderer(self.model, height=key[1], width=key[0])
            self._renderers[key] = r
        return r

    def render(
        self,
        data: mujoco.MjData,
        camera: Camera = -1,
        width: int | None = None,
        height: int | None = None,
    ) -> np.ndarray:
        """One RGB frame of ``data`` as it is (call ``mj_forward`` first after setting qpos).

        Args:
            data: the state to draw.
            camera: a camera name or id from the model, ``-1`` for MuJoCo's default free
                camera, or a :class:`mujoco.MjvCamera` (see :func:`make_free_camera`).
            width, height: image size; this renderer's defaults when omitted.

        Returns:
            a new ``(height, width, 3)`` uint8 array.
        """
        r = self._renderer(self.width if width is None else width, self.height if height is None else height)
        if isinstance(camera, str) and mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera) < 0:
            raise BalanceEnvValueError(f"model has no camera named {camera!r}")
        r.update_scene(data, camera=camera, scene_option=self.scene_option)
        return np.array(r.render(), dtype=np.uint8, copy=True)

    def close(self) -> None:
        """Free the GL contexts; the object cannot render afterwards.  Idempotent."""
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
        self._closed = True

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self) -> None:  # best effort; explicit close() is preferred
        try:
            self.close()
        except Exception:
            pass


#: How many models :func:`render_frame` keeps a renderer for (least recently used evicted).
CACHE_SIZE = 4

# id(model) -> (model, renderer).  The renderer references the model anyway, so the
# cache holds it strongly (a weak-key cache could never drop it); it is bounded instead,
# and holding the model keeps its id from being reused while the entry lives.
_CACHE: OrderedDict[int, tuple[mujoco.MjModel, OffscreenRenderer]] = OrderedDict()


def render_frame(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    camera: Camera = -1,
    width: int = 640,
    height: int = 480,
) -> np.ndarray:
    """One ``(height, width, 3)`` uint8 RGB frame of ``data``.

    Reuses a cached :class:`OffscreenRenderer` per model (one GL renderer per image
    size) for the last :data:`CACHE_SIZE` models; :func:`close_cached_renderers` frees
    them.  See :meth:`OffscreenRenderer.render`.
    """
    entry = _CACHE.get(id(model))
    if entry is None or entry[0] is not model:
        entry = (model, OffscreenRenderer(model, width, height))
        _CACHE[id(model)] = entry
        while len(_CACHE) > CACHE_SIZE:
            _, (_, old) = _CACHE.popitem(last=False)
            old.close()
    else:
        _CACHE.move_to_end(id(model))
    return entry[1].render(data, camera, width=width, height=height)


def close_cached_renderers() -> None:
    """Close the renderers :func:`render_frame` keeps."""
    for _, r in list(_CACHE.values()):
        r.close()
    _CACHE.clear()
