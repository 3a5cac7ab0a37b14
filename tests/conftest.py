import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering on a headless machine

import numpy as np
import pytest

from balance_env.pattern import standing_pattern
from balance_env.robot import biped25, hoap1
from balance_env.rollout import Rollout
from balance_env.sim import Simulation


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
