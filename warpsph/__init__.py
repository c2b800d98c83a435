"""warpsph: SPH for elastic solids with energy-based continuum damage, in NVIDIA Warp.

Host code lives here (parameters, model and state, solver loop, output, CLI); device code in
:mod:`warpsph.kernels`, problem set-ups in :mod:`warpsph.scenarios`.
"""

__version__ = "0.1.0"
