# Open choice (design §12) on the phase it acts on: the termination-only ablation with the
# crash penalty on every shield termination.
spec_version: 1
name: ds-maddpg-only-phase1-termination-penalty
shield: {termination_penalty: 10.0}
schedule:
  - {mode: terminate, episodes: 100000, band: {lower: 0.03, upper: 0.06}}
