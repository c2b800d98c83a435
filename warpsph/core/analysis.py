"""Measured quantities of a bar run, defined once for the studies, the report and the tests.

Every function takes plain arrays (a run's profile, centre history, energy series and its
parameters), so the same definitions serve a finished run on disk (:func:`load_run`) and an
in-memory run in the test suite.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

WIDTH_FRACTION = 0.5
"""The damaged zone's width is the length of bar where the section damage exceeds this fraction
of its peak (docs/theory_bar_problem.md, 'What a 1D prototype of the pipeline showed' uses the same measure)."""
WIDTH_THRESHOLD = 1.0e-3
"""Second width measure: the length of bar where the section damage exceeds this value."""
PAPER_PEAK_DAMAGE = 0.28
"""The peak damage the paper's Fig. 4 reports for its densest bar."""
FRONT_CLEARANCE = 0.2
"""Regions compared with the exact solution stay this fraction of L (20 mm) clear of a wave
front: the viscosity and the dispersion of the scheme smear a step over about +-15 mm (the
elastic bar at N = 151 is still 18% off its plateau 7 mm behind the nominal front)."""
PEAK_PROMINENCE = 0.05
"""A damage peak (:func:`damage_peaks`) is a local maximum of the station damage profile whose
topographic prominence exceeds this: a bump of a few hundredths on the flank of the central zone
is the front's ripple, not a second zone."""
PLATEAU_TOLERANCE = 1.0e-6
"""Station damage values within this of each other are equal for :func:`damage_peaks` (a zone
saturated at D = 1 over several stations is one plateau, hence one peak)."""


@dataclass
class BarRun:
    """One bar run as arrays, SI units."""

    profile: dict[str, np.ndarray]
    """x, damage, u_x, v_x, strain_xx, stress_xx per station at the end time."""
    centre: dict[str, np.ndarray]
    """t, strain_xx, stress_xx, damage of the centre station at every step."""
    energy: dict[str, np.ndarray]
    """t, external_work, kinetic, elastic, dissipated [J]."""
    parameters: dict
    """run.json's parameters (material, numerics, velocity, end_time, ...)."""
    derived: dict
    """run.json's derived values (wave_speed, support_radius, spacing, ...)."""
    moments: dict = field(default_factory=dict)
    """Profiles (profile.csv's columns) recorded during the run, by name: 'at_0.28', the moment
    the centre's D first reached 0.28, 'at_time', a --profile-at time, and 'at_damage', the
    moment of --profile-at-damage; with their times [s] under 'time'."""

    @property
    def half_length(self) -> float:
        return 0.5 * self.parameters["length"]

    @property
    def wave_speed(self) -> float:
        return self.derived["wave_speed"]

    @property
    def velocity(self) -> float:
        return self.parameters["velocity"]

    @property
    def material(self) -> dict:
        return self.parameters["material"]


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    data = np.genfromtxt(path, delimiter=",", names=True)
    return {name: np.atleast_1d(np.asarray(data[name], dtype=np.float64)) for name in data.dtype.names}


def load_run(run_dir: Path) -> BarRun:
    """A finished bar run from its output directory."""
    run_dir = Path(run_dir)
    record = json.loads((run_dir / "run.json").read_text())
    moments = {}
    for name in ("at_0.28", "at_time", "at_damage"):
        if record.get(name) and (run_dir / f"profile_{name}.csv").is_file():
            moments[name] = {**_read_csv(run_dir / f"profile_{name}.csv"), "time": record[name]["time"]}
    return BarRun(profile=_read_csv(run_dir / "profile.csv"), centre=_read_csv(run_dir / "centre.csv"),
                  energy=_read_csv(run_dir / "energy.csv"), parameters=record["parameters"],
                  derived=record["derived"], moments=moments)


