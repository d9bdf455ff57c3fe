# Golden DS-MADDPG, intervene phase only (from the initial thresholds, so the shield acts
# often), storing the proposal as an absorbing transition with the crash penalty.
spec_version: 1
name: golden-ds-maddpg-proposed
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
shield: {window: 10, intervene_stores: proposed}
schedule:
  - {mode: intervene, episodes: 80, band: {lower: 0.015, upper: 0.03}}
