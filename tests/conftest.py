import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering on a headless machine

import numpy as np
import pytest

from balance_env.pattern import standing_pattern
from balance_env.robot import biped25, hoap1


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
    """Run ``controller`` on a fresh simulation; returns the list of measurements,
    the records and whether the robot fell (checked every 10 ticks)."""
    from balance_env.sim import Simulation, fallen

    sim = Simulation(spec, model)
    for p in pushes:
        sim.schedule_push(p)
    controller.reset(sim.measure(), pattern.sample(0))
    meas, recs = [], []
    z0 = spec.stand_qpos[2]
    for i in range(int(round(duration / sim.dt))):
        m = sim.measure()
        theta, rec = controller.step(m, pattern.sample(i), pattern.sample(i + 1))
        meas.append(m)
        recs.append(rec)
        if callback is not None:
            callback(sim, m, theta)
        sim.step(theta)
        if i % 10 == 0 and fallen(spec, sim.model, sim.data, z0):
            return meas, recs, True
    return meas, recs, False


def tilt_deg(R):
    return float(np.rad2deg(np.arccos(np.clip(R[2, 2], -1.0, 1.0))))