def zone_width(x: np.ndarray, damage: np.ndarray, threshold: float) -> float:
    """Length of bar [m] where the section damage exceeds threshold, with D linear between
    stations (so the measure is not quantised by dx)."""
    if x.shape[0] < 2 or not np.any(damage > threshold):
        return 0.0
    lo, hi = damage[:-1], damage[1:]
    dx = np.diff(x)
    above_lo, above_hi = lo > threshold, hi > threshold
    length = np.where(above_lo & above_hi, dx, 0.0)
    crossing = above_lo != above_hi
    top, bottom = np.maximum(lo, hi), np.minimum(lo, hi)
    with np.errstate(invalid="ignore", divide="ignore"):
        length = np.where(crossing, dx * (top - threshold) / (top - bottom), length)
    return float(length.sum())


def damage_summary(x: np.ndarray, damage: np.ndarray) -> dict:
    """Peak damage, its position (middle of the stations at the peak) and both zone widths [m]."""
    peak = float(damage.max())
    at_peak = damage >= peak * (1.0 - 1e-6)  # D saturates at 1 over several stations: take their middle
    return {
        "peak_damage": peak,
        "peak_x": float(x[at_peak].mean()),
        "width_half_peak": zone_width(x, damage, WIDTH_FRACTION * peak) if peak > 0.0 else 0.0,
        "width_above_1e-3": zone_width(x, damage, WIDTH_THRESHOLD),
    }


def damage_peaks(x: np.ndarray, damage: np.ndarray, prominence: float = PEAK_PROMINENCE) -> dict:
    """The damage peaks along the bar: local maxima of the station profile whose topographic
    prominence exceeds ``prominence``.

    Consecutive stations whose values lie within PLATEAU_TOLERANCE of each other form one plateau
    (one peak at most, at the middle of its first and last station, with the plateau's largest
    value). A local maximum is a plateau (or station) higher than both its neighbours; the first
    and last stations of the profile are never peaks (as in scipy.signal.find_peaks), since a
    maximum there has no lower neighbour on one side. Its prominence is its height above the
    higher of the two minima between it and the nearest higher point on each side, a side with no
    higher point taking the minimum down to the profile's end ("higher" meaning by more than the
    tolerance on the right, and equal within it or more on the left, so that of two equal maxima
    with a dip between them only the leftmost can stand on the full height). Stations may come in any order (they are
    sorted by x).

    Returns ``peak_count``, ``largest_peak_x`` [m] (the highest peak's position; of peaks equal
    in height within the tolerance, the one nearest x = 0, then the one at lower x; None without
    a peak), ``peaks_x`` [m] and ``peaks_damage``, both in x order."""
    x = np.asarray(x, dtype=np.float64)
    damage = np.asarray(damage, dtype=np.float64)
    order = np.argsort(x, kind="stable")
    x, damage = x[order], damage[order]
    none = {"peak_count": 0, "largest_peak_x": None, "peaks_x": [], "peaks_damage": []}
    if damage.size < 3 or not damage.max() > 0.0:
        return none
    # runs of consecutive stations whose values all lie within the tolerance of each other:
    # (first station, last station, largest value)
    runs = []
    first, lo, hi = 0, damage[0], damage[0]
    for i in range(1, damage.size):
        if max(hi, damage[i]) - min(lo, damage[i]) > PLATEAU_TOLERANCE:
            runs.append((first, i - 1, hi))
            first, lo, hi = i, damage[i], damage[i]
        else:
            lo, hi = min(lo, damage[i]), max(hi, damage[i])
    runs.append((first, damage.size - 1, hi))
    starts, ends, h = (np.asarray(column) for column in zip(*runs))
    peaks_x, peaks_d = [], []
    for k in range(1, h.size - 1):
        if not (h[k] > h[k - 1] and h[k] > h[k + 1]):
            continue
        # two equal maxima with a shallow dip between them are one zone: an equal point counts as
        # higher on the left, so only the leftmost of equal peaks keeps the prominence to the ends
        left = np.flatnonzero(h[:k] >= h[k] - PLATEAU_TOLERANCE)
        right = k + 1 + np.flatnonzero(h[k + 1:] > h[k] + PLATEAU_TOLERANCE)
        left_min = h[(left[-1] if left.size else 0): k + 1].min()
        right_min = h[k: (right[0] + 1 if right.size else h.size)].min()
        if h[k] - max(left_min, right_min) > prominence:
            peaks_x.append(float(0.5 * (x[starts[k]] + x[ends[k]])))
            peaks_d.append(float(h[k]))
    if not peaks_x:
        return none
    top = max(peaks_d)
    candidates = [j for j, d in enumerate(peaks_d) if d >= top - PLATEAU_TOLERANCE]
    best = min(candidates, key=lambda j: (abs(peaks_x[j]), peaks_x[j]))
    return {"peak_count": len(peaks_x), "largest_peak_x": peaks_x[best], "peaks_x": peaks_x,
            "peaks_damage": peaks_d}


