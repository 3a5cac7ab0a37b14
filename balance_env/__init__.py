"""balance_env: the COG-Jacobian whole-body balancer (Sugihara & Nakamura, IROS 2002)
on a MuJoCo HOAP-1, as a library and as Gymnasium environments.

Environment ids (``gym.make("balance_env:balance_env/HOAP1Stand-v0")`` works without a
prior import):

* ``balance_env/HOAP1Stand-v0``: standing pattern, a random push every 1–2 s of
  0.25–1.0 ``J_cap``; 10 s episodes (1000 agent steps of 10 ms).
* ``balance_env/HOAP1Walk-v0``: the default 10-step walk, random pushes every 1–2 s of
  0.1–0.4 ``J_cap``; episodes as long as the walk plus 1 s (10.36 s, 1036 agent steps).

Layout (the method's block diagram): :mod:`.robot` (model) → :mod:`.pattern` /
:mod:`.walking` (motion generator) → :mod:`.phase1` (pendulum, referential COG) →
:mod:`.phase2` (COG Jacobian, whole-body solve; :mod:`.kinematics`, :mod:`.wls`) →
:mod:`.sim` (servos, physics, pushes); :mod:`.balancer` composes the phases and
:mod:`.env` the whole.
"""

from gymnasium.envs.registration import register, registry

__version__ = "0.1.0"

STAND_ID = "balance_env/HOAP1Stand-v0"
WALK_ID = "balance_env/HOAP1Walk-v0"

if STAND_ID not in registry:
    register(
        id=STAND_ID,
        entry_point="balance_env.env:BalanceEnv",
        max_episode_steps=1000,
        kwargs={"pattern": "stand", "pushes": {"magnitude": (0.25, 1.0), "unit": "jcap", "interval": (1.0, 2.0)}},
    )
if WALK_ID not in registry:
    register(
        id=WALK_ID,
        entry_point="balance_env.env:BalanceEnv",
        max_episode_steps=1100,  # a bound: the env itself truncates at the walk's end + 1 s (1036 steps)
        kwargs={"pattern": "walk", "pushes": {"magnitude": (0.1, 0.4), "unit": "jcap", "interval": (1.0, 2.0)}},
    )
