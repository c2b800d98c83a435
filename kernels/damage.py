"""PCW energy-based damage (paper eqs. 8-12) made non-local, and the damaged stress.

Eq. (9): ``E(D)/E0 = (1 - alpha D) / (1 + beta D)``; eq. (10): the energy release
``Y = (alpha + beta) E0 eps^2 / (2 (1 + beta D)^2)``; eq. (11): ``Y <= Y_crit(D)``. With
eq. (12a) (model 1) or (12b) (model 2) the criterion at equality has a closed form D(eps)
(docs/theory.md, 'The damage law and its closed forms'), so the damage update is explicit and exact:

- model 1, ``alpha = 1, beta = 0``:  ``D = (1/eps - 1/eps_t0) / (1/eps_tu - 1/eps_t0)``
- model 2, ``alpha = 1, beta = eps_tu/eps_t0 - 1``:  ``D = (eps - eps_t0) / (eps_tu - eps_t0)``

Both give the same bilinear stress-strain law. Non-locality (the role of the kernel averages of
eq. 8) has three forms (the ``nonlocal_average`` argument), each over the support, self included,
and normalised by the Shepard sum S_i (the paper's normalised kernel, section 2.2), with eps_j the
Mazars tensile equivalent strain:

- strain (the default): ``eps_bar_i = sum_j V_j eps_j W_ij / S_i``, then D_i = D(eps_bar_i).
- energy, eq. (8c) as the paper writes it: each neighbour's energy release of eq. (10) with its own
  damage of the previous step, ``Y_j = (alpha + beta) E0 eps_j^2 / (2 (1 + beta D_j)^2)``, is
  averaged, ``Y_bar_i = sum_j V_j Y_j W_ij / S_i``, and eq. (11) at equality with i's own D in the
  (1 + beta D)^2 factor gives the strain that the closed form takes,
  ``eps_bar_i = sqrt(2 Y_bar_i (1 + beta D_i)^2 / ((alpha + beta) E0))``. E0 and alpha + beta cancel,
  so the kernel sums ``(eps_j / (1 + beta D_j))^2``; for model 1 (beta = 0) eps_bar_i is the
  root-mean-square average of eps_j.
- none: local damage, eps_bar_i = eps_i.

Damage is irreversible (D never decreases) and only tension drives it; eps_j is the equivalent
strain of the stretch strain V - I, so a rotation drives none. The stresses are the corotational
form of the damaged law (:func:`corotational_stresses`, docs/theory.md, 'The objective stress'):
symmetric, objective, and the paper's in the uniaxial bar. Eq. (8b), the stress as a kernel
average, is :func:`smooth_stress` (off by default).
"""

import warp as wp

from warpsph.kernels.neighbours import GRID_WALK, TABLE_WALK, Neighbours, listed_in_table
from warpsph.kernels.spline import KernelParams, cubic_spline, pair_distance

# explicit dynamics never differentiates a step: no adjoint kernels (compiles ~2x faster)
wp.set_module_options({"enable_backward": False})


DAMAGE_NONE = wp.constant(0)
DAMAGE_MODEL_1 = wp.constant(1)
DAMAGE_MODEL_2 = wp.constant(2)

NONLOCAL_STRAIN = wp.constant(0)
NONLOCAL_ENERGY = wp.constant(1)
NONLOCAL_NONE = wp.constant(2)


@wp.struct
class MaterialParams:
    """One row of the material table (``materials[material_id[i]]``), built once per run on the host."""

    youngs_modulus: wp.float32
    """E0 of the undamaged material [Pa]."""
    lame_lambda: wp.float32
    """First Lame constant of the undamaged material [Pa]."""
    shear_modulus: wp.float32
    """Second Lame constant mu of the undamaged material [Pa]."""
    reference_density: wp.float32
    """rho0 [kg/m^3]."""
    wave_speed: wp.float32
    """Dilatational (P-wave) speed of the undamaged material [m/s]."""
    damage_model: wp.int32
    """0: no damage (elastic), 1: eq. (12a), 2: eq. (12b)."""
    initial_failure_strain: wp.float32
    """eps_t0: strain at which damage starts [-]."""
    critical_failure_strain: wp.float32
    """eps_tu: strain at which the stress reaches zero [-]."""


@wp.func
def pcw_beta(material: MaterialParams):
    """beta of eq. (9) for the material's damage model [-]."""
    beta = wp.float32(0.0)
    if material.damage_model == DAMAGE_MODEL_2:
        beta = material.critical_failure_strain / material.initial_failure_strain - 1.0
    return beta


