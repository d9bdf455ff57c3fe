# Figure 4 of the paper (§III): success and unsafety rates against training episodes.
# It reuses Table I's rows, seeds, budgets and run directories: `dsmarl reproduce fig4`
# trains only what `dsmarl reproduce table1` has not already trained.
recipe_version: 1
name: fig4
base: table1.yaml
select: [DS-MADDPG, only phase 1, only phase 2]
figures:
  - {name: fig4, title: "Ablations (Fig. 4)", rows: [DS-MADDPG, only phase 1, only phase 2]}
