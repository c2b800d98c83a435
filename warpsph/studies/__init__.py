"""Layer 5, beside warpsph.calibration: the studies of the paper's claims and the verification
studies, their reports and figures, the plots of a run, and the benchmarks. Imports the layers
below it and warpsph.scenarios."""