@wp.func
def damage_from_strain(strain: wp.float32, material: MaterialParams):
    """D solving Y(D, eps) = Y_crit(D) (eqs. 10-12) for a tensile strain eps; 0 below eps_t0."""
    eps_t0 = material.initial_failure_strain
    eps_tu = material.critical_failure_strain
    d = wp.float32(0.0)
    if material.damage_model == DAMAGE_NONE or strain <= eps_t0:
        d = 0.0
    elif strain >= eps_tu:
        d = 1.0
    elif material.damage_model == DAMAGE_MODEL_1:
        d = (1.0 / strain - 1.0 / eps_t0) / (1.0 / eps_tu - 1.0 / eps_t0)
    else:
        d = (strain - eps_t0) / (eps_tu - eps_t0)
    return wp.clamp(d, 0.0, 1.0)


@wp.func
def stiffness_ratio(d: wp.float32, material: MaterialParams):
    """E(D)/E0 of eq. (9) with alpha = 1 [-]."""
    return (1.0 - d) / (1.0 + pcw_beta(material) * d)


@wp.func
def damaged_stress(strain: wp.mat33, d: wp.float32, material: MaterialParams):
    """Isotropic elasticity scaled by E(D)/E0: (E(D)/E0) (lambda tr(eps) I + 2 mu eps) [Pa]."""
    identity = wp.identity(n=3, dtype=wp.float32)
    elastic = material.lame_lambda * wp.trace(strain) * identity + 2.0 * material.shear_modulus * strain
    return stiffness_ratio(d, material) * elastic


@wp.func
def upper_symmetric(a: wp.mat33):
    """The symmetric matrix of a's upper triangle: equal to a symmetric a, and six values where
    the compiler would otherwise hold nine (registers on a GPU)."""
    return wp.mat33(a[0, 0], a[0, 1], a[0, 2], a[0, 1], a[1, 1], a[1, 2], a[0, 2], a[1, 2], a[2, 2])


@wp.func
def symmetric_cauchy(pk1: wp.mat33, deformation_gradient: wp.mat33):
    """sigma = P F^T / J [Pa], symmetrised: with the corotational P it is tau V / J, symmetric but for
    rounding (:func:`corotational_stresses`)."""
    sigma = pk1 * wp.transpose(deformation_gradient)
    return (0.5 / wp.determinant(deformation_gradient)) * (sigma + wp.transpose(sigma))


@wp.func
def corotational_pk1(tau: wp.mat33, stretch_strain: wp.mat33, deformation_gradient: wp.mat33):
    """P = tau R [Pa] with R = V^-1 F (:func:`corotational_stresses`)."""
    v = wp.identity(n=3, dtype=wp.float32) + stretch_strain
    return tau * (wp.inverse(v) * deformation_gradient)


@wp.func
def corotational_stresses(stretch_strain: wp.mat33, deformation_gradient: wp.mat33, d: wp.float32,
                          material: MaterialParams):
    """(P, sigma) [Pa] of the corotational law (docs/theory.md, 'The objective stress'): the
    damaged isotropic law on the stretch strain V - I gives the rotated Kirchhoff stress
    ``tau = (E(D)/E0) (lambda tr(V - I) I + 2 mu (V - I))``, which commutes with V; then
    ``P = tau R`` with R = V^-1 F, and ``sigma = P F^T / J = tau V / J``, symmetric by
    construction (its rounding removed by symmetrising). It is hyperelastic, with the energy
    ``(lambda/2) tr(V - I)^2 + mu |V - I|^2`` scaled by E(D)/E0, so a rigid rotation is
    stress-free; where F has no rotation (the uniaxial bar) it is the paper's
    ``P = C : (sym F - I)``, ``sigma = P F^T / J``."""
    p = corotational_pk1(damaged_stress(stretch_strain, d, material), stretch_strain, deformation_gradient)
    return p, symmetric_cauchy(p, deformation_gradient)


@wp.func
def variational_factor(p: wp.mat33, sigma: wp.mat33, correction: wp.mat33, total_lagrangian: wp.int32):
    """The per-particle factor of the variational momentum form [Pa]: sigma L (updated-Lagrangian,
    current configuration) or P L (total-Lagrangian, reference configuration)."""
    factor = sigma * correction
    if total_lagrangian != 0:
        factor = p * correction
    return factor


