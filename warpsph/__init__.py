"""warpsph: SPH for elastic solids with energy-based continuum damage, in NVIDIA Warp.

Host code lives here (parameters, model and state, solver loop, output, CLI); device code in
:mod:`warpsph.kernels`, problem set-ups in :mod:`warpsph.scenarios`.
"""

import importlib.util as _util
import os as _os
import sys as _sys

__version__ = "0.1.0"


def _map_checkout_subpackages() -> None:
    """kernels/ and scenarios/ sit beside this folder in the source tree and are installed as
    warpsph.kernels and warpsph.scenarios (package-dir in pyproject.toml). When this package is
    imported straight from a checkout, ahead of any installed mapping (python -m warpsph in the
    repository root), register exactly those two from the checkout, and nothing else."""
    checkout = _os.path.dirname(_os.path.dirname(_os.path.abspath(__file__)))
    if not _os.path.isfile(_os.path.join(checkout, "pyproject.toml")):
        return
    for name in ("kernels", "scenarios"):
        full = f"{__name__}.{name}"
        init = _os.path.join(checkout, name, "__init__.py")
        if full in _sys.modules or not _os.path.isfile(init) or _util.find_spec(full) is not None:
            continue
        spec = _util.spec_from_file_location(full, init, submodule_search_locations=[_os.path.dirname(init)])
        module = _util.module_from_spec(spec)
        _sys.modules[full] = module
        globals()[name] = module  # as the import system binds a loaded submodule on its parent
        spec.loader.exec_module(module)


_map_checkout_subpackages()
