rule: 'median seed by the final held-out fall rate (final_model.zip on the run''s own evaluation episodes): the
  middle element of the seeds sorted by (final fall rate, seed)'
chosen_seed: 0
sweep: runs/walk_posture_offset
command: train.py --algo ppo --env balance_env/HOAP1Walk-v2 --action-mode posture_offset --seeds 0,1,2 --workers
  3 --vec-env dummy --out runs/walk_posture_offset --eval-freq 100000 --eval-episodes 20 --checkpoint-freq 100000
  --no-progress
seeds:
- {seed: 0, run: runs/walk_posture_offset/seed_0, num_timesteps: 2002044, n_timesteps: 2000000, final_fall_rate: 0.3,
  final_falls: 6, final_episodes: 20, last_logged_step: 1952764, last_logged_fall_rate: 0.35, wall_time_s: 9064.0,
  segments: 3}
- {seed: 1, run: runs/walk_posture_offset/seed_1, num_timesteps: 2000056, n_timesteps: 2000000, final_fall_rate: 0.05,
  final_falls: 1, final_episodes: 20, last_logged_step: 1909816, last_logged_fall_rate: 0.09999999999999998, wall_time_s: 9149.0,
  segments: 2}
- {seed: 2, run: runs/walk_posture_offset/seed_2, num_timesteps: 2003792, n_timesteps: 2000000, final_fall_rate: 0.4,
  final_falls: 8, final_episodes: 20, last_logged_step: 1913552, last_logged_fall_rate: 0.30000000000000004, wall_time_s: 9129.0,
  segments: 2}