@wp.kernel
def evaluate_damage_law(
    strains: wp.array(dtype=wp.float32),
    material: MaterialParams,
    # outputs
    damage_values: wp.array(dtype=wp.float32),
    stiffness_ratios: wp.array(dtype=wp.float32),
):
    """D(eps) and E(D(eps))/E0 at each strain: lets the host test the device functions."""
    tid = wp.tid()
    d = damage_from_strain(strains[tid], material)
    damage_values[tid] = d
    stiffness_ratios[tid] = stiffness_ratio(d, material)


@wp.struct
class NonlocalSums:
    """The damage loop's sums over the neighbours of one particle."""

    average: wp.float32
    """sum_j V_j eps_j W_ij (strain form) or sum_j V_j (eps_j / (1 + beta_j D_j))^2 W_ij (energy) [-]."""
    damageable_weight: wp.float32
    """sum_j V_j W_ij over the neighbours whose material can damage [-]."""
    excluded: wp.int32
    """Neighbours inside the support whose material cannot damage."""


@wp.func
def add_nonlocal_pair(
    sums: NonlocalSums,
    j: wp.int32,
    x_i: wp.vec3,
    beta_i: wp.float32,
    mode: wp.int32,
    positions: wp.array(dtype=wp.vec3),
    volumes: wp.array(dtype=wp.float32),
    equivalent_strain: wp.array(dtype=wp.float32),
    old_damage: wp.array(dtype=wp.float32),
    material_id: wp.array(dtype=wp.int32),
    kernel: KernelParams,
    materials: wp.array(dtype=MaterialParams),
):
    """``sums`` with neighbour j's terms added if j lies inside the support."""
    r = pair_distance(x_i - positions[j])
    if r < kernel.support_radius:
        damageable = True
        beta_j = beta_i
        if materials.shape[0] > 1:  # a one-material table skips the per-neighbour row load
            material_j = materials[material_id[j]]
            damageable = material_j.damage_model != DAMAGE_NONE
            beta_j = pcw_beta(material_j)
        if not damageable:
            sums.excluded += 1
        else:
            volume_j = volumes[j]
            w = cubic_spline(r, kernel)
            if mode == NONLOCAL_ENERGY:
                # Y_j / ((alpha + beta) E0 / 2), with D_j of the previous step
                scaled = equivalent_strain[j] / (1.0 + beta_j * old_damage[j])
                sums.average += volume_j * scaled * scaled * w
            else:
                sums.average += volume_j * equivalent_strain[j] * w
            sums.damageable_weight += volume_j * w  # used only where a neighbour was excluded
    return sums


@wp.func
def nonlocal_strain_from(sums: NonlocalSums, shepard_sum_i: wp.float32, beta_i: wp.float32, old_damage_i: wp.float32,
                         mode: wp.int32):
    """eps_bar_i [-] from the loop's sums (module docstring)."""
    average = wp.float32(0.0)
    if sums.excluded == 0:
        average = sums.average / shepard_sum_i
    else:
        average = sums.average / sums.damageable_weight
    if mode == NONLOCAL_ENERGY:
        # eq. (11) at equality, i's own D in (1 + beta D)^2: the strain whose Y is Y_bar_i
        average = (1.0 + beta_i * old_damage_i) * wp.sqrt(average)
    return average


@wp.func
def finish_damage_and_stress(
    i: wp.int32,
    average: wp.float32,
    material_i: MaterialParams,
    strain: wp.array(dtype=wp.mat33),
    deformation_gradient: wp.array(dtype=wp.mat33),
    old_damage: wp.array(dtype=wp.float32),
    damage_allowed: wp.array(dtype=wp.int32),
    correction: wp.array(dtype=wp.mat33),
    total_lagrangian: wp.int32,
    nonlocal_strain: wp.array(dtype=wp.float32),
    new_damage: wp.array(dtype=wp.float32),
    remaining_stiffness: wp.array(dtype=wp.float32),
    stress_pk1: wp.array(dtype=wp.mat33),
    stress_cauchy: wp.array(dtype=wp.mat33),
    stress_correction: wp.array(dtype=wp.mat33),
):
    """Particle i's damage, remaining stiffness and stresses from its non-local strain ``average``."""
    d = old_damage[i]
    if damage_allowed[i] != 0:
        d = wp.max(d, damage_from_strain(average, material_i))

    nonlocal_strain[i] = average
    new_damage[i] = d
    remaining_stiffness[i] = stiffness_ratio(d, material_i)
    # corotational_stresses, each stress stored as soon as it is formed: a store ends what must
    # stay live (registers on a GPU), since the compiler keeps the order of stores to arrays that
    # might alias
    e = upper_symmetric(strain[i])
    f = deformation_gradient[i]
    p = corotational_pk1(damaged_stress(e, d, material_i), e, f)
    stress_pk1[i] = p
    if total_lagrangian != 0:
        stress_correction[i] = p * correction[i]
    sigma = symmetric_cauchy(p, f)
    stress_cauchy[i] = sigma
    if total_lagrangian == 0:
        stress_correction[i] = sigma * correction[i]


