# SAILR-MADDPG candidate for the fair-SAILR choice (reproduce/sailr-eta.yaml): eta 0.03,
# backup_until_episode_end false.
spec_version: 1
name: sailr-maddpg-eta0.03
shield:
  kind: sailr
  sailr: {eta: 0.03, backup_until_episode_end: false}
schedule:
  - mode: intervene
    episodes: 100000
