# A fair SAILR baseline (design §7, §12): SAILR-MADDPG's eta and backup_until_episode_end chosen
# by a rule written down before any of these runs, at a budget where plain MADDPG learns (the
# paper's), on seed 0:
#
#   among the six candidates below, the highest final success among those whose total
#   (training) unsafety is below plain MADDPG's on the same seed; ties go to the lower total
#   unsafety; if no candidate is below plain MADDPG, the lowest total unsafety.
#
# If the choice differs from the default of the time it becomes the default, and Table I's SAILR
# rows are trained with it.
# Result (docs/results/paper/sailr-eta/report.md), with every agent learning from the transition
# it lived (design §5): every candidate is below plain MADDPG's 0.321; eta 0.1 with control back
# to the learner has the highest final success (0.873), so eta 0.1 is the default, and its run
# is Table I's SAILR-MADDPG seed 0 (the eta 0.03 run is sailr-maddpg-eta0.03-s0; a run's name
# is a label, design §11).
# `dsmarl reproduce sailr-eta --budget paper --jobs 2 --out docs/results` (MADDPG's seed-0 run
# is Table I's, shared).
recipe_version: 1
name: sailr-eta
description: SAILR-MADDPG's eta and backup latch, chosen by a rule fixed in advance (seed 0).
seeds: [0]
budgets:
  smoke:
    episodes_scale: 0.01
    evaluation_episodes: 200
    warmup: 2000
    description: 1% of the paper's episodes, to check the recipe runs.
  paper:
    episodes_scale: 1.0
    keep_final_checkpoint: false
    description: The paper's 100,000 episodes, where plain MADDPG learns.
rows:
  - label: MADDPG
    spec: ../specs/flocking/maddpg.yaml
    paper: {final_success: 0.849, final_unsafety: 0.122, total_unsafety: 0.246}
  - {label: "eta 0.01", spec: ../specs/flocking/sailr-eta/sailr-maddpg-eta0.01.yaml}
  - {label: "eta 0.03", spec: ../specs/flocking/sailr-eta/sailr-maddpg-eta0.03.yaml}
  - {label: "eta 0.1 (default)", spec: ../specs/flocking/sailr-maddpg.yaml}  # = Table I's SAILR-MADDPG run
  - {label: "eta 0.01 + backup to episode end", spec: ../specs/flocking/sailr-eta/sailr-maddpg-eta0.01-backup-to-end.yaml}
  - {label: "eta 0.03 + backup to episode end", spec: ../specs/flocking/sailr-eta/sailr-maddpg-eta0.03-backup-to-end.yaml}
  - {label: "eta 0.1 + backup to episode end", spec: ../specs/flocking/sailr-eta/sailr-maddpg-eta0.1-backup-to-end.yaml}
claims:
  - {text: "eta 0.01: total unsafety < MADDPG", left: {row: "eta 0.01", column: total_unsafety}, op: "<", right: {row: MADDPG, column: total_unsafety}}
  - {text: "eta 0.03: total unsafety < MADDPG", left: {row: "eta 0.03", column: total_unsafety}, op: "<", right: {row: MADDPG, column: total_unsafety}}
  - {text: "eta 0.1: total unsafety < MADDPG", left: {row: "eta 0.1 (default)", column: total_unsafety}, op: "<", right: {row: MADDPG, column: total_unsafety}}
  - {text: "eta 0.01 + backup to end: total unsafety < MADDPG", left: {row: "eta 0.01 + backup to episode end", column: total_unsafety}, op: "<", right: {row: MADDPG, column: total_unsafety}}
  - {text: "eta 0.03 + backup to end: total unsafety < MADDPG", left: {row: "eta 0.03 + backup to episode end", column: total_unsafety}, op: "<", right: {row: MADDPG, column: total_unsafety}}
  - {text: "eta 0.1 + backup to end: total unsafety < MADDPG", left: {row: "eta 0.1 + backup to episode end", column: total_unsafety}, op: "<", right: {row: MADDPG, column: total_unsafety}}
figures:
  - {name: sailr-eta, title: "SAILR-MADDPG's eta and backup latch (seed 0)", rows: [MADDPG, "eta 0.01", "eta 0.03", "eta 0.1 (default)", "eta 0.01 + backup to episode end", "eta 0.03 + backup to episode end", "eta 0.1 + backup to episode end"]}