def damage_kernel(walk: str):
    """The damage pass for the particles the neighbour table lists (TABLE_WALK) or for the
    others (GRID_WALK: a row that overflows the table, or every particle where there is none),
    through the hash grid, whose query state would cost the table loop registers for a rare
    case; a compile-time choice (kernels.momentum.variational_kernel)."""

    @wp.kernel
    def compute(
        neighbours: Neighbours,
        positions: wp.array(dtype=wp.vec3),
        volumes: wp.array(dtype=wp.float32),
        shepard_sum: wp.array(dtype=wp.float32),
        equivalent_strain: wp.array(dtype=wp.float32),
        strain: wp.array(dtype=wp.mat33),
        deformation_gradient: wp.array(dtype=wp.mat33),
        old_damage: wp.array(dtype=wp.float32),
        damage_allowed: wp.array(dtype=wp.int32),
        material_id: wp.array(dtype=wp.int32),
        correction: wp.array(dtype=wp.mat33),
        kernel: KernelParams,
        materials: wp.array(dtype=MaterialParams),
        nonlocal_average: wp.int32,
        total_lagrangian: wp.int32,
        # outputs
        nonlocal_strain: wp.array(dtype=wp.float32),
        new_damage: wp.array(dtype=wp.float32),
        remaining_stiffness: wp.array(dtype=wp.float32),
        stress_pk1: wp.array(dtype=wp.mat33),
        stress_cauchy: wp.array(dtype=wp.mat33),
        stress_correction: wp.array(dtype=wp.mat33),
    ):
        """Non-local strain eps_bar_i [-] by ``nonlocal_average`` (module docstring; the default
        ``sum_j V_j eps_j W_ij / S_i``), D_i = max(D_i_old, D(eps_bar_i)) with i's own material law,
        its remaining stiffness E(D_i)/E0_i of eq. (9) (what the momentum pass scales its pair terms by),
        the first Piola-Kirchhoff stress P_i (the paper's measure) and the symmetric Cauchy
        sigma_i = P F^T / J [Pa] of the corotational law (:func:`corotational_stresses`), and the
        per-particle factor of the variational momentum form [Pa]: sigma_i L_i (updated-Lagrangian:
        current configuration) or P_i L_i (total-Lagrangian: reference).

        Across phases the average runs over the neighbours whose material can damage, and is
        normalised by their own weight sum_j V_j W_ij: a stiff inclusion's near-zero strain would
        otherwise dilute the strain concentration that the matrix beside it carries, and an empty
        pore is no neighbour at all. Where every neighbour can damage (a one-material body) the
        normaliser is the Shepard sum S_i of the kinematics pass, the paper's normalised kernel.
        A particle whose material cannot damage keeps D = 0 and its local strain as eps_bar.
        In the energy form each neighbour's Y_j is scaled by its own (1 + beta_j D_j)^2. ``volumes``
        are V = m / rho of the state's densities (kinematics.compute_volumes).

        For the particles of this kernel's walk (:func:`damage_kernel`).
        """
        i = wp.tid()
        if listed_in_table(neighbours, i) != wp.static(walk == TABLE_WALK):
            return
        id_i = material_id[i]
        mode = nonlocal_average
        # scalars, not the material's row, live through the loop (registers on a GPU)
        beta_i = pcw_beta(materials[id_i])
        average = equivalent_strain[i]
        if mode != NONLOCAL_NONE and materials[id_i].damage_model != DAMAGE_NONE:
            x_i = positions[i]
            sums = NonlocalSums()
            if wp.static(walk == TABLE_WALK):
                for k in range(neighbours.count[i]):
                    j = neighbours.table[k, i]
                    sums = add_nonlocal_pair(sums, j, x_i, beta_i, mode, positions, volumes, equivalent_strain,
                                             old_damage, material_id, kernel, materials)
            else:
                query = wp.hash_grid_query(neighbours.grid, x_i, neighbours.query_radius)
                j = int(0)
                while wp.hash_grid_query_next(query, j):  # in the grid's order
                    sums = add_nonlocal_pair(sums, j, x_i, beta_i, mode, positions, volumes, equivalent_strain,
                                             old_damage, material_id, kernel, materials)
            average = nonlocal_strain_from(sums, shepard_sum[i], beta_i, old_damage[i], mode)
        finish_damage_and_stress(i, average, materials[id_i], strain, deformation_gradient, old_damage,
                                 damage_allowed, correction, total_lagrangian, nonlocal_strain, new_damage,
                                 remaining_stiffness, stress_pk1, stress_cauchy, stress_correction)

    return compute


