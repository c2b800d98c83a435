"""Layer 3, a run as a job: the run driver (one domain, or one run split over MPI ranks by
recursive bisection with its halo exchanged over MPI or NCCL) and parameter sweeps on Dask.
Imports the layers below it."""
