"""The adjoints of the differentiable passes (kernels.differentiable, warpsph.calibration.adjoint) against
central finite differences: each pass on a 99-particle bar strained into damage, then a whole
run's misfit by each fittable parameter.

A pass check takes a random direction d of one input array and compares the tape's directional
derivative grad J . d with (J(a + h d) - J(a - h d)) / 2h, J a fixed random linear functional of
the pass's outputs. The passes run in float32: with h = 1e-3 of the input's own scale the central
difference's truncation (~h^2) and float32 rounding (~1e-7 / h) are both near 1e-4 of the
derivative, so 1% (TOLERANCE) separates a right adjoint from a wrong one; where an output depends
on an input only through a cancellation (F on the volumes) or the input sits near a kink (the
pair's smaller stiffness), the step is chosen for that and says why.
"""

from __future__ import annotations

import numpy as np
import pytest
import warp as wp

from warpsph.io import flags
from warpsph.core import scenario as scenarios
from warpsph.calibration.adjoint import _DTYPES, CARRIED, AdjointRun, Parameter, Target, column_weights
from warpsph.parallel.driver import simulate
from warpsph.kernels.damage import MaterialParams
from warpsph.core.model import Model, material_params
from warpsph.core.recorders import GroupHistory
from warpsph.core.runner import Simulation

TOLERANCE = 1e-2
"""Relative error of a directional derivative: float32 passes, h = 1e-3 (module docstring)."""
RELATIVE_STEP = 1e-3
DTYPES = {**_DTYPES, "acceleration": wp.vec3, "shepard_sum": wp.float32, "correction": wp.mat33,
          "equivalent_strain": wp.float32}
BAR = ["--particles", "11", "--layers", "3", "--length", "0.02", "--velocity", "100", "--h", "0.0025"]


@pytest.fixture(scope="module")
def run() -> AdjointRun:
    scenario = scenarios.get("bar")
    params = flags.parse(scenario.Parameters, BAR)
    model = Model.from_problem(scenario.build(params), "cpu")
    target = Target(np.arange(3), 0, np.arange(2), np.zeros((2, 3)), np.ones(3))
    return AdjointRun(model, 1, 1e-8, target, [Parameter("initial-failure-strain", "bar")])


@pytest.fixture(scope="module")
def strained(run) -> dict:
    """Carried arrays one step after a bar stretched by 3% along x (between eps_t0 = 2.2% and
    eps_tu = 6%: damaging) with noise, moving; the table filled for them."""
    rng = np.random.default_rng(0)
    s = {name: run._initial[name].numpy().copy() for name in CARRIED}
    reference = run.model.reference_positions.numpy().astype(np.float64)
    u = np.zeros_like(reference)
    u[:, 0] = 0.03 * reference[:, 0]
    u += 0.02 * run.model.spacing * rng.standard_normal(u.shape)
    s["displacements"] = u.astype(np.float32)
    s["positions"] = (reference + u).astype(np.float32)
    s["velocities"] = (5.0 * rng.standard_normal(u.shape)).astype(np.float32)
    run._fill(wp.array(s["positions"], dtype=wp.vec3, device="cpu"), 0)
    first = run.step(arrays(s), 0, run.materials([0.022]))
    return {name: first[name].numpy() for name in CARRIED}


def arrays(host: dict, grad: bool = False) -> dict:
    return {name: wp.array(values, dtype=DTYPES[name], device="cpu", requires_grad=grad)
            for name, values in host.items()}


def check(evaluate, inputs: dict, name: str, outputs, step: float = RELATIVE_STEP, seed: int = 1) -> None:
    """Assert that the tape's and the central difference's derivatives of J = sum_k w_k . out_k
    (random w, k in outputs) along a random direction of input ``name`` agree within TOLERANCE.
    ``evaluate(host arrays, grad)`` -> (output arrays, input arrays)."""
    rng = np.random.default_rng(seed)
    base = inputs[name].astype(np.float64)
    direction = rng.standard_normal(base.shape)
    h = step * (float(np.abs(base).max()) or 1.0) / float(np.abs(direction).max())
    first = evaluate(inputs, False)[0]
    weights = {k: rng.standard_normal(first[k].numpy().shape) for k in outputs}

    def functional(values) -> float:
        out = evaluate({**inputs, name: values.astype(np.float32)}, False)[0]
        return float(sum(np.sum(out[k].numpy().astype(np.float64) * w) for k, w in weights.items()))

    tape = wp.Tape()
    with tape:
        out, taped = evaluate(inputs, True)
    tape.backward(grads={out[k]: wp.array(w.astype(np.float32), dtype=out[k].dtype, device="cpu")
                         for k, w in weights.items()})
    adjoint = float(np.sum(taped[name].grad.numpy().astype(np.float64) * direction))
    difference = (functional(base + h * direction) - functional(base - h * direction)) / (2.0 * h)
    assert adjoint == pytest.approx(difference, rel=TOLERANCE), f"d({', '.join(outputs)})/d{name}"


