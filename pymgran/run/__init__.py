"""One run: simulate (engine + observers), the loop, the observers, the states file, the CSV tables."""
