"""Learners and policies. They know states and actions, never the simulator."""
