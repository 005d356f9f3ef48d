"""Datasets: importing field images and augmenting them for the detector."""
