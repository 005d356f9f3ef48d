"""Controllers: pure and tick-driven, no I/O and no clock reads; they run unchanged on the
simulator, the emulated devices and the robot."""
