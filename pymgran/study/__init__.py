"""Many runs: sweeps, the executor, paired comparisons, realisations, benchmarks, the LAMMPS export."""
