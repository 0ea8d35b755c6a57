"""The run layer: training, failure replay, checkpoints, run directories, greedy evaluation, metrics."""
