"""Layer 2, the solver on one domain: a problem and its model, state and fields, the neighbour
search, boundary conditions, rigid bodies, the step, the recorders and the relaxation monitor,
the scenario protocol, and the closed forms and measures a run is checked with. Imports the
kernels and warpsph.io only."""
