"""Corpora of MERL tables: the reference materials (from the released NP model), analytic materials."""
