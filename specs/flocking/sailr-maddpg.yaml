# SAILR-MADDPG (paper §III.A, ref. [14]; Table I row 2): SAILR's advantage-based intervention
# with the same backup policy as DS-MARL, 100,000 training episodes (design §7).
spec_version: 1
name: sailr-maddpg
shield:
  kind: sailr
schedule:
  - mode: intervene
    episodes: 100000
