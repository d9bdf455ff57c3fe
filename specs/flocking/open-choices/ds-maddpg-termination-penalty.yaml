# Open choice (design §12): DS-MADDPG whose shield terminations cost the crash penalty (10), so
# a termination is no better than the crash it prevents (default 0).
spec_version: 1
name: ds-maddpg-termination-penalty
shield: {termination_penalty: 10.0}