def test_integration_adjoint_holds_prescribed_axes(run, strained):
    """Driven particles' prescribed axes depend on no input: an assignment into the vector let
    the adjoint through them (kernels.integration.axis_motion)."""
    assert np.count_nonzero(run.model.constraint.numpy()) > 0
    host = {**strained, "acceleration": np.random.default_rng(7).standard_normal(strained["positions"].shape) * 1e6}
    dt = run.dt
    run.dt = 1e-6  # a dt at which a dt is of the velocities' size: both terms resolved in float32

    def evaluate(values, grad):
        given = arrays(values, grad)
        out = {k: run._zeros(wp.vec3, grad) for k in ("positions", "displacements", "velocities")}
        run.integration_pass(given, given["acceleration"], 3, out)
        return out, given

    try:
        for name in ("velocities", "acceleration", "xsph_velocity"):
            check(evaluate, host, name, ("velocities",) if name != "xsph_velocity" else ("displacements",))
        check(evaluate, host, "displacements", ("displacements",))
    finally:
        run.dt = dt


def test_kinematics_adjoint(run, strained):
    def evaluate(values, grad):
        given = arrays(values, grad)
        out = {k: run._zeros(_DTYPES[k], grad) for k in ("deformation_gradient", "strain", "densities",
                                                         "xsph_velocity", "volumes", "neighbour_share")}
        out.update({k: given[k] for k in ("positions", "displacements", "velocities")})
        out.update(run.kinematics_pass(given, out, grad))
        return out, given

    outputs = ("deformation_gradient", "strain", "equivalent_strain", "densities", "volumes", "correction",
               "shepard_sum", "neighbour_share", "xsph_velocity")
    for name in ("positions", "displacements", "velocities", "densities"):
        check(evaluate, strained, name, outputs)
    # F depends on the volumes only through their ratios (the moment and the raw gradient scale
    # alike), a cancellation float32 differences resolve only with a 1e-2 step
    check(evaluate, strained, "volumes", outputs, step=1e-2)


def test_damage_adjoint(run, strained):
    materials = run.materials([0.022])
    kinematic_names = ("shepard_sum", "correction", "equivalent_strain")

    def evaluate(values, grad):
        given = arrays(values, grad)
        out = {k: run._zeros(_DTYPES[k], grad) for k in ("damage", "remaining_stiffness", "stress_pk1",
                                                         "stress_correction")}
        out.update({k: given[k] for k in ("positions", "volumes", "strain", "deformation_gradient")})
        run.damage_pass(given, out, {k: given[k] for k in kinematic_names}, materials, grad)
        return out, given

    host = dict(strained)
    host["damage"] = np.zeros_like(host["damage"])  # no earlier damage: D grows, off the max's kink
    kin = {k: run._zeros(DTYPES[k], False)
           for k in ("deformation_gradient", "strain", "densities", "xsph_velocity", "volumes", "neighbour_share")}
    kin.update({k: wp.array(host[k], dtype=wp.vec3, device="cpu")
                for k in ("positions", "displacements", "velocities")})
    computed = run.kinematics_pass(arrays(host), kin, False)
    for k in kinematic_names:
        host[k] = computed[k].numpy()
    host["strain"], host["deformation_gradient"] = kin["strain"].numpy(), kin["deformation_gradient"].numpy()
    equivalent = host["equivalent_strain"]
    assert np.count_nonzero((equivalent > 0.022) & (equivalent < 0.06)) > 20  # the damage law's smooth part
    outputs = ("damage", "remaining_stiffness", "stress_pk1", "stress_correction")
    for name in ("equivalent_strain", "strain", "deformation_gradient", "positions", "shepard_sum", "correction"):
        check(evaluate, host, name, outputs)


def test_momentum_adjoint(run, strained):
    materials = run.materials([0.022])
    host = dict(strained)
    # distinct stiffnesses 0.007 apart: a pair takes the smaller of two, a kink where they are equal
    order = np.random.default_rng(3).permutation(host["volumes"].shape[0])
    host["remaining_stiffness"] = (0.3 + 0.7 * order / order.size).astype(np.float32)

    def evaluate(values, grad):
        given = arrays(values, grad)
        return {"acceleration": run.momentum_pass(given, materials, grad)}, given

    for name in ("positions", "velocities", "densities", "volumes", "neighbour_share", "deformation_gradient",
                 "stress_correction"):
        check(evaluate, host, name, ("acceleration",))
    check(evaluate, host, "remaining_stiffness", ("acceleration",), step=1e-4)  # 2e-4 < the gap 0.007


