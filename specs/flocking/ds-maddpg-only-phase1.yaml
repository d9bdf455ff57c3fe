# Ablation "only phase 1" (paper §III.B; Table I row 4): the termination phase for all
# 100,000 episodes, with the phase-1 band (0.03, 0.06).
spec_version: 1
name: ds-maddpg-only-phase1
schedule:
  - mode: terminate
    episodes: 100000
    band: {lower: 0.03, upper: 0.06}
