# SAILR-MADDPG candidate for the fair-SAILR choice (reproduce/sailr-eta.yaml): eta 0.1,
# backup_until_episode_end true.
spec_version: 1
name: sailr-maddpg-eta0.1-backup-to-end
shield:
  kind: sailr
  sailr: {eta: 0.1, backup_until_episode_end: true}
schedule:
  - mode: intervene
    episodes: 100000
