"""Contact presets (issue 12 §2): a push the robot survives without tipping leaves its soles
where they were under the chosen anti-creep setting, and the model's own contact creeps.

Tolerance: 0.05 mm of sole travel and 0.01° of yaw (scripts/measure_contact.py:
"elliptic_noslip" leaves 0.004–0.035 mm after 1–2.4 N·s forward/backward pushes, the
model's pyramidal cone 0.14–0.50 mm); on a 5° slope 0.01 mm in 2 s (model: 0.8 mm)."""

import mujoco
import numpy as np
import pytest

from balance_env.errors import BalanceEnvError
from balance_env.sim import Simulation
from balance_env.world import CONTACT_MODES, RECOMMENDED_CONTACT, WorldConfig, WorldSample, build_model
from scripts.measure_contact import slope_creep, stand_episode

TOLERANCE_MM = 0.05


@pytest.mark.parametrize("direction", [0.0, 180.0])
def test_a_survived_no_tip_push_leaves_the_soles_in_place(spec, direction):
    e = stand_episode(spec, RECOMMENDED_CONTACT, 2.0, direction)
    assert not e["fell"] and not e["lifted"]  # survived, no sole left the floor
    assert e["slip_mm"] < TOLERANCE_MM and e["yaw_deg"] < 0.01
    creep = stand_episode(spec, "model", 2.0, direction)
    assert not creep["fell"] and not creep["lifted"]
    assert creep["slip_mm"] > 4 * TOLERANCE_MM  # the model's contact creeps: the test can fail


def test_a_statue_on_a_slope_does_not_creep_with_the_chosen_contact(spec):
    assert abs(slope_creep(spec, RECOMMENDED_CONTACT, 5.0)) * 2.0 < 0.01
    assert slope_creep(spec, "model", 5.0) * 2.0 > 0.5


def test_contact_presets_set_the_documented_options(spec):
    m = {mode: build_model(spec, WorldSample(contact=mode)) for mode in CONTACT_MODES}
    assert m["model"].opt.cone == spec.template.opt.cone == int(mujoco.mjtCone.mjCONE_PYRAMIDAL)
    assert m["elliptic"].opt.cone == int(mujoco.mjtCone.mjCONE_ELLIPTIC) and m["elliptic"].opt.impratio == 10.0
    assert m["noslip"].opt.noslip_iterations == 10 and m["noslip"].opt.cone == spec.template.opt.cone
    robot = m["torsional"].geom_bodyid != 0
    assert np.all(m["torsional"].geom_condim[robot] == 4) and np.all(m["torsional"].geom_condim[~robot] == 3)
    both = m["elliptic_noslip"]
    assert both.opt.cone == int(mujoco.mjtCone.mjCONE_ELLIPTIC) and both.opt.noslip_iterations == 10
    assert WorldConfig().contact == "model"  # the default keeps the nominal world


def test_the_model_contact_is_the_nominal_simulation(spec):
    a, b = Simulation(spec), Simulation(spec, world=WorldSample(contact="model"))
    for _ in range(100):
        a.step(spec.stand_joint_angles)
        b.step(spec.stand_joint_angles)
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)


def test_unknown_contact_is_refused():
    with pytest.raises(BalanceEnvError, match=r"world.contact must be one of \['elliptic'"):
        WorldConfig(contact="frictionless")
