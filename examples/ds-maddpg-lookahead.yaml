# DS-MADDPG with a third, user-defined category: obstacles judged three steps ahead.
# `dsmarl spec validate examples/ds-maddpg-lookahead.yaml`
spec_version: 2
name: ds-maddpg-lookahead
plugins: [lookahead.py]          # relative to this file; or an importable module name
shield:
  categories:
    - {name: col, metric: obstacle_clearance, threshold: {initial: 0.8}}
    - {name: cross, metric: agent_clearance, threshold: {initial: 0.5}}
    - name: col-ahead
      metric: obstacle_lookahead  # registered by lookahead.py
      event: col                  # counts real obstacle collisions in N_unsafe
      threshold: {initial: 0.6, delta: 0.05}  # floored at the metric's contact value, 0.1
