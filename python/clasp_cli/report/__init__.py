"""Figures and reports; matplotlib without a display (Agg)."""
