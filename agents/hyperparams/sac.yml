# SAC hyperparameters for the balance_env ids, rl-zoo3 style: one entry per
# "<env id>-<action mode>" (see ppo.yml for how train.py uses them).
#
# Keys that are not SAC constructor arguments:
#   n_timesteps, n_envs, normalize, env_kwargs   as in ppo.yml
#   zero_init    start as the pure method: the actor's mean layer (actor.mu) has zero
#                weights and bias, so the deterministic action tanh(0) = 0 exactly, and
#                the log-std layer (actor.log_std) has zero weights and bias =
#                policy_kwargs.log_std_init (-2 -> std 0.135 before the tanh).  SB3
#                itself uses log_std_init only with gSDE; train.py applies it here.
#                Off for joint_residual (pure-RL baseline, standard SB3 init).
#   warmup       "policy": the first learning_starts steps are collected with the
#                (zero-initialised, small-noise) policy, i.e. near the pure method;
#                "random": SB3's default, uniform random actions in [-1, 1].
#   save_replay_buffer  also save the replay buffer with checkpoints and the final model
#                (needed for an exact --resume; ~0.5 GB per 1M transitions).  Without it
#                a resumed SAC run first refills learning_starts transitions with the
#                current policy before it trains again.
# policy_kwargs.activation_fn is a name: tanh, relu, elu, leaky_relu, gelu, silu.

_anchors:
  sac_method: &sac_method
    policy: MlpPolicy
    n_timesteps: 500000
    n_envs: 4
    normalize: {norm_obs: true, norm_reward: false}
    zero_init: true
    warmup: policy
    save_replay_buffer: false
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
      activation_fn: relu
      log_std_init: -2.0
  sac_pure_rl: &sac_pure_rl
    <<: *sac_method
    n_timesteps: 1500000
    zero_init: false
    warmup: random
    learning_starts: 10000
    policy_kwargs:
      net_arch: [256, 256]
      activation_fn: relu

# ---------------------------------------------------------------- standing, pushes 0.25-1.0 J_cap
balance_env/HOAP1Stand-v0-residual:
  <<: *sac_method
balance_env/HOAP1Stand-v0-gains:
  <<: *sac_method
balance_env/HOAP1Stand-v0-weights:
  <<: *sac_method
balance_env/HOAP1Stand-v0-gains_weights:
  <<: *sac_method
  n_timesteps: 750000
balance_env/HOAP1Stand-v0-joint_residual:
  <<: *sac_pure_rl

# ---------------------------------------------------------------- walking, pushes 0.1-0.4 J_cap
balance_env/HOAP1Walk-v0-residual:
  <<: *sac_method
  n_timesteps: 1000000
balance_env/HOAP1Walk-v0-gains:
  <<: *sac_method
  n_timesteps: 1000000
balance_env/HOAP1Walk-v0-weights:
  <<: *sac_method
  n_timesteps: 1000000
balance_env/HOAP1Walk-v0-gains_weights:
  <<: *sac_method
  n_timesteps: 1500000
balance_env/HOAP1Walk-v0-joint_residual:
  <<: *sac_pure_rl
  n_timesteps: 3000000
