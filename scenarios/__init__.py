"""Problem set-ups, one module per scenario. Installed as ``warpsph.scenarios``."""

SCENARIOS = {
    "bar": "Dynamically pulled strain-softening bar (Bazant-Belytschko; the paper's Figs. 4-6).",
}
