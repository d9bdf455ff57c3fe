# DS-MADDPG on MPE's simple_spread with shield terminations that cost 25 (design §15): as
# ds-maddpg.yaml otherwise. With the default penalty 0, a termination ends an episode whose every
# step costs reward (MPE's rewards are negative distances), so the terminate phase pays the
# learner to get terminated; 25 is about the return of a whole episode under random actions
# (-25.5 in plain MADDPG's first window), so a termination is no better than playing on.
# reproduce/mpe-spread.yaml trains it as a row beside the three of §III.A, without claims.
spec_version: 1
name: mpe-spread-ds-maddpg-termination-penalty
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
  termination_penalty: 25.0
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
