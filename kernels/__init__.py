"""Device code of warpsph: Warp functions, kernels and structs only, one module per physics phase.

Installed as ``warpsph.kernels``. Modules, in the order a time step calls them:

- :mod:`~warpsph.kernels.spline`      cubic spline of eq. (4), its gradient, the kernel constants
- :mod:`~warpsph.kernels.correction`  inversion of the corrected-gradient matrix (docs/theory.md, 'Shepard
normalisation and the corrected gradient')
- :mod:`~warpsph.kernels.neighbours`  the neighbour table, refilled from the hash grid when particles
                                      have moved half its skin
- :mod:`~warpsph.kernels.kinematics`  one neighbour loop: Shepard sum, correction matrix,
                                      deformation gradient, strain, density, XSPH velocity
- :mod:`~warpsph.kernels.damage`      PCW damage (eqs. 9-12), non-local strain, damaged stress
- :mod:`~warpsph.kernels.momentum`    momentum balance and artificial viscosity
- :mod:`~warpsph.kernels.integration` time integration and the driven end layers
- :mod:`~warpsph.kernels.mirror_grips` a specimen's grip layers as the mirror image of its material
- :mod:`~warpsph.kernels.diagnostics` instability guard and centre-station history (no physics)
"""
