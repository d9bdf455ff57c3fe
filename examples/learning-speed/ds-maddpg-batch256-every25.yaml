# DS-MADDPG (the defaults) with the learner of maddpg-batch256-every25.yaml: 4x the gradient
# steps, the same FLOPs per transition. See that file for the command.
spec_version: 1
name: ds-maddpg-batch256-every25
learner:
  batch_size: 256
  update_every: 25
