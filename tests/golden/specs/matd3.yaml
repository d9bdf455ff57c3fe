# Golden plain MATD3: no shield.
spec_version: 1
name: golden-matd3
env: {num_envs: 8, max_steps: 60}
learner:
  algorithm: matd3
  batch_size: 64
  buffer_size: 4000
  warmup: 256
  update_every: 50
  hidden_sizes: [16, 16]
  noise: {decay_episodes: 60}
evaluation: {episodes: 20, every_windows: 3, periodic_episodes: 10}
logging: {checkpoint_every_windows: 2}
shield: {kind: none, window: 10}
schedule:
  - {mode: none, episodes: 80}
