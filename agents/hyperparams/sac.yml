# SAC hyperparameters for the balance_env ids, in rl-baselines3-zoo's format: "<env id>"
# is the default action mode (residual) and the entry rl-zoo3 reads, the other modes are
# "<env id>-<action mode>" (see ppo.yml for how train.py uses them).
#
# Keys that are not SAC constructor arguments:
#   n_timesteps, n_envs, normalize, env_kwargs   as in ppo.yml
#   callback     balance_env.agents.callbacks.ZeroInitCallback = the zero-initialised
#                start (train.py: zero_init: true): the actor's mean layer (actor.mu) has
#                zero weights and bias, so the deterministic action tanh(0) = 0 exactly,
#                and the log-std layer (actor.log_std) has zero weights and bias =
#                policy_kwargs.log_std_init (-2 -> std 0.135 before the tanh).  SB3
#                itself uses log_std_init only with gSDE; the callback applies it here.
#   zero_init    (train.py only) the same as a flag; false for joint_residual (pure-RL
#                baseline, standard SB3 init).
#   warmup       (train.py only) "policy": the first learning_starts steps are collected
#                with the (zero-initialised, small-noise) policy, i.e. near the pure
#                method; "random": SB3's default, uniform random actions in [-1, 1].
#                Default: "policy" with zero_init.  rl-zoo3 always warms up at random.
#   save_replay_buffer  (train.py only) also save the replay buffer with checkpoints and
#                the final model (needed for an exact --resume; ~0.5 GB per 1M
#                transitions).  Without it a resumed SAC run first refills
#                learning_starts transitions with the current policy before it trains.
# policy_kwargs.activation_fn: SB3's default for SAC, relu.

_anchors:
  sac_common: &sac_common           # SAC arguments and rl-zoo3's own keys only
    policy: MlpPolicy
    n_timesteps: 500000
    n_envs: 4
    normalize: {norm_obs: true, norm_reward: false}
    learning_rate: 3.0e-4
    buffer_size: 500000
    learning_starts: 5000
    batch_size: 256
    tau: 0.005
    gamma: 0.99
    train_freq: 1                   # every vector step (n_envs transitions) ...
    gradient_steps: 4               # ... 4 gradient steps: one update per transition
    ent_coef: auto
    env_kwargs: {}
    policy_kwargs:
      net_arch: [256, 256]
      log_std_init: -2.0
  sac_method: &sac_method
    <<: *sac_common
    callback: balance_env.agents.callbacks.ZeroInitCallback
  sac_pure_rl: &sac_pure_rl
    <<: *sac_common
    n_timesteps: 1500000
    zero_init: false
    learning_starts: 10000
    policy_kwargs:
      net_arch: [256, 256]

# ---------------------------------------------------------------- standing, pushes 0.25-1.0 J_cap
balance_env/HOAP1Stand-v2: &stand_residual          # action mode residual (the default; rl-zoo3 reads this one)
  <<: *sac_method
balance_env/HOAP1Stand-v2-gains: &stand_gains
  <<: *sac_method
balance_env/HOAP1Stand-v2-weights: &stand_weights
  <<: *sac_method
balance_env/HOAP1Stand-v2-gains_weights: &stand_gains_weights
  <<: *sac_method
  n_timesteps: 750000
balance_env/HOAP1Stand-v2-joint_offset: &stand_joint_offset      # n joint offsets on top of the balancer
  <<: *sac_method
  n_timesteps: 2000000
  env_kwargs: &stand_training_worlds   # issue 13: the suites' families (balance_env.randomization), one push
    world: mixed
    pushes: {magnitude: [0.5, 1.5], unit: jcap, interval: [1.0, 2.0], max_pushes: 1}
    episode_duration: 5.0
balance_env/HOAP1Stand-v2-residual_joint_offset: &stand_residual_joint_offset
  <<: *sac_method
  n_timesteps: 2000000
  env_kwargs: *stand_training_worlds
balance_env/HOAP1Stand-v2-posture_offset: &stand_posture_offset  # offsets in the null space of the feet/COG constraints
  <<: *sac_method
  n_timesteps: 2000000
  env_kwargs: *stand_training_worlds
balance_env/HOAP1Stand-v2-residual_posture_offset: &stand_residual_posture_offset
  <<: *sac_method
  n_timesteps: 2000000
  env_kwargs: *stand_training_worlds
balance_env/HOAP1Stand-v2-joint_residual: &stand_joint_residual
  <<: *sac_pure_rl
  env_kwargs: *stand_training_worlds

# ---------------------------------------------------------------- walking, pushes 0.1-0.4 J_cap
balance_env/HOAP1Walk-v2: &walk_residual           # action mode residual (the default; rl-zoo3 reads this one)
  <<: *sac_method
  n_timesteps: 1000000
balance_env/HOAP1Walk-v2-gains: &walk_gains
  <<: *sac_method
  n_timesteps: 1000000
balance_env/HOAP1Walk-v2-weights: &walk_weights
  <<: *sac_method
  n_timesteps: 1000000
balance_env/HOAP1Walk-v2-gains_weights: &walk_gains_weights
  <<: *sac_method
  n_timesteps: 1500000
balance_env/HOAP1Walk-v2-joint_offset: &walk_joint_offset      # n joint offsets on top of the balancer
  <<: *sac_method
  n_timesteps: 2000000
  env_kwargs: &walk_training_worlds   # issue 13: the suites' families (balance_env.randomization), one push
    world: mixed
    pushes: {magnitude: [0.0, 2.0], unit: Ns, interval: [1.5, 8.5], max_pushes: 1}
balance_env/HOAP1Walk-v2-residual_joint_offset: &walk_residual_joint_offset
  <<: *sac_method
  n_timesteps: 2000000
  env_kwargs: *walk_training_worlds
balance_env/HOAP1Walk-v2-posture_offset: &walk_posture_offset  # offsets in the null space of the feet/COG constraints
  <<: *sac_method
  n_timesteps: 2000000
  env_kwargs: *walk_training_worlds
balance_env/HOAP1Walk-v2-residual_posture_offset: &walk_residual_posture_offset
  <<: *sac_method
  n_timesteps: 2000000
  env_kwargs: *walk_training_worlds
balance_env/HOAP1Walk-v2-joint_residual: &walk_joint_residual
  <<: *sac_pure_rl
  n_timesteps: 3000000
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
  <<: *sac_pure_rl

balance_env/HOAP1Walk-v1: *walk_residual
balance_env/HOAP1Walk-v1-gains: *walk_gains
balance_env/HOAP1Walk-v1-weights: *walk_weights
balance_env/HOAP1Walk-v1-gains_weights: *walk_gains_weights
balance_env/HOAP1Walk-v1-joint_residual:
  <<: *sac_pure_rl
  n_timesteps: 3000000


balance_env/HOAP1Stand-v0: *stand_residual
balance_env/HOAP1Stand-v0-gains: *stand_gains
balance_env/HOAP1Stand-v0-weights: *stand_weights
balance_env/HOAP1Stand-v0-gains_weights: *stand_gains_weights
balance_env/HOAP1Stand-v0-joint_residual:
  <<: *sac_pure_rl

balance_env/HOAP1Walk-v0: *walk_residual
balance_env/HOAP1Walk-v0-gains: *walk_gains
balance_env/HOAP1Walk-v0-weights: *walk_weights
balance_env/HOAP1Walk-v0-gains_weights: *walk_gains_weights
balance_env/HOAP1Walk-v0-joint_residual:
  <<: *sac_pure_rl
  n_timesteps: 3000000

