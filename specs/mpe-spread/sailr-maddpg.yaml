# SAILR-MADDPG on MPE's simple_spread (N = 3, continuous actions; design §15): SAILR's cost-advantage
# rule with the repulsive backup in MPE's action encoding, at eta 0.1, the value the
# fair-SAILR rule of reproduce/mpe-spread-sailr-eta.yaml chose for this learner on this task
# (seeds 100 and 101, a quarter of the budget; design §7).
# 60,000 episodes of 25 steps, openai/maddpg's budget for cooperative navigation
# (reproduce/mpe-spread.yaml).
spec_version: 2
name: mpe-spread-sailr-maddpg
plugins: [dsmarl.envs.mpe.spread]
env:
  kind: pettingzoo
  factory: mpe2.simple_spread_v4:parallel_env
  kwargs: {N: 3, local_ratio: 0.5, max_cycles: 25, continuous_actions: true}
  # the copies step in one numba kernel, mpe2's simple_spread_v4 step for step (design §15);
  # without this line they are mpe2's own environments, with the same numbers, about 40 times
  # slower per step
  kernel: mpe_spread
  num_envs: 8
  # agent i observes [v_i, p_i, l_k - p_i (3 landmarks), p_j - p_i (2 others), communication]
  observation: {velocity: [0, 2], position: [2, 4], landmarks: [4, 10], others: [10, 14]}
  # MPE's agent size; success: each landmark within its own agent's disc (0.15 - 0.05, MPE's
  # capture radius), design §15
  constants: {agent_size: 0.15, success_radius: 0.1}
  action_map: mpe_continuous
  motion: {dt: 0.1, damping: 0.25, sensitivity: 5.0, mass: 1.0, max_speed: null}
  # events and success, and MPE's own measures (collisions, nearest distance per landmark,
  # occupied landmarks) in the final evaluation
  outcomes: {function: mpe_spread, measures: mpe_spread}
# openai/maddpg's cooperative-navigation settings (experiments/train.py's defaults and
# maddpg/trainer/maddpg.py): Adam 1e-2, gamma 0.95, batch 1024, two hidden layers of 64, Polyak
# tau 0.01, gradient-norm clip 0.5, a replay of 1e6, learning from 1024 x 25 transitions on,
# one update every 100 transitions, the actor's pre-activation penalty 1e-3. Its exploration is
# its policy's own sampling, which a deterministic actor has not: dsmarl's Gaussian noise
# (0.3 decaying to 0.05) over the first half of the episodes instead.
learner:
  actor_lr: 0.01
  critic_lr: 0.01
  gamma: 0.95
  batch_size: 1024
  hidden_sizes: [64, 64]
  tau: 0.01
  grad_clip: 0.5
  buffer_size: 1000000
  warmup: 25600
  update_every: 100
  actor_preactivation_penalty: 0.001
  noise: {decay_episodes: 30000}
shield:
  kind: sailr
  sailr: {eta: 0.1}
  categories:
    - name: cross
      metric: mpe_agent_clearance
      threshold: {initial: 0.5}
  backup: {policy: mpe_repulsive_field, d_cross: 0.6}
  window: 250
schedule:
  - mode: intervene
    episodes: 60000
# the greedy policy every 40 windows (10,000 episodes), 100 episodes each
evaluation: {every_windows: 40}
