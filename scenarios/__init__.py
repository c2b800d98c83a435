"""Problem set-ups, one module per scenario, each with a module-level ``SCENARIO`` (the protocol
of :mod:`warpsph.core.scenario`, which finds them). Installed as ``warpsph.scenarios``."""