def bilinear_stress(strain, youngs_modulus: float, eps_t0: float, eps_tu: float) -> np.ndarray:
    """The stress-strain law both damage models give on monotonic loading (docs/theory.md, 'The damage law and its
    closed forms') [Pa]."""
    strain = np.asarray(strain, dtype=np.float64)
    soft = youngs_modulus * eps_t0 * (eps_tu - strain) / (eps_tu - eps_t0)
    return np.where(strain <= eps_t0, youngs_modulus * strain, np.clip(soft, 0.0, None))


def softening_deviation(run: BarRun) -> float | None:
    """Largest |P - bilinear(eps)| / (E0 eps_t0) of the centre station on the softening branch,
    while it loads (strain at its running maximum); None if the branch is never reached."""
    m = run.material
    e0, eps_t0, eps_tu = m["youngs_modulus"], m["initial_failure_strain"], m["critical_failure_strain"]
    strain, stress = run.centre["strain_xx"], run.centre["stress_xx"]
    loading = strain >= np.maximum.accumulate(strain) * (1.0 - 1e-6)
    branch = loading & (strain > eps_t0) & (strain < eps_tu)
    if not branch.any():
        return None
    deviation = np.abs(stress[branch] - bilinear_stress(strain[branch], e0, eps_t0, eps_tu))
    return float(deviation.max() / (e0 * eps_t0))


def crossing_time(t: np.ndarray, values: np.ndarray, level: float) -> float | None:
    """First time [s] the history reaches level, interpolated between samples; None if never."""
    above = np.flatnonzero(values >= level)
    if above.size == 0:
        return None
    k = int(above[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - values[k - 1]) / (values[k] - values[k - 1]) * (t[k] - t[k - 1]))


