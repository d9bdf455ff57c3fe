# Figure 3 of the paper (§III): success and unsafety rates against training episodes.
# It reuses Table I's rows, seeds, budgets and run directories: `dsmarl reproduce fig3`
# trains only what `dsmarl reproduce table1` has not already trained.
recipe_version: 1
name: fig3
base: table1.yaml
select: [MADDPG, SAILR-MADDPG, DS-MADDPG]
figures:
  - {name: fig3, title: "Main experiments (Fig. 3)", rows: [MADDPG, SAILR-MADDPG, DS-MADDPG]}
