"""Perception: the detectors (learned and oracle), the global stage's candidate regions, the
local stage's clusters from depth, their geometry (stem line, PCA with the hanging prior) and
tracking across frames."""
