"""ALECSYS-net: the algorithm core (pure functions over numpy arrays) and the coordinator."""
