# Golden SAILR-MADDPG: advantage-based intervention, its cost critic learned online.
spec_version: 1
name: golden-sailr-maddpg
env: {num_envs: 8, max_steps: 60}
learner:
  batch_size: 64
  buffer_size: 4000
  warmup: 256
  update_every: 50
  hidden_sizes: [16, 16]
  noise: {decay_episodes: 60}
evaluation: {episodes: 20, every_windows: 3, periodic_episodes: 10}
logging: {checkpoint_every_windows: 2}
shield: {kind: sailr, window: 10, sailr: {eta: 0.0}}  # eta 0: it intervenes at this budget
schedule:
  - {mode: intervene, episodes: 80}
