"""The experiments layer: statistics, trials and their runner, claims, plots, reproduce, beyond, sweeps."""
