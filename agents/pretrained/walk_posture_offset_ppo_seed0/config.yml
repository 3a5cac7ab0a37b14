algo: ppo
env_id: balance_env/HOAP1Walk-v2
action_mode: posture_offset
seed: 0
n_timesteps: 2000000
n_envs: 4
env_kwargs:
  world: mixed
  pushes:
    magnitude: [0.0, 2.0]
    unit: Ns
    interval: [1.5, 8.5]
    max_pushes: 1
  controller: cog_jacobian_robust
  joint_offset_scale: 0.02
  action_filter: 0.0
hyperparams:
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: false}
  n_steps: 1024
  batch_size: 512
  n_epochs: 10
  learning_rate: 0.0001
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
      pi: [256, 256]
      vf: [256, 256]
    log_std_init: -2.0
    ortho_init: true
  target_kl: 0.02
  zero_init: true
training: {eval_freq: 100000, eval_episodes: 20, checkpoint_freq: 100000, device: cpu, torch_threads: 1, tensorboard_log: null,
  vec_env: dummy}
seeds:
  model: 0
  first_rank: 8
  train_envs: [1000008, 1000009, 1000010, 1000011]
  eval_env: 10000000
source: {hyperparams_file: 'balance_env.agents:hyperparams/ppo.yml', key: balance_env/HOAP1Walk-v2-posture_offset}
effective_hyperparams:
  learning_rate: 0.0001
  n_steps: 1024
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  clip_range_vf: null
  normalize_advantage: true
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  use_sde: false
  sde_sample_freq: -1
  rollout_buffer_class: null
  rollout_buffer_kwargs: null
  target_kl: 0.02
  stats_window_size: 100
  policy_kwargs:
    net_arch:
      pi: [256, 256]
      vf: [256, 256]
    log_std_init: -2.0
    ortho_init: true
env_spec:
  kwargs:
    pattern: walk
    pushes:
      magnitude: [0.1, 0.4]
      unit: jcap
      interval: [1.0, 2.0]
    world:
      contact: elliptic_noslip
      sensing: {mode: estimated}
    observation_extras: all
  max_episode_steps: 1100
versions: {python: 3.11.7, stable_baselines3: 2.9.2, torch: 2.13.0+cpu, gymnasium: 1.4.0, numpy: 2.4.6, mujoco: 4.1.0,
  numba: 0.68.1, scipy: 1.17.1, balance_env: 0.1.0}
command: train.py --algo ppo --env balance_env/HOAP1Walk-v2 --action-mode posture_offset --vec-env dummy --eval-freq
  100000 --eval-episodes 20 --checkpoint-freq 100000 --no-progress --seed 0 --out /work/main/runs/walk_posture_offset/seed_0
argv: [--algo, ppo, --env, balance_env/HOAP1Walk-v2, --action-mode, posture_offset, --vec-env, dummy, --eval-freq,
  '100000', --eval-episodes, '20', --checkpoint-freq, '100000', --no-progress, --seed, '0', --out, /work/main/runs/walk_posture_offset/seed_0]
created: '2026-12-16T09:32:03+00:00'
resumed:
- from: /work/main/runs/walk_posture_offset/seed_0/final_model.zip
  at_timesteps: 727648
  command: train.py --resume /work/main/runs/walk_posture_offset/seed_0/final_model.zip
  previous:
    n_timesteps: 2000000
    n_envs: 4
    first_rank: 0
    result:
      status: interrupted
      error: null
      start_timesteps: 0
      num_timesteps: 727648
      target_timesteps: 2000000
      wall_time_s: 3356.471
      steps_per_s: 216.79
      n_envs: 4
      saved: [final_model.zip, vecnormalize.pkl]
      notes: []
      finished: '2026-12-16T10:28:23+00:00'
  time: '2026-12-16T10:51:07+00:00'
- from: /work/main/runs/walk_posture_offset/seed_0/final_model.zip
  at_timesteps: 752764
  command: train.py --resume /work/main/runs/walk_posture_offset/seed_0/final_model.zip
  previous:
    n_timesteps: 2000000
    n_envs: 4
    first_rank: 4
    result:
      status: interrupted
      error: null
      start_timesteps: 727648
      num_timesteps: 752764
      target_timesteps: 2000000
      wall_time_s: 56.789
      steps_per_s: 442.27
      n_envs: 4
      saved: [final_model.zip, vecnormalize.pkl]
      notes: [VecNormalize statistics from /work/main/runs/walk_posture_offset/seed_0/vecnormalize.pkl]
      finished: '2026-12-16T10:52:07+00:00'
  time: '2026-12-16T10:52:32+00:00'
