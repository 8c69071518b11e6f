"""Evaluation: one episode on a device and on N simulated robots, the paper's
protocol of tries on a device and on the batched simulator, the firmware driving
on board, the operator judge, and the grid search of gains."""
