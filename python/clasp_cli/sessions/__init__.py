"""Many harvest sessions: what each one is (site, seed, variant), running them on Ray, the
results table they make, and the statistics that compare variants (`clasp eval`)."""
