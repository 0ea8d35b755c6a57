"""The application layer: the CLI, the Gymnasium env, the viewer, rendering, world reports, benchmarks."""
