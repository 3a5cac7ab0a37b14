# PPO hyperparameters for the balance_env ids, in rl-baselines3-zoo's format.
#
# Entries: "<env id>" is the env's default action mode (residual) and is the entry
# rl-zoo3 reads (python -m rl_zoo3.train --algo ppo --env balance_env/HOAP1Stand-v2
# --gym-packages balance_env -conf agents/hyperparams/ppo.yml; installed, the folder is
# balance_env.agents.hparams.HYPERPARAMS_DIR); the other
# modes are "<env id>-<action mode>" (train.py --action-mode MODE).  train.py reads the
# entry, applies the command-line overrides (--timesteps, --n-envs, --hyperparams
# KEY=VALUE, --env-kwargs) and writes the result to RUN/config.yml, which is what a rerun
# (--config) and a resume use.
#
# Keys that are not PPO constructor arguments:
#   n_timesteps  total environment steps of the run (all envs together)
#   n_envs       parallel training envs (train.py: SubprocVecEnv when > 1)
#   normalize    VecNormalize options: observations only (norm_reward: false); `false`
#                turns normalisation off.  The stats are saved as vecnormalize.pkl
#   env_kwargs   extra BalanceEnv arguments (merged under --env-kwargs)
#   callback     balance_env.agents.callbacks.ZeroInitCallback = the zero-initialised
#                start (train.py reads it as zero_init: true): the last layer of the mean
#                action (policy.action_net) has zero weights and bias, so the
#                deterministic action is exactly 0 and a zero action is the balancer
#                unchanged, bit for bit.  Exploration starts small: log_std_init = -2 ->
#                std 0.135.
#   zero_init    (train.py only, never in an entry rl-zoo3 reads) the same, as a flag;
#                false for joint_residual (no balancer inside; pure-RL baseline,
#                standard SB3 init, log_std_init = -1).
# policy_kwargs.activation_fn: SB3's default for PPO, tanh (train.py also takes a name:
# tanh, relu, elu, leaky_relu, gelu, silu).  learning_rate may be "lin_<x>" (linear decay).
#
# Budgets: with a zero action the env steps at about 1,100-1,500 steps/s per core in the
# balancer modes (README, "Speed"); PPO training with its updates runs at 500-850 steps/s
# on 2 shared cores (python benchmarks/bench_train.py; 4 envs, n_steps 1024, batch 512 is
# the fastest sensible setting found; pass --vec-env dummy when the cores are shared), so
# 2M steps take 40-70 min.

_anchors:
  ppo_common: &ppo_common           # PPO arguments and rl-zoo3's own keys only
    policy: MlpPolicy
    n_timesteps: 1000000
    n_envs: 4                       # benchmarks/bench_train.py: 4 envs are the fastest on 2 cores
    normalize: {norm_obs: true, norm_reward: false}
    n_steps: 1024                   # x 4 envs = 4096 steps per update (4 episodes)
    batch_size: 512
    n_epochs: 10
    learning_rate: 3.0e-4
    gamma: 0.99                     # horizon ~1 s: a push is recovered within ~1 s
    gae_lambda: 0.95
    clip_range: 0.2
    ent_coef: 0.0
    vf_coef: 0.5
    max_grad_norm: 0.5
    env_kwargs: {}
    policy_kwargs:
      net_arch: {pi: [256, 256], vf: [256, 256]}
      log_std_init: -2.0
      ortho_init: true
  ppo_method: &ppo_method           # the balancer modes: a small correction of a working method
    <<: *ppo_common
    callback: balance_env.agents.callbacks.ZeroInitCallback
  ppo_pure_rl: &ppo_pure_rl         # joint_residual: no balancer, RL from the open-loop pattern
    <<: *ppo_common
    n_timesteps: 3000000
    zero_init: false
    policy_kwargs:
      net_arch: {pi: [256, 256], vf: [256, 256]}
      log_std_init: -1.0
      ortho_init: true

# ---------------------------------------------------------------- standing, pushes 0.25-1.0 J_cap
balance_env/HOAP1Stand-v2: &stand_residual          # action mode residual (the default; rl-zoo3 reads this one)
  <<: *ppo_method
balance_env/HOAP1Stand-v2-gains: &stand_gains
  <<: *ppo_method
balance_env/HOAP1Stand-v2-weights: &stand_weights
  <<: *ppo_method
balance_env/HOAP1Stand-v2-gains_weights: &stand_gains_weights
  <<: *ppo_method
  n_timesteps: 1500000              # 26-dimensional action
balance_env/HOAP1Stand-v2-joint_offset: &stand_joint_offset      # n joint offsets on top of the balancer
  <<: *ppo_method
  n_timesteps: 2000000
  env_kwargs: &stand_training_worlds   # issue 13: the suites' families (balance_env.randomization), one push
    world: mixed
    pushes: {magnitude: [0.5, 1.5], unit: jcap, interval: [1.0, 2.0], max_pushes: 1}
    episode_duration: 5.0
balance_env/HOAP1Stand-v2-residual_joint_offset: &stand_residual_joint_offset
  <<: *ppo_method
  n_timesteps: 2000000
  env_kwargs: *stand_training_worlds
balance_env/HOAP1Stand-v2-posture_offset: &stand_posture_offset  # offsets in the null space of the feet/COG constraints
  <<: *ppo_method
  n_timesteps: 2000000
  env_kwargs: *stand_training_worlds
balance_env/HOAP1Stand-v2-residual_posture_offset: &stand_residual_posture_offset
  <<: *ppo_method
  n_timesteps: 2000000
  env_kwargs: *stand_training_worlds
balance_env/HOAP1Stand-v2-joint_residual: &stand_joint_residual
  <<: *ppo_pure_rl
  env_kwargs: *stand_training_worlds

