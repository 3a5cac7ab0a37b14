import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering on a headless machine

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from balance_env.pattern import standing_pattern
from balance_env.robot import biped25, hoap1
from balance_env.rollout import Rollout
from balance_env.sim import Simulation


@pytest.fixture(scope="session", autouse=True)
def _mujoco_log_outside_the_tree(tmp_path_factory):
    """MuJoCo appends its warnings to MUJOCO_LOG.TXT in the working directory; the suite
    sends them to a temporary folder so that running it writes nothing into the tree."""
    log = tmp_path_factory.mktemp("mujoco") / "MUJOCO_LOG.TXT"
    if hasattr(mujoco, "MjLogConfig"):  # MuJoCo >= 4: the default handler's file is configurable
        saved, config = mujoco.MjLogConfig.get(), mujoco.MjLogConfig.get()
        config.logfile = str(log)
        config.set()
        yield log
        saved.set()
    else:  # older MuJoCo: a user handler replaces the default (print and file)
        saved = mujoco.get_mju_user_warning()

        def to_file(msg):
            with log.open("a") as f:
                f.write(f"WARNING: {msg}\n")

        mujoco.set_mju_user_warning(to_file)
        yield log
        mujoco.set_mju_user_warning(saved)


@pytest.fixture(scope="session")
def spec():
    return hoap1()


@pytest.fixture(scope="session")
def spec2():
    return biped25()


@pytest.fixture(scope="session")
def stand(spec):
    return standing_pattern(spec)


def run_closed_loop(spec, pattern, controller, duration, pushes=(), callback=None, model=None):
    """Run ``controller`` on a fresh simulation through :class:`Rollout`; returns the list
    of measurements, the records and whether the robot fell (the rollout's fall rule,
    checked after every 10th tick; a physics blow-up counts as a fall)."""
    sim = Simulation(spec, model)
    rollout = Rollout(sim, controller, pattern)
    for p in pushes:
        rollout.schedule(p)
    rollout.reset()
    meas, recs = [], []

    def on_tick(ro, m, theta):
        meas.append(m)
        recs.append(ro.last_record)
        if callback is not None:
            callback(ro.sim, m, theta)

    return meas, recs, rollout.run(duration, on_tick=on_tick).fell


def tilt_deg(R):
    return float(np.rad2deg(np.arccos(np.clip(R[2, 2], -1.0, 1.0))))
