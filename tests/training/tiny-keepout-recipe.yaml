# The keep-out task through `dsmarl reproduce`: one row, one seed, a budget of seconds.
recipe_version: 1
name: tiny-keepout
seeds: [0]
budgets:
  test: {episodes_scale: 1.0, evaluation_episodes: 20, keep_final_checkpoint: false}
rows:
  - label: DS-MADDPG keep-out
    spec: tiny-keepout.yaml
figures:
  - {name: keepout, title: "Keep-out", rows: [DS-MADDPG keep-out]}
