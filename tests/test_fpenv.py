"""The CPU solver flushes subnormal floats to zero (kernels/fpenv.py): the wave fronts' tails
would otherwise run through microcode-slow subnormal arithmetic."""

import numpy as np

from warpsph.core.model import Model
from warpsph.scenarios.bar import BarParameters, build_problem
from warpsph.core.solver import Solver


def test_cpu_solver_sets_flush_to_zero_in_its_thread():
    setup = BarParameters(particles=21, layers=2, frames=1)
    Solver(Model.from_problem(build_problem(setup), "cpu"))
    smallest_normal = np.finfo(np.float32).tiny
    assert np.float32(smallest_normal) * np.float32(0.5) == 0.0  # would be a subnormal 5.9e-39
    assert np.float32(smallest_normal) * np.float32(2.0) == 2.0 * smallest_normal  # normal numbers untouched
