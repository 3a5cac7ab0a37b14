status: completed
error: null
start_timesteps: 752764
num_timesteps: 2002044
target_timesteps: 2000000
wall_time_s: 5648.104
steps_per_s: 221.19
n_envs: 4
saved: [final_model.zip, vecnormalize.pkl]
notes: [VecNormalize statistics from /work/main/runs/walk_posture_offset/seed_0/vecnormalize.pkl]
finished: '2026-12-16T12:26:46+00:00'