# ---------------------------------------------------------------- walking, pushes 0.1-0.4 J_cap
balance_env/HOAP1Walk-v2: &walk_residual           # action mode residual (the default; rl-zoo3 reads this one)
  <<: *ppo_method
  n_timesteps: 2000000
balance_env/HOAP1Walk-v2-gains: &walk_gains
  <<: *ppo_method
  n_timesteps: 2000000
balance_env/HOAP1Walk-v2-weights: &walk_weights
  <<: *ppo_method
  n_timesteps: 2000000
balance_env/HOAP1Walk-v2-gains_weights: &walk_gains_weights
  <<: *ppo_method
  n_timesteps: 3000000
balance_env/HOAP1Walk-v2-joint_offset: &walk_joint_offset      # n joint offsets on top of the balancer
  <<: *ppo_method
  n_timesteps: 2000000
  env_kwargs: &walk_training_worlds   # issue 13: the suites' families (balance_env.randomization), one push
    world: mixed
    pushes: {magnitude: [0.0, 2.0], unit: Ns, interval: [1.5, 8.5], max_pushes: 1}
balance_env/HOAP1Walk-v2-residual_joint_offset: &walk_residual_joint_offset
  <<: *ppo_method
  n_timesteps: 2000000
  env_kwargs: *walk_training_worlds
balance_env/HOAP1Walk-v2-posture_offset: &walk_posture_offset  # offsets in the null space of the feet/COG constraints
  # over cog_jacobian_robust.  |a| = 1 is 0.02 rad; exploration is PPO's state-independent
  # Gaussian, log_std_init -2 (0.0027 rad), which phase 2 absorbs: on 12 training walks a
  # fresh policy falls 4 times, the zero action once.  target_kl stops an update's epochs
  # early.  Tried first (README, "The learned layer"): joint_offset_scale 0.1 with gSDE at
  # log_std_init -5 (PPO's ratio exploded: approx_kl 3-680, the mean saturated in 100k
  # steps); gSDE at -3.4 and at -4.3: updates stable, but gSDE's noise scales with the
  # policy's hidden features and grew as they trained, the stochastic policy's training
  # walks went from about 25 % to 80-95 % falls within 200-400k steps, and the
  # deterministic one followed.  (The runs of 2026-12-16 also asked for action_filter
  # 0.05, which this mode ignored then and refuses now: they trained unfiltered.)
  <<: *ppo_method
  n_timesteps: 2000000
  learning_rate: 1.0e-4
  target_kl: 0.02
  env_kwargs:
    <<: *walk_training_worlds
    controller: cog_jacobian_robust
    joint_offset_scale: 0.02
balance_env/HOAP1Walk-v2-residual_posture_offset: &walk_residual_posture_offset  # issue 13's combined mode:
  # the COG residual (phase 1) and the posture offsets (phase 2) together, both inside the
  # method; everything else as the posture_offset headline, so the two curves differ by
  # the residual's three numbers only.
  <<: *walk_posture_offset
balance_env/HOAP1Walk-v2-joint_residual: &walk_joint_residual  # issue 13's pure-RL baseline: no balancer
  # The posture_offset headline's budget, lr, target_kl and exploration, so that the two
  # curves differ by the analytic prior only: |a| = 1 is 0.1 rad here, so log_std_init
  # -3.6 is the headline's 0.0027 rad (0.02 rad x e^-2).  At -1 (the pure-RL default,
  # 0.037 rad of white noise per joint at 100 Hz) nearly every training walk falls.
  <<: *ppo_pure_rl
  n_timesteps: 2000000
  learning_rate: 1.0e-4
  target_kl: 0.02
  policy_kwargs:
    net_arch: {pi: [256, 256], vf: [256, 256]}
    log_std_init: -3.6
    ortho_init: true
  env_kwargs: *walk_training_worlds

# ---------------------------------------------------------------- the older ids (-v1, -v0)
# Same entries (their action modes that exist there): the bundled first-release agents
# were trained on -v0; -v1 and -v0 differ only in perturbed worlds, -v2 in the default
# world and the observation extras (CHANGELOG.md).
balance_env/HOAP1Stand-v1: *stand_residual
balance_env/HOAP1Stand-v1-gains: *stand_gains
balance_env/HOAP1Stand-v1-weights: *stand_weights
balance_env/HOAP1Stand-v1-gains_weights: *stand_gains_weights
balance_env/HOAP1Stand-v1-joint_residual:
  <<: *ppo_pure_rl

balance_env/HOAP1Walk-v1: *walk_residual
balance_env/HOAP1Walk-v1-gains: *walk_gains
balance_env/HOAP1Walk-v1-weights: *walk_weights
balance_env/HOAP1Walk-v1-gains_weights: *walk_gains_weights
balance_env/HOAP1Walk-v1-joint_residual:
  <<: *ppo_pure_rl
  n_timesteps: 5000000


balance_env/HOAP1Stand-v0: *stand_residual
balance_env/HOAP1Stand-v0-gains: *stand_gains
balance_env/HOAP1Stand-v0-weights: *stand_weights
balance_env/HOAP1Stand-v0-gains_weights: *stand_gains_weights
balance_env/HOAP1Stand-v0-joint_residual:
  <<: *ppo_pure_rl

balance_env/HOAP1Walk-v0: *walk_residual
balance_env/HOAP1Walk-v0-gains: *walk_gains
balance_env/HOAP1Walk-v0-weights: *walk_weights
balance_env/HOAP1Walk-v0-gains_weights: *walk_gains_weights
balance_env/HOAP1Walk-v0-joint_residual:
  <<: *ppo_pure_rl
  n_timesteps: 5000000

