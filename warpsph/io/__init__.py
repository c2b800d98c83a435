"""Layer 1, what a run reads and writes: validated parameters and their flags and TOML keys,
material phases, voxel images and generated microstructures, VTU/PVD and CSV output, the
provenance of a run, the reports' tables. Imports nothing of warpsph but the kernels."""
