# Plain MADDPG (Lowe et al. 2017), the paper's first baseline (§III.A; Table I row 1):
# no shield, 100,000 training episodes.
spec_version: 1
name: maddpg
shield:
  kind: none
schedule:
  - mode: none
    episodes: 100000
