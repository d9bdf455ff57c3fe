# tiny-mpe-ds.yaml at spec_version 2, terminate mode throughout: every window after a resume has
# shield terminations, whose rows read the run's lowest reward so far (a checkpointed state).
# DS-MADDPG on MPE's simple_spread, small enough for a test: seconds, both phases, Eq. (1)
# moving the threshold, checkpoints mid-run.
spec_version: 2
name: tiny-mpe-ds-v2
plugins: [dsmarl.envs.mpe.spread]
env:
  kind: pettingzoo
  factory: mpe2.simple_spread_v4:parallel_env
  kwargs: {N: 3, local_ratio: 0.5, max_cycles: 25, continuous_actions: true}
  num_envs: 4
  observation: {velocity: [0, 2], position: [2, 4], landmarks: [4, 10], others: [10, 14]}
  constants: {agent_size: 0.15, success_radius: 0.1}
  action_map: mpe_continuous
  motion: {dt: 0.1, damping: 0.25, sensitivity: 5.0, mass: 1.0, max_speed: null}
  outcomes: {function: mpe_spread}
learner:
  batch_size: 64
  buffer_size: 4000
  warmup: 256
  update_every: 50
  hidden_sizes: [16, 16]
  noise: {decay_episodes: 40}
shield:
  categories:
    - name: cross
      metric: mpe_agent_clearance
      threshold: {initial: 0.5}
  backup: {policy: mpe_repulsive_field, d_cross: 0.6}
  window: 10
schedule:
  - {mode: terminate, episodes: 80, band: {lower: 0.03, upper: 0.06}}
evaluation: {episodes: 20, every_windows: 3, periodic_episodes: 10}
logging: {checkpoint_every_windows: 2}
