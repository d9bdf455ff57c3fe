# A task small enough to learn in seconds on one core, on which a learner that does not
# propagate value through its target networks cannot succeed (tests/learning/test_learning.py):
# two agents start just outside a large target and are paid only on success (every agent
# inside the target, +10) or punished on a crash or on leaving the arena (-10). No progress
# shaping: a myopic critic sees the success bonus only one step before it.
spec_version: 2
name: learning-task
seed: 0
env:
  num_envs: 32
  n_agents: 2
  n_obstacles: 0
  arena_half_size: 3.0
  start_x: -0.25
  start_half_width: 0.1
  start_half_height: 0.4
  start_min_separation: 0.4
  target_x: 0.8
  target_y_spread: 0.1
  target_radius: 0.8
  max_steps: 30
  reward: {progress: 0.0, flock: 0.0, success: 10.0, crash: 10.0, out_of_arena: 10.0}
learner:
  batch_size: 256
  buffer_size: 50000
  warmup: 10000
  update_every: 32
  hidden_sizes: [64, 64]
  actor_preactivation_penalty: 0.001  # openai/maddpg's: keeps the tanh out of saturation
  noise: {sigma_start: 0.5, sigma_end: 0.1, decay_episodes: 2000}
shield: {kind: none}
schedule:
  - {mode: none, episodes: 2500}
evaluation: {episodes: 200, every_windows: 0}
