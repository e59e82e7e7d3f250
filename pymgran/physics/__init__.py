"""Engine-neutral physics: contacts, magnets, the intruder's geometry and release, freezing, the far bed,
energy, the forces on the intruder; imports model/ only."""
