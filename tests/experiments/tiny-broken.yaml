# Rewards overflow to inf once agents move: this run fails with non-finite losses.
spec_version: 1
name: tiny-broken
env: {num_envs: 8, max_steps: 60, reward: {progress: 1.0e+308}}
learner:
  batch_size: 64
  buffer_size: 4000
  warmup: 256
  update_every: 50
  hidden_sizes: [16, 16]
  noise: {decay_episodes: 60}
shield: {kind: none, window: 10}
schedule: [{mode: none, episodes: 60}]
evaluation: {episodes: 20, every_windows: 3, periodic_episodes: 10}
logging: {checkpoint_every_windows: 2}
