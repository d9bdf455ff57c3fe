# DS-MADDPG (paper §II.B, §III.A; Table I row 3). The defaults *are* this experiment:
# th_col 0.8, th_cross 0.5, delta 0.05, N 500, termination 50,000 episodes with band
# (0.03, 0.06), then intervention 50,000 episodes with band (0.015, 0.03).
# `dsmarl spec show specs/flocking/ds-maddpg.yaml` prints every value.
spec_version: 1
name: ds-maddpg
