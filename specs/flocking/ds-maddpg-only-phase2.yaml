# Ablation "only phase 2" (paper §III.B; Table I row 5): the intervention phase for all
# 100,000 episodes, with the phase-2 band (0.015, 0.03).
spec_version: 1
name: ds-maddpg-only-phase2
schedule:
  - mode: intervene
    episodes: 100000
    band: {lower: 0.015, upper: 0.03}
