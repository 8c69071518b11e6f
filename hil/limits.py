"""The bounds of the counts the bench takes, from the command line and from
files (sweep specs, agent files): a module of its own so that any loader can
check them without importing the command line."""

# Upper bounds of the counts: past them a value is a mistake that would
# overflow an integer (numpy's, a C long) or exhaust memory.
MAX_TRIES = 100_000
MAX_EPISODES = 1_000_000
MAX_SEEDS = 1_000
MAX_SWEEPS = 100_000
# The state count is buckets + 2, squared with --previous (hil/learning/encoding.py),
# and the trainer gives an agent 2 tables as wide as sa-mimo's 21 levels: at
# 400 buckets with --previous, 2 x 402^2 x 21 = 6.8 million Q-values (54 MB).
MAX_BUCKETS = 400
# timer 1's TOP is ICR1, 16 bits, and the firmware's high_counts() returns
# TOP + 1 counts for full duty in a uint16_t too (motors.c)
MAX_PWM_TOP = 65534
# train and reproduce hold every agent's learning curve (58 bytes an episode)
# and Q-tables in memory for the whole run: about 0.6 GB and 0.8 GB at these
MAX_AGENT_EPISODES = 10_000_000
MAX_Q_VALUES = 100_000_000
