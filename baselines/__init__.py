"""Noncooperative baselines (installed as ``grassland.baselines``)."""
