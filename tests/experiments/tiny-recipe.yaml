# Two rows, two seeds, a budget of seconds: the machinery of `dsmarl reproduce` under test.
recipe_version: 1
name: tiny
seeds: [0, 1]
budgets:
  test: {episodes_scale: 1.0, evaluation_episodes: 20, keep_final_checkpoint: false}
rows:
  - label: MADDPG
    spec: tiny-maddpg.yaml
    paper: {final_success: 0.849, final_unsafety: 0.122, total_unsafety: 0.246}
  - label: DS-MADDPG
    spec: ../training/tiny-ds.yaml
    paper: {final_success: 0.935, final_unsafety: 0.043, total_unsafety: 0.064}
execution_shield_rows:
  - {label: MADDPG + execution shield, policy: MADDPG, shield: DS-MADDPG}
claims:
  - {text: "DS-MADDPG total unsafety < MADDPG", left: {row: DS-MADDPG, column: total_unsafety}, op: "<", right: {row: MADDPG, column: total_unsafety}}
figures:
  - {name: figtiny, title: "Tiny", rows: [MADDPG, DS-MADDPG]}
