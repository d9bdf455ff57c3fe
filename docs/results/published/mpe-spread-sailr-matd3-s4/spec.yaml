spec_version: 2
name: mpe-spread-sailr-matd3
seed: 4
threads: null
plugins: [dsmarl.envs.mpe.spread]
env:
  kind: pettingzoo
  factory: mpe2.simple_spread_v4:parallel_env
  kwargs: {N: 3, local_ratio: 0.5, max_cycles: 25, continuous_actions: true}
  num_envs: 8
  observation:
    velocity: [0, 2]
    position: [2, 4]
    landmarks: [4, 10]
    others: [10, 14]
  constants: {agent_size: 0.15, success_radius: 0.1}
  action_map: mpe_continuous
  motion: {dt: 0.1, damping: 0.25, sensitivity: 5.0, mass: 1.0, max_speed: null}
  outcomes:
    function: mpe_spread
    events: {}
    success: null
    measures: mpe_spread
  kernel: mpe_spread
learner:
  algorithm: matd3
  actor_lr: 0.01
  critic_lr: 0.01
  gamma: 0.95
  tau: 0.01
  batch_size: 1024
  buffer_size: 1000000
  hidden_sizes: [64, 64]
  grad_clip: 0.5
  update_every: 100
  gradient_steps: 1
  warmup: 25600
  noise: {sigma_start: 0.3, sigma_end: 0.05, decay_episodes: 30000, decay_unit: episodes, decay_transitions: 1500000}
  twin_critics: true
  policy_delay: 2
  target_noise: 0.2
  target_noise_clip: 0.5
  actor_preactivation_penalty: 0.001
  device: null
shield:
  kind: sailr
  categories:
  - name: cross
    metric: mpe_agent_clearance
    event: cross
    threshold: {initial: 0.5, delta: 0.05, minimum: contact, maximum: null, on_grid: true}
  backup:
    policy: mpe_repulsive_field
    d_col: 0.9
    d_cross: 0.6
    gain: 1.0
    options: {}
  window: 250
  stop_target: continue
  termination_penalty: 0.0
  intervene_stores: applied
  proposal_penalty: null
  sailr: {eta: 0.1, cost_gamma: 0.95, cost_lr: 0.001, intervention_penalty: 10.0, backup_until_episode_end: false}
schedule:
- {mode: intervene, episodes: 60000, band: null}
evaluation: {episodes: 1000, every_windows: 40, periodic_episodes: 100, final_thresholds: last, conservative_windows: 10,
  periodic_unshielded: true}
logging: {checkpoint_every_minutes: 10.0, checkpoint_every_windows: null, tensorboard: false, keep_final_checkpoint: false}
