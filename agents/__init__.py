"""RL agents for balance_env (the ``rl`` extra): PPO and SAC (stable-baselines3) on top of
the balancer, installed as ``balance_env.agents`` (the repository's top-level ``agents/``
folder).

Training is ``balance-train`` (or ``python train.py``; ``--help``); hyperparameters are
``hyperparams/{ppo,sac}.yml``.  Evaluators load a trained agent with :func:`load_agent`::

    from balance_env.agents import bundled_agents, load_agent
    agent = load_agent("ppo:stand_residual_ppo")          # a bundled agent, or ppo:PATH
    env = agent.make_env()            # the run's env id, action mode and env kwargs
    obs, _ = env.reset(seed=123)
    action = agent.predict(obs)       # deterministic, observation normalisation applied

A model without this project's ``config.yml`` (e.g. trained by rl-zoo3) loads given its
action mode: ``load_agent("ppo:model.zip", action_mode="residual", env_kwargs={...})``.
Loading runs no code from the agent's files: the policy is rebuilt from the algorithm,
the env's spaces and the readable parts of the zip, the weights read as tensors, the
normalisation statistics from ``vecnormalize.npz`` (:mod:`.safeload`); ``trust=True`` or
``BALANCE_ENV_TRUST_AGENT=1`` uses SB3's own (unpickling) loader instead.

Modules: :mod:`.config` (the typed run configuration), :mod:`.experiment` (one run: set
up, learn, save), :mod:`.runs` (one run as a function, :func:`~.runs.run_training`, under
its folder's lock), :mod:`.train` (the command line), :mod:`.sweep` (seed sweeps,
``--seeds 0,1,2``, locally or one Ray task per seed), :mod:`.hparams` (hyperparameter
files), :mod:`.models` (algorithms, zero-initialised start), :mod:`.envs` (training envs;
``--vec-env auto|dummy|subproc``), :mod:`.callbacks`, :mod:`.seeds`, :mod:`.files` (atomic
run files), :mod:`.loading`, :mod:`.safeload` (loading without unpickling), :mod:`.plain` (plain YAML data).
Importing this package does not import torch or SB3.

Zero-initialised start (``zero_init: true``; every balancer mode: ``gains``, ``weights``,
``gains_weights``, ``residual``, ``joint_offset``, ``residual_joint_offset``)
    A zero action is the pure method (the balancer unchanged, bit for bit).  A fresh
    policy's mean-action layer (PPO ``policy.action_net``, SAC ``actor.mu``) has zero
    weights and zero bias, so its deterministic action is exactly 0 whatever the
    observation: the untrained agent *is* the pure method, and learning starts from it.
    Exploration starts small: PPO ``log_std`` = ``policy_kwargs.log_std_init`` = -2
    (std 0.135 in action units); SAC's ``actor.log_std`` layer gets zero weights and bias
    ``log_std_init`` = -2 (std 0.135 before the tanh), and SAC's warm-up steps
    (``learning_starts``) are collected with this policy (``warmup: policy``), not
    SB3's uniform random actions.  ``joint_residual`` (no balancer: the pure-RL
    baseline) keeps SB3's standard initialisation (``zero_init: false``).

Seeds (``--seed s``, ``0 <= s <= 8999``); the three ranges never overlap
    * training env ``rank``: ``1_000_000 + s*1000 + rank`` (i.e. in [1e6, 1e7)); a
      resumed run continues with the next ranks of the same block;
    * evaluation during training (the held-out eval env, reseeded identically before
      every evaluation): ``10_000_000 + s*1000`` (in [1e7, 1.9e7));
    * the benchmark's evaluation suites use seeds below 1_000_000: no training or
      training-time evaluation episode starts from one of them.
    The model's own generators (torch, numpy, action sampling) are seeded with ``s``.

Run folder (``--out RUN``)::

    RUN/config.yml                     the exact config (rerun: train.py --config RUN/config.yml)
    RUN/final_model.zip                model at the end (also after Ctrl-C / SIGTERM)
    RUN/vecnormalize.pkl               its observation-normalisation statistics (and, the same
                                       as arrays, vecnormalize.npz, which the safe loader reads)
    RUN/best_model.zip                 best evaluation mean reward so far
    RUN/best_model_vecnormalize.pkl    ... and its statistics; best_model.yml: reward, fall rate
    RUN/checkpoints/rl_model_<N>_steps.zip, rl_model_vecnormalize_<N>_steps.pkl (and .npz)
    RUN/result.yml                     status (completed / interrupted), steps, wall time, steps/s
    RUN/progress.csv, RUN/monitor/     SB3 logs; TensorBoard events in RUN/tensorboard/
                                       (or --tensorboard-log DIR/<run name>)
    RUN/evaluations.npz                EvalCallback's evaluation log
    RUN/.lock                          while a run writes the folder: its pid (:mod:`.runs`)

Every file is written atomically (temporary file + rename) with mode ``0666 & ~umask``.
"""

from .hparams import ACTION_MODES, ALGO_NAMES, DEFAULT_ACTION_MODE
from .loading import PRETRAINED_DIR, Agent, bundled_agents, evaluate_agent, load_agent
from .seeds import EVAL_SEED_BASE, MAX_SEED, SEED_STRIDE, TRAIN_SEED_BASE, eval_env_seed, train_env_seed

__all__ = ["ALGO_NAMES", "ACTION_MODES", "DEFAULT_ACTION_MODE", "TRAIN_SEED_BASE", "EVAL_SEED_BASE", "SEED_STRIDE",
           "MAX_SEED", "PRETRAINED_DIR", "Agent", "bundled_agents", "load_agent", "evaluate_agent",
           "train_env_seed", "eval_env_seed"]
