"""The scenario protocol and the registry the CLI, the driver, resume and the studies go through.

A scenario is one module of ``warpsph.scenarios`` with a module-level ``SCENARIO``: an object
with

- ``name`` and ``summary`` (one line for ``warpsph list``);
- ``Parameters``: a frozen dataclass of :func:`warpsph.io.params.param` fields with ``validate()``;
  it drives the scenario's flags and TOML keys (warpsph.io.flags) and is stored in run.json;
- ``build(params) -> Problem``: particles, materials, groups, boundary conditions, run length;
- ``recorders(params, problem, model, sim) -> list``: its recorders (warpsph.core.recorders) besides the
  VTU series and the energy balance that every run has;
- ``describe(params, problem) -> dict``: derived values for run.json's "derived";
- ``notes(params) -> list[str]``: sentences for the user about a set-up that will not do what
  they likely want (printed, never an error);
- ``outputs``: the names of the files it writes besides run.json, energy.csv, checkpoint.npz and
  the series, so that ``--overwrite`` removes exactly those;
- ``done(record) -> str``: what the one-line summary at the end says of the result.

:class:`ScenarioBase` gives the optional ones their defaults. Adding a scenario is adding
``scenarios/NAME.py``: :func:`available` finds it. :func:`register` adds one from elsewhere (a
test, a user's script).
"""

from __future__ import annotations

import importlib
import pkgutil

_EXTRA: dict = {}


class ScenarioBase:
    """Defaults of the optional parts of the protocol."""

    name = ""
    summary = ""
    Parameters = None
    outputs: tuple[str, ...] = ()

    def build(self, params):
        raise NotImplementedError

    def preflight(self, params, device) -> None:
        """Checks before the build that need the device (a voxel image too large for it, say);
        raises warpsph.io.params.ParameterError. Default: none."""

    def recorders(self, params, problem, model, sim) -> list:
        return []

    def describe(self, params, problem) -> dict:
        return {}

    def notes(self, params) -> list[str]:
        return []

    def done(self, record: dict) -> str:
        return ""


def register(scenario) -> None:
    """Make a scenario object available by its name (overrides a module of the same name)."""
    for attribute in ("name", "summary", "Parameters", "build"):
        if not getattr(scenario, attribute, None):
            raise TypeError(f"a scenario needs {attribute!r} (see warpsph.core.scenario)")
    _EXTRA[scenario.name] = scenario


def available() -> dict:
    """Every scenario by name: the modules of warpsph.scenarios, then the registered ones."""
    import warpsph.scenarios as package

    found = {}
    for module in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        if module.name.startswith("_"):
            continue
        scenario = getattr(importlib.import_module(f"{package.__name__}.{module.name}"), "SCENARIO", None)
        if scenario is not None:
            found[scenario.name] = scenario
    return {**found, **_EXTRA}


def get(name: str):
    """The scenario called name; KeyError naming the ones there are."""
    scenarios = available()
    if name not in scenarios:
        raise KeyError(f"scenario must be one of: {', '.join(scenarios)} (got {name!r}; see 'warpsph list')")
    return scenarios[name]