@pytest.mark.parametrize("field", ["youngs_modulus", "wave_speed", "shear_modulus", "initial_failure_strain",
                                   "critical_failure_strain"])
def test_material_table_adjoint(run, strained, field):
    """The gradient by each field of the material table's row through one step, by the outputs
    the field's pass writes."""
    row = material_params(run.model.material_table["bar"])
    host = dict(strained)
    host["damage"] = np.zeros_like(host["damage"])  # off the max's kink (test_damage_adjoint)
    order = np.random.default_rng(3).permutation(host["volumes"].shape[0])
    host["remaining_stiffness"] = (0.3 + 0.7 * order / order.size).astype(np.float32)  # off the min's
    given = arrays({k: host[k] for k in CARRIED})
    rng = np.random.default_rng(4)
    # E and c enter the momentum pass (the hourglass and viscous terms), the others the damage pass
    outputs = ("velocities",) if field in ("youngs_modulus", "wave_speed") else ("damage", "stress_correction")
    weights = {k: rng.standard_normal(strained[k].shape) for k in outputs}

    def table(value):
        changed = material_params(run.model.material_table["bar"])
        setattr(changed, field, value)
        return wp.array([changed], dtype=MaterialParams, device="cpu", requires_grad=True)

    def functional(out):
        return float(sum(np.sum(out[k].numpy().astype(np.float64) * w) for k, w in weights.items()))

    value = getattr(row, field)
    materials = table(value)
    dt = run.dt
    run.dt = 1e-6  # the viscous and hourglass terms' share of the velocities resolved in float32
    try:
        tape = wp.Tape()
        with tape:
            out = run.step(given, 1, materials, grad=True)
        tape.backward(grads={out[k]: wp.array(w.astype(np.float32), dtype=DTYPES[k], device="cpu")
                             for k, w in weights.items()})
        adjoint = float(materials.grad.numpy()[0][field])
        # the viscous and hourglass accelerations are linear in c and E: a larger step costs no
        # truncation, and lifts their small share of the velocities above float32's rounding
        h = (1e-2 if field in ("youngs_modulus", "wave_speed") else RELATIVE_STEP) * value
        difference = (functional(run.step(given, 1, table(value + h)))
                      - functional(run.step(given, 1, table(value - h)))) / (2 * h)
    finally:
        run.dt = dt
    assert adjoint == pytest.approx(difference, rel=TOLERANCE)


# ---- a whole run ---------------------------------------------------------------------------------

WHOLE_RUN_STEPS = {"elastic": 255, "damaging": 300}
"""The 101 x 3 x 3 bar's waves meet at the centre near step 250: 255 steps end before damage
starts, 300 while the centre damages (D about 0.5), before any particle fails outright, so the
damaged set is the same on both sides of each difference (the law's kinks stay put)."""


@pytest.fixture(scope="module")
def whole_run():
    """An adjoint run of the 101 x 3 x 3 bar at 100 m/s whose target is the bar's own centre.csv
    made 1% larger (a misfit whose gradient is not zero)."""
    scenario = scenarios.get("bar")
    params = flags.parse(scenario.Parameters, ["--particles", "101", "--layers", "3", "--velocity", "100"])
    reference = simulate(scenario, params, "cpu")
    history = reference.recorder(GroupHistory)
    rows = history.rows(reference.sim.step).astype(np.float64) * 1.01
    problem = scenario.build(params)
    model = Model.from_problem(problem, "cpu")
    sim = Simulation(model, problem.end_time, problem.frames, problem.resolved_speed_limit)

    def make(steps: int) -> AdjointRun:
        values = rows[: steps + 1]
        target = Target(history.members.numpy().astype(np.int64), 0, np.arange(steps + 1), values,
                        column_weights(values, np.ones(3), steps + 1))
        parameters = [Parameter(key, "bar") for key in ("initial-failure-strain", "critical-failure-strain",
                                                        "youngs-modulus")]
        return AdjointRun(model, steps, sim.dt, target, parameters, checkpoint_every=40)

    return make


@pytest.mark.parametrize("regime, parameters", [("elastic", ["youngs-modulus"]),
                                                ("damaging", ["initial-failure-strain", "critical-failure-strain",
                                                              "youngs-modulus"])])
