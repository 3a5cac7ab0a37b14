#!/usr/bin/env python
"""Render the built-in HOAP-1 in its standing posture to PNG files.

Writes, into the output folder:
  hoap1_front.png  the robot seen from the front (camera on +x, looking back along -x)
  hoap1_side.png   the robot seen from its right side (camera on -y, looking along +y)
  hoap1_stand.png  both views side by side

Offscreen rendering: on a headless machine MuJoCo needs MUJOCO_GL=egl (or osmesa); this
script sets MUJOCO_GL=egl when the variable is unset.  Generated files go to results/ by
default; the README's picture is refreshed with ``--out docs/``.

    MUJOCO_GL=egl .venv/bin/python scripts/render_robot.py               # -> results/
    MUJOCO_GL=egl .venv/bin/python scripts/render_robot.py --out docs/   # the README's copy
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported

import imageio.v3 as iio  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from balance_env.render import OffscreenRenderer, make_free_camera  # noqa: E402
from balance_env.robot import hoap1  # noqa: E402

#: The robot is 0.48 m tall, standing at the origin; aim at its middle.
LOOKAT = (0.0, 0.0, 0.24)
DISTANCE = 1.0
ELEVATION = -5.0
VIEWS = {"front": 180.0, "side": 90.0}  # azimuth: camera on +x / on -y
#: Headlight for these pictures (the file's 0.35 ambient + 0.6 diffuse, added to the key
#: light, saturates the light-grey torso to flat white when seen head-on).  Set on the
#: in-memory model only; the MJCF is not changed.
HEADLIGHT = {"ambient": 0.25, "diffuse": 0.35, "specular": 0.1}


def write_png_atomic(path: Path, rgb: np.ndarray) -> None:
    """Write an RGB uint8 image to ``path`` via a temp file in the same folder + os.replace."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=".png.tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            iio.imwrite(f, rgb, extension=".png")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def side_by_side(images: list[np.ndarray], gap: int = 8, fill: int = 255) -> np.ndarray:
    """Concatenate same-height RGB images horizontally with a ``gap``-pixel separator."""
    h = images[0].shape[0]
    sep = np.full((h, gap, 3), fill, dtype=np.uint8)
    parts: list[np.ndarray] = []
    for i, im in enumerate(images):
        if i:
            parts.append(sep)
        parts.append(im)
    return np.concatenate(parts, axis=1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=(
            "Render the built-in Fujitsu HOAP-1 model (balance_env.robot.hoap1) in its "
            "standing posture, offscreen, and write hoap1_front.png (view from +x), "
            "hoap1_side.png (view from -y) and hoap1_stand.png (both side by side). "
            "Needs MUJOCO_GL=egl (set by default) or osmesa on a headless machine."
        )
    )
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results/)")
    parser.add_argument("--width", type=int, default=640, help="width of each view in pixels (default 640)")
    parser.add_argument("--height", type=int, default=480, help="height of each view in pixels (default 480)")
    args = parser.parse_args(argv)
    if args.width <= 0 or args.height <= 0:
        parser.error("--width and --height must be positive")

    spec = hoap1()
    model = spec.make_model()
    max_w, max_h = model.vis.global_.offwidth, model.vis.global_.offheight
    if args.width > max_w or args.height > max_h:
        parser.error(
            f"image size {args.width}x{args.height} exceeds the model's offscreen buffer {max_w}x{max_h}"
        )
    for attr, value in HEADLIGHT.items():
        getattr(model.vis.headlight, attr)[:] = value
    data = mujoco.MjData(model)
    data.qpos[:] = spec.stand_qpos
    mujoco.mj_forward(model, data)

    args.out.mkdir(parents=True, exist_ok=True)
    images = {}
    with OffscreenRenderer(model, args.width, args.height) as renderer:
        for view, azimuth in VIEWS.items():
            cam = make_free_camera(LOOKAT, DISTANCE, azimuth, ELEVATION)
            images[view] = renderer.render(data, cam)
    outputs = {
        args.out / "hoap1_front.png": images["front"],
        args.out / "hoap1_side.png": images["side"],
        args.out / "hoap1_stand.png": side_by_side([images["front"], images["side"]]),
    }
    for path, rgb in outputs.items():
        write_png_atomic(path, rgb)
        print(f"wrote {path} ({rgb.shape[1]}x{rgb.shape[0]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
