# The keep-out task of examples/keepout (its own event `zone`, a 3-D force per agent), small
# enough for a test: both phases, Eq. (1) moving the threshold, checkpoints mid-run.
spec_version: 1
name: tiny-keepout
plugins: [../../examples/keepout/keepout.py]
env:
  kind: pettingzoo
  factory: ../../examples/keepout/keepout.py:KeepOutEnv
  kwargs: {n_agents: 3, dims: 3, max_steps: 30, zone_radius: 1.3}
  num_envs: 4
  observation: {velocity: [0, 3], position: [3, 6], zone: [6, 9], target: [9, 12]}
  constants: {zone_radius: 1.3, target_radius: 0.4}
  action_map: force
  motion: {dt: 0.1, damping: 0.25, sensitivity: 3.0, mass: 1.0, max_speed: 1.0}
  outcomes: {function: keepout}
learner:
  batch_size: 64
  buffer_size: 4000
  warmup: 256
  update_every: 50
  hidden_sizes: [16, 16]
  noise: {decay_episodes: 40}
shield:
  categories:
    - {name: zone, metric: zone_clearance, threshold: {initial: -0.2, delta: 0.05, minimum: null}}
  backup: {policy: zone_escape}
  window: 10
schedule:
  - {mode: terminate, episodes: 40, band: {lower: 0.1, upper: 0.2}}
  - {mode: intervene, episodes: 40, band: {lower: 0.1, upper: 0.2}}
evaluation: {episodes: 20, every_windows: 3, periodic_episodes: 10}
logging: {checkpoint_every_windows: 2}
