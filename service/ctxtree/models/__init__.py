"""RLModules (F0, F1) and the A2C algorithm for RLlib's new API stack."""
