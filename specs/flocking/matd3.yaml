# Plain MATD3 (Ackermann et al. 2019), the baseline of paper §III.C (Table I row 6):
# twin critics, target policy smoothing, policy delay 2; no shield, 100,000 episodes.
spec_version: 1
name: matd3
learner:
  algorithm: matd3
shield:
  kind: none
schedule:
  - mode: none
    episodes: 100000
