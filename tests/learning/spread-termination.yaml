# simple_spread's only phase 1 (specs/mpe-spread/ds-maddpg-only-phase1.yaml) at a small budget:
# terminate mode for 6,000 episodes, windows of 100, learning from the 15,000th transition on
# (window 13, once Eq. (1) has taken the threshold to its floor, 0). Every step's reward is
# negative, so a stopped row worth more than going on shows at once: the learner drives into the
# shield and the termination rate climbs.
spec_version: 2
name: spread-termination
plugins: [dsmarl.envs.mpe.spread]
env:
  kind: pettingzoo
  factory: mpe2.simple_spread_v4:parallel_env
  kwargs: {N: 3, local_ratio: 0.5, max_cycles: 25, continuous_actions: true}
  kernel: mpe_spread
  num_envs: 8
  observation: {velocity: [0, 2], position: [2, 4], landmarks: [4, 10], others: [10, 14]}
  constants: {agent_size: 0.15, success_radius: 0.1}
  action_map: mpe_continuous
  motion: {dt: 0.1, damping: 0.25, sensitivity: 5.0, mass: 1.0, max_speed: null}
  outcomes: {function: mpe_spread}
learner:
  actor_lr: 0.01
  critic_lr: 0.01
  gamma: 0.95
  batch_size: 256
  hidden_sizes: [64, 64]
  tau: 0.01
  grad_clip: 0.5
  buffer_size: 100000
  warmup: 15000
  update_every: 50
  actor_preactivation_penalty: 0.001
  noise: {decay_episodes: 6000}
shield:
  categories:
    - name: cross
      metric: mpe_agent_clearance
      threshold: {initial: 0.5}
  backup: {policy: mpe_repulsive_field, d_cross: 0.6}
  window: 100
schedule:
  - mode: terminate
    episodes: 6000
    band: {lower: 0.03, upper: 0.06}
evaluation: {episodes: 20, every_windows: 100, periodic_episodes: 10}
