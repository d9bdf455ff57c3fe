# Open choice (design §12): DS-MADDPG whose intervention phase stores each overridden agent's
# own proposal, absorbing, with the crash penalty (instead of the backup's applied action).
spec_version: 1
name: ds-maddpg-stores-proposed
shield: {intervene_stores: proposed}
