"""Labels of a voxel image to materials: the phase table, its TOML file and the COx default.

A phase file (``docs/examples/cox_phases.toml`` is the default, commented)::

    [phases]                 # label -> material name; the void label (0) is left out
    1 = "clay"
    2 = "quartz"

    [materials.clay]         # the keys are the material flags of a scenario, without "--"
    youngs-modulus = 5e9
    poisson-ratio = 0.3
    density = 2350
    damage-model = "1"
    initial-failure-strain = 4e-4
    critical-failure-strain = 2e-3

    [materials.quartz]
    kind = "rigid"           # a rigid material takes only kind and density
    density = 2650

An elastic material (``kind = "elastic"``, the default) needs youngs-modulus, poisson-ratio and
density; it has no damage law (damage-model "none") unless damage-model is given, and then needs
both failure strains (the class defaults are the bar paper's, not a rock's). The materials are
numbered in the order of their tables. Errors are :class:`~warpsph.io.params.ParameterError` named
``phases.`` + the TOML key path (``phases.materials.clay.poisson-ratio``, ``phases.phases.7``).

The default :data:`COX_PHASES` is a choice for a synthetic COx-like specimen, not data
(docs/theory_specimens.md, 'Phase data of the clay rock'): the clay matrix's modulus is the least constrained number
(micromechanical
COx models use "a few GPa", Abou-Chakra Guery et al., IJSS 45, 2008; sweep 2-10 GPa); its density
2350 kg/m^3 is (1 - phi_m) 2700 + phi_m 1000 with a nano-porosity phi_m of 0.2-0.3; its tensile
strength E eps_t0 = 2 MPa sits in the 1-3 MPa of Brazilian tests on Opalinus Clay (Amann et al.,
Swiss J. Geosci. 110, 2017). Quartz and calcite are rigid (docs/theory_specimens.md, 'Closed forms: Eshelby's elastic
sphere': about 5% error on the
interface stress at a 5 GPa matrix) with their densities from the Carmichael (1989) table; their
elastic constants from the same table (quartz K = 37, G = 44 GPa; calcite K = 76.8, G = 32 GPa)
are :data:`QUARTZ_ELASTIC` and :data:`CALCITE_ELASTIC`.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from warpsph.io.flags import options
from warpsph.io.images import dense_codes
from warpsph.io.params import Material, ParameterError, read_toml

# TOML key (the flag without "--") -> option of a Material field, shared with the command line
_OPTIONS = {o.key: o for o in options(Material)}
_KEY_OF_FIELD = {o.dest: o.key for o in _OPTIONS.values()}
RIGID_KEYS = ("kind", "density")
ELASTIC_REQUIRED = ("youngs-modulus", "poisson-ratio", "density")
FAILURE_KEYS = ("initial-failure-strain", "critical-failure-strain")


def rigid_material(density: float) -> Material:
    """A rigid material of density [kg/m^3]; damage_model "none" so run records do not suggest one."""
    return Material(kind="rigid", density=float(density), damage_model="none")


CLAY = Material(kind="elastic", youngs_modulus=5.0e9, poisson_ratio=0.3, density=2350.0, damage_model="1",
                initial_failure_strain=4.0e-4, critical_failure_strain=2.0e-3)
QUARTZ_ELASTIC = Material(kind="elastic", youngs_modulus=94.5e9, poisson_ratio=0.074, density=2650.0,
                          damage_model="none")
CALCITE_ELASTIC = Material(kind="elastic", youngs_modulus=84.3e9, poisson_ratio=0.317, density=2710.0,
                           damage_model="none")


@dataclass(frozen=True)
class PhaseTable:
    """Which material each label of a voxel image is made of."""

    labels: dict[int, str]
    """label -> material name; the void label is not in it"""
    materials: dict[str, Material]
    """material name -> material, in the order the specimen numbers them (material_id)"""

    def __post_init__(self):
        for label, name in self.labels.items():
            if isinstance(label, bool) or not isinstance(label, (int, np.integer)):
                raise ParameterError("phases.phases", label, "integer labels")
            if name not in self.materials:
                raise ParameterError(f"phases.phases.{label}", name, "a material with a [materials.NAME] table "
                                     f"(have: {', '.join(self.materials) or 'none'})")
        used = set(self.labels.values())
        for name, material in self.materials.items():
            if name not in used:
                raise ParameterError(f"phases.materials.{name}", name, "used by a label of [phases] "
                                     "(a material with no label is likely a typo)")
            try:
                material.validate()
            except ParameterError as error:
                raise ParameterError(f"phases.materials.{name}.{_KEY_OF_FIELD.get(error.name, error.name)}",
                                     error.value, error.allowed)

    def check(self, labels_present, void_label: int = 0) -> None:
        """ParameterError unless every label present in an image, but the void label, has a material."""
        if isinstance(void_label, bool) or not isinstance(void_label, (int, np.integer)):
            raise ParameterError("void_label", void_label, "an integer label")
        if void_label in self.labels:
            raise ParameterError("void_label", void_label, f"a label with no material ([phases] maps it to "
                                 f"{self.labels[void_label]!r})")
        for label in sorted(int(v) for v in labels_present):
            if label != void_label and label not in self.labels:
                raise ParameterError("phases", label, f"a table with a material for every label of the image but the "
                                     f"void label {void_label} (the image has label {label}; the table maps "
                                     f"{', '.join(map(str, sorted(self.labels)))})")

    def material_of(self, label: int) -> Material:
        """The material of a label (KeyError for the void label or a label not in the table)."""
        return self.materials[self.labels[label]]

    def material_id(self, label: int) -> int:
        """The index of a label's material in :attr:`materials`."""
        return list(self.materials).index(self.labels[label])

    @property
    def rigid_labels(self) -> tuple[int, ...]:
        """The labels whose material is rigid, ascending."""
        return tuple(sorted(label for label in self.labels if self.material_of(label).rigid))

    def material_ids(self, image: np.ndarray, void_label: int = 0) -> np.ndarray:
        """Per voxel, the index of its material in :attr:`materials` (int32), -1 for void."""
        codes, values = dense_codes(np.asarray(image))
        self.check(values, void_label)
        ids = np.array([self.material_id(int(v)) if int(v) in self.labels else -1 for v in values], np.int32)
        return ids[codes]


