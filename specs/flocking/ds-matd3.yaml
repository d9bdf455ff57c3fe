# DS-MATD3 (paper §III.C; Table I row 8): DS-MARL built on MATD3, with the same two phases
# and thresholds as DS-MADDPG (§III.A).
spec_version: 1
name: ds-matd3
learner:
  algorithm: matd3
