"""warpsph: SPH for elastic solids with energy-based continuum damage, in NVIDIA Warp.

Host code lives here, in layers that each import only the layers below them
(tests/test_layout.py): :mod:`warpsph.io` (parameters, phases, images, output),
:mod:`warpsph.core` (model, state, solver, bodies, recorders), :mod:`warpsph.parallel` (the run
driver, decomposed runs, sweeps), :mod:`warpsph.scenarios` (problem set-ups, one module each),
:mod:`warpsph.studies` and :mod:`warpsph.calibration`, and :mod:`warpsph.cli` on top. Device code
is :mod:`warpsph.kernels`. ``python tools/layers.py`` prints the tree and its import graph.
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
