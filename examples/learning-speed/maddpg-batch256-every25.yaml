# Plain MADDPG with 4x the default's gradient steps at the same FLOPs per transition: batch 256
# every 25 transitions instead of 1024 every 100. The learning-speed study of the README (issue 5)
# trains it with
#   dsmarl train examples/learning-speed/maddpg-batch256-every25.yaml --episodes-scale 0.1 \
#     --seed N --threads 1 --out runs/speed/maddpg-b256-sN
# Not the default: on 2 cores it makes training 1.6x slower (see the README's Results).
spec_version: 1
name: maddpg-batch256-every25
shield:
  kind: none
schedule:
  - mode: none
    episodes: 100000
learner:
  batch_size: 256
  update_every: 25
