"""Beds as data: BedState, its measures (free surface, phi), its files and cache key; imports model/ only."""
