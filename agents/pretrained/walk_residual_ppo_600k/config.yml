algo: ppo
env_id: balance_env/HOAP1Walk-v0
action_mode: residual
seed: 0
n_timesteps: 600000
n_envs: 2
env_kwargs:
  pushes:
    magnitude: [0.5, 2.5]
    unit: Ns
    interval: [1.0, 2.0]
hyperparams:
  policy: MlpPolicy
  normalize: {norm_obs: true, norm_reward: false}
  zero_init: true
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  learning_rate: 0.0003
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
    activation_fn: tanh
    log_std_init: -2.0
    ortho_init: true
training: {eval_freq: 25000, eval_episodes: 5, checkpoint_freq: 100000, device: cpu, torch_threads: 1, tensorboard_log: null}
seeds:
  model: 0
  first_rank: 0
  train_envs: [1000000, 1000001]
  eval_env: 10000000
source: {hyperparams_file: agents/hyperparams/ppo.yml, key: balance_env/HOAP1Walk-v0-residual}
effective_hyperparams:
  learning_rate: 0.0003
  n_steps: 512
  batch_size: 256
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
  target_kl: null
  stats_window_size: 100
  policy_kwargs:
    net_arch:
      pi: [256, 256]
      vf: [256, 256]
    activation_fn: tanh
    log_std_init: -2.0
    ortho_init: true
env_spec:
  kwargs:
    pattern: walk
    pushes:
      magnitude: [0.1, 0.4]
      unit: jcap
      interval: [1.0, 2.0]
  max_episode_steps: 1100
versions: {python: 3.11.7, stable_baselines3: 2.9.2, torch: 2.13.0+cpu, gymnasium: 1.4.0, numpy: 2.4.6, mujoco: 4.0.1,
  balance_env: 0.1.0}
command: 'train.py --algo ppo --env balance_env/HOAP1Walk-v0 --action-mode residual --n-envs 2 --timesteps 600000
  --env-kwargs ''{"pushes": {"magnitude": [0.5, 2.5], "unit": "Ns", "interval": [1.0, 2.0]}}'' --out /tmp/runs/walk_residual_600k
  --no-progress'
argv: [--algo, ppo, --env, balance_env/HOAP1Walk-v0, --action-mode, residual, --n-envs, '2', --timesteps, '600000',
  --env-kwargs, '{"pushes": {"magnitude": [0.5, 2.5], "unit": "Ns", "interval": [1.0, 2.0]}}', --out, /tmp/runs/walk_residual_600k,
  --no-progress]
created: '2026-12-15T02:36:10+00:00'
resumed: []
