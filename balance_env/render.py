"""Offscreen rendering helpers around :class:`mujoco.Renderer`.

Pictures of a model for documentation and debugging, without a window::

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
importing mujoco).

Image size: an offscreen buffer is limited by the model's ``<visual><global offwidth
offheight>`` (HOAP-1's file sets 1280 x 960; MuJoCo's default is 640 x 480).  A larger
request raises :class:`ValueError`.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Sequence

import mujoco
import numpy as np

__all__ = ["OffscreenRenderer", "make_free_camera", "render_frame", "close_cached_renderers"]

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
        raise ValueError(f"lookat must be 3 numbers, got {lookat!r}")
    if not distance > 0:
        raise ValueError(f"distance must be > 0, got {distance!r}")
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
            raise RuntimeError("OffscreenRenderer is closed")
        key = (int(width), int(height))
        r = self._renderers.get(key)
        if r is None:
            if key[0] <= 0 or key[1] <= 0:
                raise ValueError(f"image size must be positive, got {key[0]} x {key[1]}")
            # mujoco.Renderer raises ValueError when the size exceeds offwidth/offheight.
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
            raise ValueError(f"model has no camera named {camera!r}")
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
