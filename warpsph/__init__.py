"""warpsph: SPH for elastic solids with energy-based continuum damage, in NVIDIA Warp.

Host code lives here (parameters, model and state, solver loop, output, CLI); device code in
:mod:`warpsph.kernels`, problem set-ups in :mod:`warpsph.scenarios`.
"""

import os as _os

__version__ = "0.1.0"

# kernels/ and scenarios/ sit beside this folder in the source tree and are installed as
# warpsph.kernels and warpsph.scenarios (package-dir in pyproject.toml). When this package is
# imported straight from a checkout (python -m warpsph in the repository root puts the checkout
# first on sys.path, ahead of any installed mapping), find the two there as well.
_checkout = _os.path.dirname(_os.path.dirname(_os.path.abspath(__file__)))
if _os.path.isfile(_os.path.join(_checkout, "pyproject.toml")) and _os.path.isfile(
        _os.path.join(_checkout, "kernels", "__init__.py")):
    __path__.append(_checkout)  # noqa: F821 (a package's __path__)
