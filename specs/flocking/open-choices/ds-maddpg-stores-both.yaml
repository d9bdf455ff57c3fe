# Open choice (design §12): DS-MADDPG whose intervention phase stores what happened and, for
# each environment with an override, the proposal as a penalised absorbing transition too
# (the classic shielding of Alshiekh et al. 2018).
spec_version: 1
name: ds-maddpg-stores-both
shield: {intervene_stores: both}
