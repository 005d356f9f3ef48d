"""Drivers for the real devices (and, through the protocol emulators, for the emulated ones)."""