COX_PHASES = PhaseTable(labels={1: "clay", 2: "quartz", 3: "calcite"},
                        materials={"clay": CLAY, "quartz": rigid_material(2650.0), "calcite": rigid_material(2710.0)})


def load_phases(path) -> PhaseTable:
    """The phase table of a TOML file (format in the module docstring)."""
    path = Path(path)
    data = read_toml(path, "phases")
    for key in data:
        if key not in ("phases", "materials"):
            raise ParameterError(f"phases.{key}", data[key], "absent: a phase file has only [phases] and "
                                 "[materials.NAME] tables")
    phases, tables = data.get("phases"), data.get("materials")
    if not isinstance(phases, dict) or not phases:
        raise ParameterError("phases.phases", phases, "a table of labels to material names (\"1\" = \"clay\")")
    if not isinstance(tables, dict) or not tables:
        raise ParameterError("phases.materials", tables, "[materials.NAME] tables, one for each material")
    labels = {}
    for key, name in phases.items():
        if not re.fullmatch(r"-?[0-9]+", key.strip()):
            raise ParameterError("phases.phases", key, "integer labels as keys (\"1\" = \"clay\")")
        if int(key) in labels:
            raise ParameterError("phases.phases", key, f"each label once (label {int(key)} is given twice)")
        if not isinstance(name, str):
            raise ParameterError(f"phases.phases.{key}", name, "a material name (a string)")
        labels[int(key)] = name
    materials = {}
    for name, table in tables.items():
        if not isinstance(table, dict):
            raise ParameterError(f"phases.materials.{name}", table, "a table of material keys")
        materials[name] = _material(name, table)
    return PhaseTable(labels=labels, materials=materials)


def _material(name: str, table: dict) -> Material:
    """One [materials.NAME] table as a validated Material."""
    where = f"phases.materials.{name}"
    values = {key: _value(f"{where}.{key}", key, value) for key, value in table.items()}
    kind = values.get("kind", "elastic")
    if kind == "rigid":
        for key in values:
            if key not in RIGID_KEYS:
                raise ParameterError(f"{where}.{key}", values[key], "absent on a rigid material (it takes only kind "
                                     "and density)")
        if "density" not in values:
            raise ParameterError(f"{where}.density", None, "given for a rigid material")
        material = rigid_material(values["density"])
    else:
        for key in ELASTIC_REQUIRED:
            if key not in values:
                raise ParameterError(f"{where}.{key}", None, "given for an elastic material")
        damage = values.setdefault("damage-model", "none")
        for key in FAILURE_KEYS:
            if damage == "none" and key in values:
                raise ParameterError(f"{where}.{key}", values[key], "absent unless damage-model is 1 or 2")
            if damage != "none" and key not in values:
                raise ParameterError(f"{where}.{key}", None, f"given with damage-model {damage}")
        material = Material(**{_OPTIONS[key].dest: value for key, value in values.items()})
    try:
        material.validate()
    except ParameterError as error:
        raise ParameterError(f"{where}.{_KEY_OF_FIELD.get(error.name, error.name)}", error.value, error.allowed)
    return material


def _value(where: str, key: str, value):
    """A TOML value checked against its Material option's type and choices."""
    option = _OPTIONS.get(key)
    if option is None:
        raise ParameterError(where, value, f"a material key: one of {', '.join(_OPTIONS)}")
    if option.kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ParameterError(where, value, "a finite number")
        return float(value)
    if key == "damage-model" and isinstance(value, int) and not isinstance(value, bool):
        value = str(value)  # damage-model = 1 means "1", as in a scenario's --config file
    if not isinstance(value, str) or (option.choices and value not in option.choices):
        raise ParameterError(where, value, f"one of {', '.join(option.choices)}")
    return value
