"""The task layer: the paper's state encoding, reward and episode rules over the simulator."""