def test_whole_run_gradient_against_finite_differences(whole_run, regime, parameters):
    """d misfit / d parameter within 1% of central differences with a step of 1e-3 of the value:
    the misfit sums float64 means of float32 fields, whose rounding (~1e-7 of the misfit) is 1e-4
    of such a difference, and its curvature over a 1e-3 step is below that."""
    run = whole_run(WHOLE_RUN_STEPS[regime])
    values = np.array([0.022, 0.060, 70.8e9])
    misfit, gradient = run.gradient(values)
    assert misfit > 0 and run.stats["checkpoints"] > 1
    for key in parameters:
        k = [p.key for p in run.parameters].index(key)
        h = 1e-3 * values[k]
        up, down = values.copy(), values.copy()
        up[k] += h
        down[k] -= h
        difference = (run.misfit(up) - run.misfit(down)) / (2.0 * h)
        assert gradient[k] == pytest.approx(difference, rel=TOLERANCE), key


# ---- why the passes are split ------------------------------------------------------------------

@wp.kernel(enable_backward=True, module="unique")
def _carried_sum(x: wp.array(dtype=wp.float32), out: wp.array(dtype=wp.float32)):
    i = wp.tid()
    total = wp.mat33(0.0)
    for k in range(x.shape[0]):  # a dynamic loop carrying its sum, as the normal passes do
        total += (x[k] * x[i]) * wp.identity(n=3, dtype=wp.float32)
    out[i] = wp.determinant(total)


@wp.kernel(enable_backward=True, module="unique")
def _split_sum(x: wp.array(dtype=wp.float32), sums: wp.array(dtype=wp.mat33)):
    i = wp.tid()
    for k in range(x.shape[0]):  # nothing carried: each term added to the thread's own slot
        wp.atomic_add(sums, i, (x[k] * x[i]) * wp.identity(n=3, dtype=wp.float32))


@wp.kernel(enable_backward=True, module="unique")
def _split_finish(sums: wp.array(dtype=wp.mat33), out: wp.array(dtype=wp.float32)):
    i = wp.tid()
    out[i] = wp.determinant(sums[i])


def test_warp_replays_a_loop_carried_sum_wrongly():
    """The reason for kernels.differentiable: Warp's adjoint of a sum carried through a dynamic
    loop and then used non-linearly is wrong, the split form's is right (central differences in
    float64 of a float32 cubic, h = 1e-3: truncation 1e-6). If the first assertion fails, Warp's
    reverse mode has learnt loop-carried sums, and the split could go."""
    x0 = np.array([0.3, 0.5, 0.7, 0.9], np.float32)

    def gradient(split: bool) -> np.ndarray:
        x = wp.array(x0, dtype=wp.float32, device="cpu", requires_grad=True)
        out = wp.zeros(4, dtype=wp.float32, device="cpu", requires_grad=True)
        tape = wp.Tape()
        with tape:
            if split:
                sums = wp.zeros(4, dtype=wp.mat33, device="cpu", requires_grad=True)
                wp.launch(_split_sum, dim=4, inputs=[x], outputs=[sums], device="cpu")
                wp.launch(_split_finish, dim=4, inputs=[sums], outputs=[out], device="cpu")
            else:
                wp.launch(_carried_sum, dim=4, inputs=[x], outputs=[out], device="cpu")
        tape.backward(grads={out: wp.ones(4, dtype=wp.float32, device="cpu")})
        return x.grad.numpy().astype(np.float64)

    def functional(x: np.ndarray) -> float:
        return float(np.sum((x * np.sum(x)) ** 3))  # det((sum_k x_k x_i) I)

    h = 1e-3
    difference = np.array([(functional(x0 + h * e) - functional(x0 - h * e)) / (2 * h)
                           for e in np.eye(4)])
    assert not np.allclose(gradient(split=False), difference, rtol=TOLERANCE)
    np.testing.assert_allclose(gradient(split=True), difference, rtol=TOLERANCE)


def test_a_specimen_whose_deformable_materials_meet_is_refused():
    """The differentiable kinematics sees every neighbour at its own centre; where two
    deformable materials meet, the solver sees them at the interface (kernels.interfaces), so the
    gradient would be of another run: a calibration refuses it, naming the phases."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_interface import QUARTZ_ELASTIC, layered_problem

    from warpsph.calibration.adjoint import check_supported
    from warpsph.io.params import ParameterError

    model = Model.from_problem(layered_problem("ulsph", QUARTZ_ELASTIC), "cpu")
    with pytest.raises(ParameterError, match="2 deformable materials"):
        check_supported(model)
