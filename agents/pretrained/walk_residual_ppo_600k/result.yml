status: completed
error: null
start_timesteps: 0
num_timesteps: 600064
target_timesteps: 600000
wall_time_s: 979.29
steps_per_s: 612.75
n_envs: 2
saved: [final_model.zip, vecnormalize.pkl]
notes: []
finished: '2026-12-15T02:52:37+00:00'
