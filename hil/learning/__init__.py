"""Tabular Q-learning (Algorithm 1, eq 22) with epsilon-greedy or simulated
annealing (Algorithm 2, eq 24) exploration, MISO and MIMO."""
