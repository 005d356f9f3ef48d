"""Protocol-level emulators of the robot's devices, with the simulator's physics behind them."""
