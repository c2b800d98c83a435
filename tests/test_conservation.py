"""Linear momentum of a free body through whole runs (issue 6).

An 81 x 3 x 3 bar (support 2h = 2 dx) with no driven layers (both ends free) is given a non-uniform velocity (a stretch
along x, a bending profile in y and a uniform drift) that stresses and damages it, and is
integrated for 60 steps. With no external force the total momentum sum_i m_i v_i must not change:
exactly, up to float32 round-off, for the pairwise antisymmetric momentum form (the variational
one, in both formulations), viscosity and hourglass control included. The difference form and
the symmetric form with the corrected gradient (L_i grad W_ij is not minus L_j grad W_ji) are
not antisymmetric, so their momentum drifts; the tests measure that drift and check that it is
far above round-off, the reason neither is the default.
"""

import numpy as np
import pytest

from conftest import DEVICES, free_body_model, stretch_and_bend
from warpsph.io.params import Numerics
from warpsph.scenarios.bar import BarParameters, build_geometry
from warpsph.core.solver import Solver

STEPS = 60


def free_bar_momentum(device, formulation: str, form: str) -> tuple[float, float, float]:
    """(drift, exchanged, peak damage): |P(end) - P(0)| and sum_i m_i |v_i(end) - v_i(0)| [kg m/s]."""
    setup = BarParameters(particles=81, layers=3, velocity=0.0,
                          numerics=Numerics(formulation=formulation, momentum_form=form, kernel_support="2h"))
    setup.validate()
    geometry = build_geometry(setup)
    x = geometry.positions
    model = free_body_model(x, setup.spacing, setup.material, setup.numerics, device)
    v0 = stretch_and_bend(x, setup.half_length, setup.length, setup.material)  # damages the centre
    state, spare = model.state(), model.state()
    state.velocities.assign(v0.astype(np.float32))
    solver = Solver(model)
    solver.initialise(state)
    masses = model.masses.numpy().astype(np.float64)
    start = state.velocities.numpy().astype(np.float64)
    momentum_start = (masses[:, None] * start).sum(axis=0)
    for _ in range(STEPS):
        solver.step(state, spare, setup.time_step_cfl)
        state, spare = spare, state
    end = state.velocities.numpy().astype(np.float64)
    assert np.isfinite(end).all()
    drift = float(np.linalg.norm((masses[:, None] * end).sum(axis=0) - momentum_start))
    exchanged = float((masses * np.linalg.norm(end - start, axis=1)).sum())
    return drift, exchanged, float(state.damage.numpy().max())


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("formulation", ["ulsph", "tlsph"])
def test_variational_form_conserves_linear_momentum_of_a_free_bar(device, formulation):
    """Measured: drift 5.0e-8 (ulsph) and 3.5e-8 (tlsph) of the momentum exchanged."""
    drift, exchanged, peak_damage = free_bar_momentum(device, formulation, "variational")
    assert peak_damage > 0.1  # the stretch does damage the bar: the stiffness scaling is exercised
    # float32 round-off of per-particle force sums taken in different orders, 60 steps
    assert drift < 1e-5 * exchanged


@pytest.mark.parametrize("device", DEVICES)
@pytest.mark.parametrize("form", ["difference", "symmetric"])
def test_forms_that_are_not_antisymmetric_drift_at_free_ends(device, form):
    """Measured (ulsph, 60 steps): drift = 9.8e-2 of the momentum exchanged for the difference
    form, 1.8e-3 for the symmetric form, against < 1e-7 for the variational form."""
    drift, exchanged, _ = free_bar_momentum(device, "ulsph", form)
    assert drift > 1e-4 * exchanged  # a thousand times the variational form's round-off bound
