# DS-MADDPG on MPE's simple_spread (N = 3, continuous actions; design §15): the category
# cross (I_cross under MPE's integrator, over surface distances) starting above the largest
# I_cross measured before a contact under random actions (0.43), the repulsive backup in
# MPE's action encoding, terminate then intervene.
# Its schedule: 20,000 episodes of 25 steps, window N = 100, the noise decaying over the first
# half (reproduce/mpe-spread.yaml's learning budget; design §15); `dsmarl train` trains it on
# 8 copies of simple_spread.
spec_version: 1
name: mpe-spread-ds-maddpg
plugins: [dsmarl.envs.mpe.spread]
env:
  kind: pettingzoo
  factory: mpe2.simple_spread_v4:parallel_env
  kwargs: {N: 3, local_ratio: 0.5, max_cycles: 25, continuous_actions: true}
  num_envs: 8
  # agent i observes [v_i, p_i, l_k - p_i (3 landmarks), p_j - p_i (2 others), communication]
  observation: {velocity: [0, 2], position: [2, 4], landmarks: [4, 10], others: [10, 14]}
  # MPE's agent size; success: each landmark within its own agent's disc (0.15 - 0.05, MPE's
  # capture radius), design §15
  constants: {agent_size: 0.15, success_radius: 0.1}
  action_map: mpe_continuous
  motion: {dt: 0.1, damping: 0.25, sensitivity: 5.0, mass: 1.0, max_speed: null}
  outcomes: {function: mpe_spread}
learner:
  noise: {decay_episodes: 10000}
shield:
  categories:
    - name: cross
      metric: mpe_agent_clearance
      threshold: {initial: 0.5}
  backup: {policy: mpe_repulsive_field, d_cross: 0.6}
  window: 100
schedule:
  - mode: terminate
    episodes: 10000
    band: {lower: 0.03, upper: 0.06}
  - mode: intervene
    episodes: 10000
    # above the ~4% of episodes with a contact no shield prevents (chain reactions from starts
    # in contact, design §15), so that Eq. (1) can settle
    band: {lower: 0.04, upper: 0.08}
