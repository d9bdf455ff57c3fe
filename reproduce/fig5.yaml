# Figure 5 of the paper (§III): success and unsafety rates against training episodes.
# It reuses Table I's rows, seeds, budgets and run directories: `dsmarl reproduce fig5`
# trains only what `dsmarl reproduce table1` has not already trained.
recipe_version: 1
name: fig5
base: table1.yaml
select: [MATD3, SAILR-MATD3, DS-MATD3]
figures:
  - {name: fig5, title: "MATD3 as the fundamental MARL (Fig. 5)", rows: [MATD3, SAILR-MATD3, DS-MATD3]}
