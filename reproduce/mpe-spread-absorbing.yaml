# reproduce/mpe-spread.yaml under spec_version 1's reading of a stopped learner (design §5,
# what each method stores): a shield termination, an absorbed proposal and a SAILR intervention
# end absorbing with reward -c, thresholds step in floating point from a floor of 0. The same
# claims, judged on these rows as a family of their own, so that each claim's verdict can be
# read under each reading; MADDPG, MATD3 and only phase 2 stop nothing and are the same runs.
#
# `dsmarl reproduce mpe-spread-absorbing --budget published --jobs 2 --threads 1 --out docs/results`
recipe_version: 1
name: mpe-spread-absorbing
description: reproduce/mpe-spread.yaml's rows and claims under spec_version 1's reading of a stopped learner (absorbing at 0).
seeds: [0, 1, 2, 3, 4]
budgets:
  smoke:
    episodes_scale: 0.01
    evaluation_episodes: 100
    periodic_episodes: 10
    warmup: 1000
    seeds: [0, 1]
    description: 1% of the published budget (600 episodes per run, window N = 2); it exercises everything and learns nothing.
  published:
    episodes_scale: 1.0
    keep_final_checkpoint: false
    description: openai/maddpg's 60,000 episodes of 25 steps per run (DS terminate 30,000 then intervene 30,000).
rows:
  - label: MADDPG
    spec: ../specs/mpe-spread/maddpg.yaml
  - label: SAILR-MADDPG
    spec: ../specs/mpe-spread/absorbing/sailr-maddpg.yaml
  - label: DS-MADDPG
    spec: ../specs/mpe-spread/absorbing/ds-maddpg.yaml
  - label: only phase 1
    spec: ../specs/mpe-spread/absorbing/ds-maddpg-only-phase1.yaml
  - label: only phase 2
    spec: ../specs/mpe-spread/ds-maddpg-only-phase2.yaml
  - label: MATD3
    spec: ../specs/mpe-spread/matd3.yaml
  - label: SAILR-MATD3
    spec: ../specs/mpe-spread/absorbing/sailr-matd3.yaml
  - label: DS-MATD3
    spec: ../specs/mpe-spread/absorbing/ds-matd3.yaml
  # Beyond Table I, without claims: an overridden agent's learner stores its proposal (design §5)
  - label: DS-MADDPG stores proposed
    spec: ../specs/mpe-spread/absorbing/ds-maddpg-stores-proposed.yaml
  - label: DS-MATD3 stores proposed
    spec: ../specs/mpe-spread/absorbing/ds-matd3-stores-proposed.yaml
execution_shield_rows:
  - {label: MADDPG + execution shield (absorbing at 0), policy: MADDPG, shield: DS-MADDPG}
  - {label: MATD3 + execution shield (absorbing at 0), policy: MATD3, shield: DS-MATD3}
measures: [occupied_landmarks, landmark_distance, collisions, mean_return]
claims:
  # §III.A: "success rate of DS-MADDPG is higher than MADDPG and SAILR-MADDPG"
  - {text: "DS-MADDPG occupied landmarks > MADDPG (§III.A)", left: {row: DS-MADDPG, column: occupied_landmarks}, op: ">", right: {row: MADDPG, column: occupied_landmarks}}
  - {text: "DS-MADDPG occupied landmarks > SAILR-MADDPG (§III.A)", left: {row: DS-MADDPG, column: occupied_landmarks}, op: ">", right: {row: SAILR-MADDPG, column: occupied_landmarks}}
  # §III.A: "unsafety rate of DS-MADDPG is lower than baseline algorithms"
  - {text: "DS-MADDPG final unsafety < MADDPG (§III.A)", left: {row: DS-MADDPG, column: final_unsafety}, op: "<", right: {row: MADDPG, column: final_unsafety}}
  - {text: "DS-MADDPG final unsafety < SAILR-MADDPG (§III.A)", left: {row: DS-MADDPG, column: final_unsafety}, op: "<", right: {row: SAILR-MADDPG, column: final_unsafety}}
  # §III.A: "total unsafety rate of DS-MADDPG is largely reduced in contrast to MADDPG and SAILR-MADDPG"
  - {text: "DS-MADDPG total unsafety < MADDPG (§III.A)", left: {row: DS-MADDPG, column: total_unsafety}, op: "<", right: {row: MADDPG, column: total_unsafety}}
  - {text: "DS-MADDPG total unsafety < SAILR-MADDPG (§III.A)", left: {row: DS-MADDPG, column: total_unsafety}, op: "<", right: {row: SAILR-MADDPG, column: total_unsafety}}
  # §III.B: "the ablation with only the intervention phase is largely inferior to DS-MADDPG"
  - {text: "only phase 2 occupied landmarks far below DS-MADDPG (by > 0.9, §III.B)", left: {row: only phase 2, column: occupied_landmarks}, op: "<", right: {row: DS-MADDPG, column: occupied_landmarks}, margin: 0.9}
  # §III.B: "DS-MARL is better than the ablation with only the termination phase"
  - {text: "DS-MADDPG occupied landmarks > only phase 1 (§III.B)", left: {row: DS-MADDPG, column: occupied_landmarks}, op: ">", right: {row: only phase 1, column: occupied_landmarks}}
  - {text: "DS-MADDPG final unsafety < only phase 1 (§III.B)", left: {row: DS-MADDPG, column: final_unsafety}, op: "<", right: {row: only phase 1, column: final_unsafety}}
  # §III.C: "DS-MATD3 also increases success rate and decreases unsafety rate ... maintains a
  # low unsafety rate during training in comparison with baseline algorithms"
  - {text: "DS-MATD3 occupied landmarks > MATD3 (§III.C)", left: {row: DS-MATD3, column: occupied_landmarks}, op: ">", right: {row: MATD3, column: occupied_landmarks}}
  - {text: "DS-MATD3 occupied landmarks > SAILR-MATD3 (§III.C)", left: {row: DS-MATD3, column: occupied_landmarks}, op: ">", right: {row: SAILR-MATD3, column: occupied_landmarks}}
  - {text: "DS-MATD3 final unsafety < MATD3 (§III.C)", left: {row: DS-MATD3, column: final_unsafety}, op: "<", right: {row: MATD3, column: final_unsafety}}
  - {text: "DS-MATD3 final unsafety < SAILR-MATD3 (§III.C)", left: {row: DS-MATD3, column: final_unsafety}, op: "<", right: {row: SAILR-MATD3, column: final_unsafety}}
  - {text: "DS-MATD3 total unsafety < MATD3 (§III.C)", left: {row: DS-MATD3, column: total_unsafety}, op: "<", right: {row: MATD3, column: total_unsafety}}
  - {text: "DS-MATD3 total unsafety < SAILR-MATD3 (§III.C)", left: {row: DS-MATD3, column: total_unsafety}, op: "<", right: {row: SAILR-MATD3, column: total_unsafety}}
figures:
  - {name: mpe-spread-main, title: "MPE simple_spread (§III.A's methods)", rows: [MADDPG, SAILR-MADDPG, DS-MADDPG, DS-MADDPG stores proposed]}
  - {name: mpe-spread-ablations, title: "MPE simple_spread: ablations (§III.B)", rows: [DS-MADDPG, only phase 1, only phase 2]}
  - {name: mpe-spread-matd3, title: "MPE simple_spread on MATD3 (§III.C)", rows: [MATD3, SAILR-MATD3, DS-MATD3, DS-MATD3 stores proposed]}
