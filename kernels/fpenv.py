"""The CPU's floating-point environment: flush subnormal numbers to zero.

Ahead of each wave front the dispersive tail of the discrete solution decays through the
subnormal floats (below 1.2e-38): displacements, velocities, strains and stresses of particles
the wave has not reached yet. x86 processors compute with subnormals in microcode, about a
hundred times slower, and the 24k-particle bar's CPU step grew from 169 to 265 ms within 20
steps. Setting the MXCSR flush-to-zero and denormals-are-zero bits makes such values 0: a change
below 1e-38 in quantities whose float32 round-off is 1e-7 of their scale. GPUs compute with
subnormals at full speed, so CUDA keeps IEEE behaviour.

Warp runs CPU kernels in the calling thread, so launching :data:`flush_subnormals_to_zero` once
on the CPU sets the bits for that (Python) thread and every later kernel it runs; numpy code in
the same thread then also flushes float64 values below 2.2e-308.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func_native(
    """
#if !defined(__CUDA_ARCH__) && (defined(__x86_64__) || defined(__i386__))
    // MXCSR bit 15: flush to zero; bit 6: denormals are zero
    __builtin_ia32_ldmxcsr(__builtin_ia32_stmxcsr() | 0x8040u);
#endif
"""
)
def set_flush_to_zero(): ...


@wp.kernel
def flush_subnormals_to_zero():
    """One thread: set flush-to-zero in the calling CPU thread (no effect on a GPU)."""
    set_flush_to_zero()
