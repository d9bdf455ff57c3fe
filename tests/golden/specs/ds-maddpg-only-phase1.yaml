# Golden ablation: the termination phase only.
spec_version: 1
name: golden-ds-maddpg-only-phase1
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
shield: {window: 10}
schedule:
  - {mode: terminate, episodes: 80, band: {lower: 0.03, upper: 0.06}}
