# SAILR-MATD3 (paper §III.C; Table I row 7): SAILR's intervention on MATD3, 100,000 episodes.
spec_version: 1
name: sailr-matd3
learner:
  algorithm: matd3
shield:
  kind: sailr
schedule:
  - mode: intervene
    episodes: 100000
