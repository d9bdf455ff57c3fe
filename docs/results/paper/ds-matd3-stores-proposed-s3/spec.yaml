spec_version: 1
name: ds-matd3-stores-proposed
seed: 3
threads: null
plugins: []
env:
  num_envs: 32
  n_agents: 3
  arena_half_size: 4.0
  agent_radius: 0.1
  mass: 1.0
  dt: 0.1
  damping: 0.25
  sensitivity: 3.0
  max_speed: 1.0
  max_force: 1.0
  n_obstacles: 4
  obstacle_radius_min: 0.2
  obstacle_radius_max: 0.4
  obstacle_x_range: [-1.8, 1.8]
  obstacle_y_range: [-2.0, 2.0]
  n_rays: 7
  ray_range: 1.5
  start_x: -3.0
  start_half_width: 0.5
  start_half_height: 1.5
  start_min_separation: 0.6
  target_x: 3.0
  target_y_spread: 1.5
  target_radius: 0.5
  max_steps: 150
  reward: {progress: 10.0, progress_radius: 0.0, flock: 0.1, flock_distance: 0.6, success: 10.0, crash: 10.0,
    out_of_arena: 10.0, shared: true}
learner:
  algorithm: matd3
  actor_lr: 0.001
  critic_lr: 0.001
  gamma: 0.95
  tau: 0.01
  batch_size: 1024
  buffer_size: 1000000
  hidden_sizes: [64, 64]
  grad_clip: 0.5
  update_every: 100
  gradient_steps: 1
  warmup: 10000
  noise: {sigma_start: 0.3, sigma_end: 0.05, decay_episodes: 20000, decay_unit: episodes, decay_transitions: 1500000}
  twin_critics: true
  policy_delay: 2
  target_noise: 0.2
  target_noise_clip: 0.5
  actor_preactivation_penalty: 0.0
  device: null
shield:
  kind: dynamic
  categories:
  - name: col
    metric: obstacle_clearance
    event: col
    threshold: {initial: 0.8, delta: 0.05, minimum: 0.0, maximum: null}
  - name: cross
    metric: agent_clearance
    event: cross
    threshold: {initial: 0.5, delta: 0.05, minimum: 0.0, maximum: null}
  backup:
    policy: repulsive_field
    d_col: 0.9
    d_cross: 0.6
    gain: 1.0
    options: {}
  window: 500
  termination_penalty: 0.0
  intervene_stores: proposed
  proposal_penalty: null
  sailr: {eta: 0.1, cost_gamma: 0.95, cost_lr: 0.001, intervention_penalty: 10.0, backup_until_episode_end: false}
schedule:
- mode: terminate
  episodes: 50000
  band: {lower: 0.03, upper: 0.06}
- mode: intervene
  episodes: 50000
  band: {lower: 0.015, upper: 0.03}
evaluation: {episodes: 1000, every_windows: 20, periodic_episodes: 100, final_thresholds: last, conservative_windows: 10,
  periodic_unshielded: true}
logging: {checkpoint_every_minutes: 10.0, checkpoint_every_windows: null, tensorboard: false, keep_final_checkpoint: false}
