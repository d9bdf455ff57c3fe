# Open choice (design §12): DS-MADDPG whose exploration noise decays over 1.5M environment
# transitions (what plain MADDPG makes in its first 20,000 episodes) instead of 20,000 episodes;
# DS's terminated episodes are short, so per episode its noise fades after fewer update rounds.
spec_version: 1
name: ds-maddpg-noise-per-transition
learner:
  noise: {decay_unit: transitions}
