"""A fast 2D simulator that reads Stage worlds. It knows nothing of learning."""
