"""Faster or alternative implementations that must agree with the reference: numba (variants.numba)."""
