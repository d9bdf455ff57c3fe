# A fair SAILR on simple_spread (design §7, §12): SAILR's eta chosen per learner by a rule written
# down before any of these runs, on seeds that no reported row uses (100, 101), at a quarter of
# the published budget (15,000 episodes), under spec_version 2 (stopped rows continue):
#
#   for each learner (MADDPG, MATD3), among eta 0.01, 0.03 and 0.1 (control back to the learner
#   at the next step), the highest mean final occupied landmarks (simple_spread's success
#   measure in reproduce/mpe-spread.yaml) among those whose mean total (training) unsafety is
#   below the plain learner's on the same seeds; ties go to the lower total unsafety; if no
#   candidate is below the plain learner, the lowest total unsafety.
#
# The chosen eta is written into specs/mpe-spread/sailr-maddpg.yaml and sailr-matd3.yaml, whose
# runs at the published budget are reproduce/mpe-spread.yaml's SAILR rows.
# Result (docs/results/eta-rule/mpe-spread-sailr-eta/report.md): every candidate is below the
# plain learner's total unsafety (MADDPG 0.409, MATD3 0.404, means over the two seeds); eta 0.1
# covers the most landmarks for both (MADDPG 0.104 against 0.051 at eta 0.03 and 0.038 at 0.01;
# MATD3 0.094 against 0.054 and 0.022), so both SAILR rows use eta 0.1.
# `dsmarl reproduce mpe-spread-sailr-eta --budget eta-rule --jobs 2 --threads 1 --out docs/results`
recipe_version: 1
name: mpe-spread-sailr-eta
description: SAILR's eta on simple_spread, per learner, chosen by a rule fixed in advance (seeds 100 and 101, a quarter of the published budget).
seeds: [100, 101]
budgets:
  smoke:
    episodes_scale: 0.01
    evaluation_episodes: 100
    periodic_episodes: 10
    warmup: 1000
    description: 1% of the published budget, to check the recipe runs.
  eta-rule:
    episodes_scale: 0.25
    keep_final_checkpoint: false
    description: A quarter of the published budget (15,000 episodes per run), the rule's.
rows:
  - {label: MADDPG, spec: ../specs/mpe-spread/maddpg.yaml}
  - {label: "SAILR-MADDPG eta 0.01", spec: ../specs/mpe-spread/sailr-eta/sailr-maddpg-eta0.01.yaml}
  - {label: "SAILR-MADDPG eta 0.03", spec: ../specs/mpe-spread/sailr-eta/sailr-maddpg-eta0.03.yaml}
  - {label: "SAILR-MADDPG eta 0.1", spec: ../specs/mpe-spread/sailr-eta/sailr-maddpg-eta0.1.yaml}
  - {label: MATD3, spec: ../specs/mpe-spread/matd3.yaml}
  - {label: "SAILR-MATD3 eta 0.01", spec: ../specs/mpe-spread/sailr-eta/sailr-matd3-eta0.01.yaml}
  - {label: "SAILR-MATD3 eta 0.03", spec: ../specs/mpe-spread/sailr-eta/sailr-matd3-eta0.03.yaml}
  - {label: "SAILR-MATD3 eta 0.1", spec: ../specs/mpe-spread/sailr-eta/sailr-matd3-eta0.1.yaml}
measures: [occupied_landmarks, collisions, mean_return]
claims: []
figures:
  - {name: mpe-spread-sailr-eta-maddpg, title: "SAILR-MADDPG's eta on simple_spread (seeds 100, 101)", rows: [MADDPG, "SAILR-MADDPG eta 0.01", "SAILR-MADDPG eta 0.03", "SAILR-MADDPG eta 0.1"]}
  - {name: mpe-spread-sailr-eta-matd3, title: "SAILR-MATD3's eta on simple_spread (seeds 100, 101)", rows: [MATD3, "SAILR-MATD3 eta 0.01", "SAILR-MATD3 eta 0.03", "SAILR-MATD3 eta 0.1"]}
