"""Planning: grasp orientation (SPEC 5.2) now; scan poses, motion sequencing and velocity
profiles with issues 6 and 10."""
