"""Exact formulations of the GRP (installed as ``grassland.formulations``)."""