def exact_solution_errors(run: BarRun) -> dict:
    """Errors against the exact solution of docs/theory_bar_problem.md, 'The 1D bar and its exact solution' at the end time,
    away from the fronts
    (FRONT_CLEARANCE), the damaged zone and the grip (3 support radii), for L/c < t < 2L/c.

    Outer region (one wave passed): strain eps0, stress sigma0, speed v. Inner region (the two
    waves met): an elastic bar has strain 2 eps0, stress 2 sigma0, speed 0; a broken bar has
    stress 0 and speed 2v. Strain and stress errors are relative to eps0 and sigma0, speed
    errors relative to v. NaN where a region is empty. A broken bar's inner region also gets
    ``inner_stress_mean``, the signed mean stress there over sigma0 (its rebound)."""
    x, t = run.profile["x"], run.parameters["end_time"]
    big_l, c, v = run.half_length, run.wave_speed, run.velocity
    m = run.material
    eps0 = v / c
    sigma0 = m["density"] * c * v
    clear = 3.0 * run.derived["support_radius"]
    grip = big_l - (run.derived["driven_layers_each_end"] * run.derived["spacing"] + clear)
    front = c * (t - big_l / c)  # the reflected fronts (elastic) or unloading fronts (broken) run out from x = 0
    ax = np.abs(x)
    front_clear = FRONT_CLEARANCE * big_l
    outer = (ax > front + front_clear) & (ax < grip)
    damage = run.profile["damage"]
    damaged = ax[damage > WIDTH_THRESHOLD]
    zone_edge = float(damaged.max()) if damaged.size else 0.0
    inner = (ax > zone_edge + clear) & (ax < front - front_clear)
    broken = bool(damage.max() >= 1.0 - 1e-6)

    def err(values, mask, target, scale):
        return float(np.max(np.abs(values[mask] - target)) / scale) if mask.any() else float("nan")

    speed = np.abs(run.profile["v_x"])
    out = {
        "outer_strain_error": err(run.profile["strain_xx"], outer, eps0, eps0),
        "outer_stress_error": err(run.profile["stress_xx"], outer, sigma0, sigma0),
        "outer_velocity_error": err(speed, outer, v, v),
        "inner_stress_error": err(run.profile["stress_xx"], inner, 0.0 if broken else 2 * sigma0, sigma0),
        "inner_velocity_error": err(speed, inner, 2 * v if broken else 0.0, v),
        "inner_region": [float(zone_edge + clear), float(front - front_clear)],
        "outer_region": [float(front + front_clear), float(grip)],
        "broken": broken,
    }
    if not broken:
        out["inner_strain_error"] = err(run.profile["strain_xx"], inner, 2 * eps0, eps0)
    else:  # the released bar's rebound into compression (exact: 0), signed
        out["inner_stress_mean"] = (float(np.mean(run.profile["stress_xx"][inner]) / sigma0) if inner.any()
                                    else float("nan"))
    return out


def strain_integral_ratio(run: BarRun) -> float:
    """(sum of station strain * dx) / (2 v t): 1 for a bar whose elongation the strain field holds
    (always true of the ends: they moved apart by 2 v t). A crack's opening is a jump the
    corrected gradient sees only over the particles around it, so a broken bar reads lower."""
    x, t = run.profile["x"], run.parameters["end_time"]
    dx = float(x[1] - x[0])
    return float(run.profile["strain_xx"].sum() * dx / (2.0 * run.velocity * t))


def measure(run: BarRun) -> dict:
    """Every quantity of the studies' summaries for one run: at the end time, and the zone's widths
    and peaks also at the moment the centre's D first reached 0.28 (keys ending '_at_0.28'; NaN
    and None if it never did)."""
    summary = damage_summary(run.profile["x"], run.profile["damage"])
    peaks = damage_peaks(run.profile["x"], run.profile["damage"])
    summary["peak_count"], summary["largest_peak_x"] = peaks["peak_count"], peaks["largest_peak_x"]
    at = run.moments.get("at_0.28")
    at_summary = damage_summary(at["x"], at["damage"]) if at is not None else {}
    at_peaks = damage_peaks(at["x"], at["damage"]) if at is not None else {}
    for key in ("width_half_peak", "width_above_1e-3", "peak_damage"):
        summary[f"{key}_at_0.28"] = at_summary.get(key, float("nan"))
    summary["peak_count_at_0.28"] = at_peaks.get("peak_count")
    summary["largest_peak_x_at_0.28"] = at_peaks.get("largest_peak_x")
    summary["centre_final_damage"] = float(run.centre["damage"][-1])
    summary["centre_time_to_0.28"] = crossing_time(run.centre["t"], run.centre["damage"], PAPER_PEAK_DAMAGE)
    summary["softening_deviation"] = softening_deviation(run)
    summary.update({k: v for k, v in exact_solution_errors(run).items() if not isinstance(v, list)})
    summary["strain_integral_ratio"] = strain_integral_ratio(run)
    e = run.energy
    summary["external_work"] = float(e["external_work"][-1])
    summary["dissipated_fraction"] = float(e["dissipated"][-1] / e["external_work"][-1]) if e["external_work"][-1] else 0.0
    return summary


