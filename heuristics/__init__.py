"""The paper's heuristics and their parts (installed as ``grassland.heuristics``)."""
