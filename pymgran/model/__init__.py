"""The lowest layer: what is simulated (Scene, materials, the glass laws, numerics), its errors, run names
and progress bars; imports no other layer."""
