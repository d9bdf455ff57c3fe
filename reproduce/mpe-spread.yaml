# The claims of §III.A on a second, public task: MPE's simple_spread (N = 3, continuous
# actions; design §15), with the flocking task's methods and their Table I settings.
# `dsmarl reproduce mpe-spread --budget smoke|learning`
recipe_version: 1
name: mpe-spread
description: DS-MADDPG against MADDPG and SAILR-MADDPG on MPE's simple_spread (paper §III.A's claims on another task).
seeds: [0, 1, 2]
budgets:
  smoke:
    episodes_scale: 0.01
    evaluation_episodes: 100
    periodic_episodes: 10
    warmup: 1000
    description: 1% of the learning budget (200 episodes per run, window N = 1); 1.1 min for all 12 runs with --jobs 2 on 2 cores; it exercises everything and learns nothing.
  learning:
    episodes_scale: 1.0
    keep_final_checkpoint: false
    seeds: [0, 1, 2, 3, 4]
    description: The specs' 20,000 episodes per run (terminate 10,000 then intervene 10,000 for DS-MADDPG); 1.5 h for all 20 runs with --jobs 2 on 2 cores (per run, MADDPG 10-13 min, SAILR-MADDPG 8-12, DS-MADDPG 4-5, DS-MADDPG termination penalty 25 7-8).
rows:
  - label: MADDPG
    spec: ../specs/mpe-spread/maddpg.yaml
  - label: SAILR-MADDPG
    spec: ../specs/mpe-spread/sailr-maddpg.yaml
  - label: DS-MADDPG
    spec: ../specs/mpe-spread/ds-maddpg.yaml
  # Beyond §III.A, no claims: the same with terminations that cost about an episode's return,
  # since with penalty 0 the terminate phase pays the learner to be terminated (design §15)
  - label: DS-MADDPG termination penalty 25
    spec: ../specs/mpe-spread/ds-maddpg-termination-penalty.yaml
execution_shield_rows:
  - {label: MADDPG + execution shield, policy: MADDPG, shield: DS-MADDPG}
claims:
  # §III.A, read on simple_spread: "success rate of DS-MADDPG is higher than MADDPG and
  # SAILR-MADDPG" (a verdict other than "fails" says it is at least not below)
  - {text: "DS-MADDPG final success > MADDPG (§III.A)", left: {row: DS-MADDPG, column: final_success}, op: ">", right: {row: MADDPG, column: final_success}}
  - {text: "DS-MADDPG final success > SAILR-MADDPG (§III.A)", left: {row: DS-MADDPG, column: final_success}, op: ">", right: {row: SAILR-MADDPG, column: final_success}}
  # §III.A: "unsafety rate of DS-MADDPG is lower than baseline algorithms"
  - {text: "DS-MADDPG final unsafety < MADDPG (§III.A)", left: {row: DS-MADDPG, column: final_unsafety}, op: "<", right: {row: MADDPG, column: final_unsafety}}
  - {text: "DS-MADDPG final unsafety < SAILR-MADDPG (§III.A)", left: {row: DS-MADDPG, column: final_unsafety}, op: "<", right: {row: SAILR-MADDPG, column: final_unsafety}}
  # §III.A: "total unsafety rate of DS-MADDPG is largely reduced in contrast to MADDPG and SAILR-MADDPG"
  - {text: "DS-MADDPG total unsafety < MADDPG (§III.A)", left: {row: DS-MADDPG, column: total_unsafety}, op: "<", right: {row: MADDPG, column: total_unsafety}}
  - {text: "DS-MADDPG total unsafety < SAILR-MADDPG (§III.A)", left: {row: DS-MADDPG, column: total_unsafety}, op: "<", right: {row: SAILR-MADDPG, column: total_unsafety}}
figures:
  - {name: mpe-spread, title: "MPE simple_spread (§III.A's methods)", rows: [MADDPG, SAILR-MADDPG, DS-MADDPG, "DS-MADDPG termination penalty 25"]}
