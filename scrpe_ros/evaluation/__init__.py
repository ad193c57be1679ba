"""Numeric evaluation of a derived model: expression trees, tapes, compiled model, cache."""