def relative_spread(values) -> float:
    """Largest |value - mean| / mean: the mesh-independence measure of the studies. NaN where it
    means nothing: a value is missing (NaN: a moment never reached) or the mean is not positive
    (no damaged zone), so that no verdict can be drawn from it."""
    values = np.asarray(values, dtype=np.float64)
    mean = values.mean()
    if not np.all(np.isfinite(values)) or not mean > 0:
        return float("nan")
    return float(np.max(np.abs(values - mean)) / mean)


def linear_fit(h, widths) -> tuple[float, float]:
    """Least-squares width = a + b h: returns (a [m], b [-])."""
    b, a = np.polyfit(np.asarray(h, dtype=np.float64), np.asarray(widths, dtype=np.float64), 1)
    return float(a), float(b)


def equal_stiffness_damage(damage_model1: float, eps_t0: float, eps_tu: float) -> float:
    """Model 2's D at which its E(D)/E0 of eq. (9) equals model 1's at D1 [-]: with alpha = 1,
    1 - D1 = (1 - D2) / (1 + beta D2), beta = eps_tu / eps_t0 - 1. Both models give one E(D(eps)),
    so in a run with the strain average the two reach it at one moment: model 2's profile at
    this level is model 1's moment of D1 without a run of model 1 (0.1248 for 0.28 at 0.022, 0.060)."""
    stiffness = 1.0 - damage_model1
    beta = eps_tu / eps_t0 - 1.0
    return (1.0 - stiffness) / (1.0 + beta * stiffness)


def compare_models(model1: BarRun, model2: BarRun) -> dict:
    """Model 1 against model 2 on the same bar and load (the paper's Fig. 6 claims).

    - centre stress histories: max |P1 - P2| / (E0 eps_t0) over every step;
    - profiles outside the damaged zone (both models' D = 0, 3 supports clear of any damage):
      max |u1 - u2| / max |u1| and max |P1 - P2| / sigma0;
    - damage: the stations where 0 < D1 < 1, the number where D2 >= D1 there, and both widths
      where D > 0.5 (the paper's 'lower peak')."""
    m = model1.material
    scale = m["youngs_modulus"] * m["initial_failure_strain"]
    n = min(model1.centre["stress_xx"].shape[0], model2.centre["stress_xx"].shape[0])
    stress_gap = np.abs(model1.centre["stress_xx"][:n] - model2.centre["stress_xx"][:n]).max() / scale
    x = model1.profile["x"]
    d1, d2 = model1.profile["damage"], model2.profile["damage"]
    damaged = np.abs(x[(d1 > 0) | (d2 > 0)])
    edge = float(damaged.max()) if damaged.size else 0.0
    outside = np.abs(x) > edge + 3.0 * model1.derived["support_radius"]
    sigma0 = m["density"] * model1.wave_speed * model1.velocity
    u1, u2 = model1.profile["u_x"], model2.profile["u_x"]
    between = (d1 > 1e-6) & (d1 < 1.0 - 1e-6)
    return {
        "centre_stress_gap": float(stress_gap),
        "outside_displacement_gap": float(np.abs(u1 - u2)[outside].max() / np.abs(u1).max()) if outside.any() else float("nan"),
        "outside_stress_gap": float(np.abs(model1.profile["stress_xx"] - model2.profile["stress_xx"])[outside].max()
                                    / sigma0) if outside.any() else float("nan"),
        "partially_damaged_stations": int(between.sum()),
        "stations_where_model2_not_lower": int(np.count_nonzero(d2[between] >= d1[between])),
        "peak_model1": float(d1.max()),
        "peak_model2": float(d2.max()),
        "width_above_half_model1": zone_width(x, d1, 0.5),
        "width_above_half_model2": zone_width(x, d2, 0.5),
    }
