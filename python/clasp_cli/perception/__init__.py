"""Perception: depth projection, cluster geometry (KNN filter and PCA); the detector wrapper
and tracking come with issues 5 and 6."""