update_damage_and_stress = damage_kernel(TABLE_WALK)
"""The damage pass for the particles the neighbour table lists."""
update_damage_and_stress_from_grid = damage_kernel(GRID_WALK)
"""The damage pass for the others, through the hash grid."""


@wp.kernel
def smooth_stress(
    neighbours: Neighbours,
    positions: wp.array(dtype=wp.vec3),
    masses: wp.array(dtype=wp.float32),
    densities: wp.array(dtype=wp.float32),
    shepard_sum: wp.array(dtype=wp.float32),
    local_pk1: wp.array(dtype=wp.mat33),
    local_cauchy: wp.array(dtype=wp.mat33),
    correction: wp.array(dtype=wp.mat33),
    kernel: KernelParams,
    total_lagrangian: wp.int32,
    # outputs
    stress_pk1: wp.array(dtype=wp.mat33),
    stress_cauchy: wp.array(dtype=wp.mat33),
    stress_correction: wp.array(dtype=wp.mat33),
):
    """Eq. (8b): each particle's stress replaced by its Shepard-normalised kernel average,
    ``sigma_i = sum_j V_j sigma_j W_ij / S_i`` (self included) [Pa], for the Cauchy stress and the
    first Piola-Kirchhoff stress alike, then the variational form's factor from the averaged
    stress (sigma_i L_i, or P_i L_i in the total-Lagrangian form). A separate pass because every
    sigma_j must be known before any average is formed."""
    i = wp.tid()
    x_i = positions[i]
    average_pk1 = wp.mat33(0.0)
    average_cauchy = wp.mat33(0.0)
    listed = neighbours.count[i]
    from_table = listed > 0 and listed <= neighbours.table.shape[0]
    query = wp.hash_grid_query(neighbours.grid, x_i, neighbours.query_radius)
    k = int(0)
    j = int(0)
    while True:  # the loop head of kernels/neighbours.py: the table's row, or the grid
        if from_table:
            if k == listed:
                break
            j = neighbours.table[k, i]
            k += 1
        elif not wp.hash_grid_query_next(query, j):
            break
        r = wp.length(x_i - positions[j])
        if r < kernel.support_radius:
            weight = (masses[j] / densities[j]) * cubic_spline(r, kernel)
            average_pk1 += weight * local_pk1[j]
            average_cauchy += weight * local_cauchy[j]
    p = average_pk1 / shepard_sum[i]
    sigma = average_cauchy / shepard_sum[i]
    stress_pk1[i] = p
    stress_cauchy[i] = sigma
    stress_correction[i] = variational_factor(p, sigma, correction[i], total_lagrangian)


@wp.kernel
def accumulate_dissipation(
    nonlocal_strain: wp.array(dtype=wp.float32),
    old_damage: wp.array(dtype=wp.float32),
    new_damage: wp.array(dtype=wp.float32),
    material_id: wp.array(dtype=wp.int32),
    materials: wp.array(dtype=MaterialParams),
    rest_volumes: wp.array(dtype=wp.float64),
    old_dissipation: wp.array(dtype=wp.float64),
    # outputs
    new_dissipation: wp.array(dtype=wp.float64),
):
    """Each particle's damage dissipation, the integral of V0 Y dD [J], one step further: eq. (10)'s
    energy release ``Y = (alpha + beta) E0 eps_bar^2 / (2 (1 + beta D)^2)`` at the step's end
    (the eps_bar and D that eq. (11) balanced at equality) times the step's increase of D. Over a
    complete failure of model 1 it sums to E0 eps_t0 eps_tu / 2 per unit volume, the area under
    the bilinear law (the rectangle rule's error falls with the increments)."""
    i = wp.tid()
    increase = new_damage[i] - old_damage[i]
    total = old_dissipation[i]
    if increase > 0.0:
        material = materials[material_id[i]]
        beta = pcw_beta(material)
        d = new_damage[i]
        eps = nonlocal_strain[i]
        release = (1.0 + beta) * material.youngs_modulus * eps * eps / (2.0 * (1.0 + beta * d) * (1.0 + beta * d))
        total += rest_volumes[i] * wp.float64(release) * wp.float64(increase)
    new_dissipation[i] = total
