"""Layer 5, beside warpsph.studies: adjoint runs through Warp's reverse mode, the fit of damage
parameters to a measured response, and its report. Imports the layers below it and
warpsph.scenarios."""
