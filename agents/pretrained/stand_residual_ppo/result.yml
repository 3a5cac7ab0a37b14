status: completed
error: null
start_timesteps: 0
num_timesteps: 120832
target_timesteps: 120000
wall_time_s: 668.855
steps_per_s: 180.66
n_envs: 1
saved: [final_model.zip, vecnormalize.pkl]
notes: []
finished: '2026-12-15T00:27:34+00:00'
