"""Figures drawn with matplotlib's object API on the Agg canvas (no pyplot global state)."""
