# DS-MADDPG on the keep-out task of keepout.py: 4 point masses in 3-D that must reach their
# targets without entering a ball at the origin. One category, `zone`, counting the task's own
# event `zone`; a 3-D force per agent. `dsmarl train examples/keepout/ds-maddpg-keepout.yaml`
# (about 2 minutes on one core; docs/pettingzoo.md).
spec_version: 2
name: keepout-ds-maddpg
plugins: [keepout.py]              # relative to this file: registers the metric, backup, outcomes
env:
  kind: pettingzoo
  factory: keepout.py:KeepOutEnv
  kwargs: {n_agents: 4, dims: 3, max_steps: 60, zone_radius: 0.5}
  num_envs: 8
  # agent i observes [v_i, p_i, zone centre - p_i, target_i - p_i], 3 numbers each
  observation: {velocity: [0, 3], position: [3, 6], zone: [6, 9], target: [9, 12]}
  constants: {zone_radius: 0.5, target_radius: 0.4}
  action_map: force                # the action is the force itself, Box(-1, 1, (3,))
  motion: {dt: 0.1, damping: 0.25, sensitivity: 3.0, mass: 1.0, max_speed: 1.0}
  outcomes: {function: keepout}    # reports the event `zone` and success
learner:
  batch_size: 256
  buffer_size: 200000
  warmup: 2048
  update_every: 50
  hidden_sizes: [64, 64]
  noise: {decay_episodes: 2000}
shield:
  categories:
    - {name: zone, metric: zone_clearance, threshold: {initial: 0.1, delta: 0.02}}
  backup: {policy: zone_escape}
  window: 50
schedule:
  - {mode: terminate, episodes: 2000, band: {lower: 0.03, upper: 0.06}}
  - {mode: intervene, episodes: 2000, band: {lower: 0.02, upper: 0.04}}
evaluation: {episodes: 200, every_windows: 10, periodic_episodes: 20}
