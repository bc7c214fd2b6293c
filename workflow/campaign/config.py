"""The campaign configuration (``experiments.yaml``): a pydantic schema and run resolution.

Units are SI throughout (m, s, kg, Pa); angles are given in degrees in the file (``*_deg``).
A run is fully described by a :class:`RunSpec`: the base model with the preset's overrides,
one tool, one soil model and one speed. Errors name the file, the key path, the value and
what is allowed.
"""
import copy
import hashlib
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, Optional, Union

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

BUILTIN_TEMPLATES = ("sphere", "pair", "triangle", "tetrahedron")
PositiveFloat = Annotated[float, Field(gt=0)]
NonNegFloat = Annotated[float, Field(ge=0)]


class CommandError(Exception):
    """A user error of a verb (a bad option, a missing result): the command line prints it as
    ``error: ...`` and exits with status 2, as for a :class:`ConfigError`."""


class ConfigError(ValueError):
    """A configuration file is invalid; the message names file, key path and allowed values."""


UNITS = tomllib.loads(Path(__file__).with_name("units.toml").read_text())


def field_units(cls, name):
    """The units of field ``name`` of schema class ``cls`` (:data:`UNITS`), or None."""
    for klass in cls.__mro__:
        unit = UNITS.get(klass.__name__, {}).get(name)
        if unit is not None:
            return unit
    return None


def _schema_units(schema, cls):
    """The JSON schema of ``cls`` with each property's ``units``."""
    for name, prop in schema.get("properties", {}).items():
        unit = field_units(cls, name)
        if unit is not None:
            prop["units"] = unit


def parameter_table(model, prefix=""):
    """``[(key path, value, units)]`` of every leaf of a schema instance ``model`` (nested
    blocks walked, lists and dicts as values; units None where the table has none)."""
    rows = []
    for name in type(model).model_fields:
        value = getattr(model, name)
        path = f"{prefix}{name}"
        if isinstance(value, BaseModel):
            rows.extend(parameter_table(value, f"{path}."))
        else:
            if isinstance(value, dict):
                value = {k: v.model_dump(mode="json") if isinstance(v, BaseModel) else v
                         for k, v in value.items()}
            rows.append((path, value, field_units(type(model), name)))
    return rows


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, json_schema_extra=_schema_units)


class BinSize(Strict):
    length: PositiveFloat = 2.0
    width: PositiveFloat = 1.0
    height: PositiveFloat = 1.0


class Template(Strict):
    """A clump shape: member radii and centres in relative units (scaled to equal volume)."""

    radii: list[PositiveFloat]
    centers: list[tuple[float, float, float]]

    @model_validator(mode="after")
    def _same_length(self):
        if len(self.radii) != len(self.centers) or not self.radii:
            raise ValueError("a template needs one centre per radius (at least one)")
        return self


class UniformSizes(Strict):
    """Radii uniform by number in [``radius_min``, ``radius_max``] of the particles (the
    default when ``size_distribution`` is absent)."""

    kind: Literal["uniform"]


class LogNormalSizes(Strict):
    """ln r normal: ``median`` radius [m] of the ``basis`` distribution (by mass, as a soil's
    grading is measured, or by number), ``sigma`` the standard deviation of ln r [-] (the
    geometric standard deviation is exp(sigma)), truncated to [``radius_min``,
    ``radius_max``] [m], by default ``median exp(-+3 sigma)`` (the 0.13 % tails cut)."""

    kind: Literal["lognormal"]
    median: PositiveFloat
    sigma: Annotated[float, Field(gt=0, le=1.5)]
    basis: Literal["mass", "number"] = "mass"
    radius_min: Optional[PositiveFloat] = None
    radius_max: Optional[PositiveFloat] = None

    def bounds(self):
        """``(radius_min, radius_max)`` [m], the defaults filled in."""
        spread = math.exp(3.0 * self.sigma)
        lo = self.median / spread if self.radius_min is None else self.radius_min
        hi = self.median * spread if self.radius_max is None else self.radius_max
        return lo, hi

    @model_validator(mode="after")
    def _bounds_around_median(self):
        lo, hi = self.bounds()
        if not lo < self.median < hi:
            raise ValueError(f"the truncation bounds must bracket the median: need radius_min "
                             f"{lo:g} < median {self.median:g} < radius_max {hi:g}")
        return self


class SieveSizes(Strict):
    """A grading curve: ``passing[i]``, the fraction (by ``basis``: mass, as sieves weigh it,
    or number) of particles of radius <= ``radii[i]`` [m]; interpolated linearly in ln r."""

    kind: Literal["sieve"]
    radii: Annotated[list[PositiveFloat], Field(min_length=2)]
    passing: list[Annotated[float, Field(ge=0, le=1)]]
    basis: Literal["mass", "number"] = "mass"

    @field_validator("radii")
    @classmethod
    def _increasing_radii(cls, v):
        if any(b <= a for a, b in zip(v, v[1:])):
            raise ValueError(f"radii must be strictly increasing, got {v}")
        return v

    @field_validator("passing")
    @classmethod
    def _rising_to_one(cls, v):
        if any(b < a for a, b in zip(v, v[1:])):
            raise ValueError(f"passing fractions must not decrease, got {v}")
        if not v or v[0] != 0.0 or v[-1] != 1.0:
            raise ValueError(f"passing fractions must start at 0 (the smallest radius) and "
                             f"reach 1 (the largest), got {v}")
        return v

    @model_validator(mode="after")
    def _one_fraction_per_radius(self):
        if len(self.passing) != len(self.radii):
            raise ValueError(f"need one passing fraction per radius: {len(self.radii)} radii, "
                             f"{len(self.passing)} fractions")
        return self


SizeDistribution = Annotated[Union[UniformSizes, LogNormalSizes, SieveSizes],
                             Field(discriminator="kind")]


class Particles(Strict):
    count: Annotated[int, Field(ge=1)] = 20000
    # the bounds of the uniform distribution; the other kinds of size_distribution carry
    # their own (a radius is that of the sphere of equal volume a clump replaces)
    radius_min: PositiveFloat = 0.020
    radius_max: PositiveFloat = 0.024
    density: PositiveFloat = 2600.0
    ratios: dict[str, NonNegFloat] = {"pair": 0.05, "triangle": 0.90, "tetrahedron": 0.05}
    templates: dict[str, Template] = {}
    mass_rule: Literal["union", "yade"] = "union"
    # particle_size extension: radii x size_scale and count / size_scale^3 (the same solid
    # volume in finer or coarser clumps); None: the radii as given
    size_scale: Optional[Annotated[float, Field(gt=0.2, le=2.0)]] = None
    # the radius distribution (uniform, lognormal, sieve); None: uniform in [radius_min,
    # radius_max], the draws of the study's generator
    size_distribution: Optional[SizeDistribution] = None

    def radius_bounds(self):
        """``(smallest, largest)`` radius [m] of the size distribution, before ``size_scale``."""
        d = self.size_distribution
        if isinstance(d, LogNormalSizes):
            return d.bounds()
        if isinstance(d, SieveSizes):
            return d.radii[0], d.radii[-1]
        return self.radius_min, self.radius_max

    def scaled(self):
        """``(count, smallest radius, largest radius)`` after ``size_scale``."""
        s = self.size_scale or 1.0
        r_min, r_max = self.radius_bounds()
        return max(1, int(round(self.count / s**3))), s * r_min, s * r_max

    @model_validator(mode="after")
    def _check(self):
        if self.radius_min > self.radius_max:
            raise ValueError(f"radius_min {self.radius_min} > radius_max {self.radius_max}")
        total = sum(self.ratios.values())
        if not math.isclose(total, 1.0, abs_tol=1e-9):
            raise ValueError(f"ratios must sum to 1, they sum to {total:g}")
        known = set(BUILTIN_TEMPLATES) | set(self.templates)
        unknown = sorted(set(self.ratios) - known)
        if unknown:
            raise ValueError(f"unknown clump templates {unknown}; allowed: {sorted(known)}")
        return self


class Contact(Strict):
    """Soil contact parameters (Table 1 of the study)."""

    young: PositiveFloat = 2.0e5
    poisson: NonNegFloat = 0.4  # Yade's ks/kn
    friction_angle_deg: Annotated[float, Field(ge=0, lt=90)] = 30.0
    eta_roll: float = 0.001
    eta_twist: float = -1.0
    rolling_on_frictional: bool = True  # the study lists etaRoll for both models
    # contact_damping extension: critical damping ratio of contact dashpots in the tool pass
    # (engine/viscous.py); None: none, as in the study's Yade models
    viscous_damping: Optional[Annotated[float, Field(ge=0, lt=1)]] = None


class WallMaterial(Strict):
    """The material of the bin's walls or of the tool; ``friction_angle_deg`` against the soil
    is the smaller of it and the soil's (the soil-metal friction delta of a steel tool)."""

    young: PositiveFloat = 2.0e5
    poisson: NonNegFloat = 0.4
    friction_angle_deg: Annotated[float, Field(ge=0, lt=90)] = 30.0
    # tool_adhesion extension: adhesion of the soil to the surface in the tool pass [Pa]
    # (engine/contact/adhesion.py): a soil sphere of radius R touching it is bonded with
    # adhesion_normal R^2 in tension and adhesion_shear R^2 + Fn tan(delta) in shear, fragile
    # unless adhesion_fragile is false, re-formed on every new contact; None: none, as in the
    # study's Yade models
    adhesion_normal: Optional[NonNegFloat] = None
    adhesion_shear: Optional[NonNegFloat] = None
    # False: the bonds slide at their cap instead of breaking (Yade's fragile=False, a
    # Mohr-Coulomb interface); None: fragile
    adhesion_fragile: Optional[bool] = None


class Settling(Strict):
    damping: Annotated[float, Field(ge=0, lt=1)] = 0.8
    unbalanced_force: PositiveFloat = 0.001
    max_steps: Annotated[int, Field(ge=1)] = 200_000
    check_every: Annotated[int, Field(ge=1)] = 500
    # bed_density extension: the soil's friction angle while the bed settles (a lower value
    # gives a denser, heavier packing); None: the contact friction angle
    deposition_friction_deg: Optional[Annotated[float, Field(ge=0, lt=90)]] = None


FRAME_FIELDS = ("velocity", "angular_velocity", "coordination")


class Frames(Strict):
    """Frames of a pass (``recording.frames``; off when absent): every ``interval`` [s] of
    simulated time (rounded to whole sampling intervals; the first frame is the placed bed at
    the start of the pass) the pose of every clump (position and orientation quaternion,
    float32) and the tool's origin, with ``fields`` beside them; ``region`` ``[x0, x1, y0, y1,
    z0, z1]`` [m] keeps the clumps whose centre lies in that box when the pass starts."""

    interval: PositiveFloat
    region: Optional[tuple[float, float, float, float, float, float]] = None
    fields: list[Literal[FRAME_FIELDS]] = ["velocity", "coordination"]

    @field_validator("region")
    @classmethod
    def _ordered(cls, region):
        if region is not None and not all(region[2 * i] < region[2 * i + 1] for i in range(3)):
            raise ValueError(f"region {list(region)}: need x0 < x1, y0 < y1, z0 < z1 [m]")
        return region


class Recording(Strict):
    sample_interval: PositiveFloat = 0.005  # s
    run_in: NonNegFloat = 0.3  # m of travel before the steady window
    end_margin: NonNegFloat = 0.1  # m of travel after it
    front_clearance: NonNegFloat = 0.05  # m between the bin's start wall and the tool
    sections: list[Annotated[float, Field(gt=0, lt=1)]] = [0.35, 0.5, 0.65]  # x / length
    frames: Optional[Frames] = None


class Base(Strict):
    """The base model; every preset overrides parts of it."""

    bin: BinSize = BinSize()
    particles: Particles = Particles()
    contact: Contact = Contact()
    walls: WallMaterial = WallMaterial()
    tool_material: WallMaterial = WallMaterial()
    settling: Settling = Settling()
    recording: Recording = Recording()
    depth: PositiveFloat = 0.15
    # dt = timestep_factor x P-wave time step; above about 1 the integration is unstable,
    # which the runner detects and reports (values up to 5 are accepted for such studies)
    timestep_factor: Annotated[float, Field(gt=0, le=5)] = 0.1
    seed: Annotated[int, Field(ge=0)] = 1
    # replicate beds of a campaign: every condition runs on K beds settled from the seeds
    # seed, seed + 1, ..., seed + K - 1; a campaign count, not a parameter of one run (it is
    # left out of the run identity, so a run of replicate 0 is the run of K = 1)
    replicates: Annotated[int, Field(ge=1, le=100)] = 1


class SweepTool(Strict):
    type: Literal["sweep"] = "sweep"
    width: PositiveFloat
    wing_angle_deg: Annotated[float, Field(gt=0, lt=90)] = 35.0
    rake_angle_deg: Annotated[float, Field(ge=0, lt=90)] = 20.0
    chord: PositiveFloat = 0.06
    shank_thickness: PositiveFloat = 0.025
    shank_length: PositiveFloat = 0.05


class StlTool(Strict):
    """A tool mesh from an STL file (``file`` relative to the experiments file); ``sha256``
    is not for the file's author: :func:`resolve_run` sets it to the digest of the file's
    bytes, so that a run's identity follows the mesh, not only its name."""

    type: Literal["stl"]
    file: str
    sha256: Optional[str] = None
    units: Literal["m", "mm", "cm", "in"] = "m"
    scale: PositiveFloat = 1.0
    rotate_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    width: Optional[PositiveFloat] = None  # for tables; default: the mesh's lateral extent


Tool = Annotated[Union[SweepTool, StlTool], Field(discriminator="type")]


class SoilModel(Strict):
    """A soil model: the contact law, its cohesions [Pa], the soil condition it stands for,
    and any base parameters it changes (key paths below ``base``, e.g.
    ``contact.friction_angle_deg``), which also give it its own settled bed."""

    law: Literal["frict", "cohfrict"]
    normal_cohesion: NonNegFloat = 0.0  # Pa
    shear_cohesion: NonNegFloat = 0.0  # Pa
    moisture_pct: Optional[NonNegFloat] = None
    cohesion_scale: PositiveFloat = 1.0  # factor on both cohesions (bond strength extension)
    # size-dependent bonds: a bond between member spheres of radii Ra, Rb holds
    # C (r / cohesion_reference_radius)^cohesion_size_exponent r^2 [N], r = min(Ra, Rb)
    # (engine/contact/cohesion.py says what the exponent means); None: exponent 0, C r^2
    cohesion_size_exponent: Optional[Annotated[float, Field(ge=-3, le=3)]] = None
    cohesion_reference_radius: Optional[PositiveFloat] = None  # m
    base_overrides: dict[str, Any] = {}

    @model_validator(mode="after")
    def _cohesion_needs_law(self):
        if self.law == "frict" and (self.normal_cohesion or self.shear_cohesion):
            raise ValueError("cohesion values need law: cohfrict")
        sized = (self.cohesion_size_exponent, self.cohesion_reference_radius)
        if self.law == "frict" and sized != (None, None):
            raise ValueError("cohesion_size_exponent and cohesion_reference_radius need law: "
                             "cohfrict")
        if self.cohesion_size_exponent and self.cohesion_reference_radius is None:
            raise ValueError(f"cohesion_size_exponent {self.cohesion_size_exponent:g} needs "
                             f"cohesion_reference_radius [m] (the radius at which the bond "
                             f"strength is C r^2)")
        if self.cohesion_reference_radius is not None and self.cohesion_size_exponent is None:
            raise ValueError("cohesion_reference_radius needs cohesion_size_exponent (allowed: "
                             "-3 to 3; 0: no size dependence)")
        return self


class Campaign(Strict):
    tools: list[str]
    speeds: list[PositiveFloat]
    models: list[str]


class Measured(Strict):
    """Measured data: a CSV (``{preset}`` in the name is replaced by the preset) and the soil
    model that stands for each measured moisture; ``lab_file``: measured shear strengths (the
    layout of :mod:`..analysis.lab_measured`), optional."""

    file: str
    conditions: dict[float, str]  # moisture % -> model name
    lab_file: Optional[str] = None


class ShearTest(Strict):
    """The shear strength test, a cubical triaxial cell (:mod:`..scenario.triaxial`), SI.
    The defaults suit the study's 20-24 mm particles: a cell 10 diameters square, 1000
    clumps settled in it (a specimen about as high as wide), confining stresses from about
    the overburden at the working depth (rho g z ~ 2-3 kPa at 0.15 m) to four times that,
    compressed to 45 % axial strain (the soft contacts of Table 1 reach their peak strength
    only at large strain: the figures are in benchmarks/results/labtest.jsonl)."""

    size: PositiveFloat = 0.44  # m, side of the cell's square footprint
    count: Annotated[int, Field(ge=10)] = 1000  # clumps settled for one specimen
    confining_stresses: list[PositiveFloat] = [3.0e3, 6.0e3, 9.0e3]  # Pa, sigma_3
    strain_rate: PositiveFloat = 0.1  # 1/s, axial
    axial_strain: Annotated[float, Field(gt=0, lt=0.6)] = 0.45  # at the end of the test
    sample_strain: PositiveFloat = 0.0025  # axial strain per sample
    residual_from: Annotated[float, Field(gt=0, lt=1)] = 0.75  # share of axial_strain
    replicates: Annotated[int, Field(ge=1, le=20)] = 2  # specimens per stress (seeds seed, ...)

    @model_validator(mode="after")
    def _check(self):
        if len(set(self.confining_stresses)) < 3:
            raise ValueError(f"confining_stresses: need at least 3 different values for a "
                             f"Mohr-Coulomb fit (got {self.confining_stresses})")
        if not self.sample_strain * 20 <= self.axial_strain * (1 - self.residual_from):
            raise ValueError(f"sample_strain {self.sample_strain} leaves fewer than 20 samples "
                             f"after residual_from {self.residual_from} of axial_strain "
                             f"{self.axial_strain}")
        return self


class ReposeTest(Strict):
    """The angle of repose of a heap from a lifted cylinder (:mod:`..scenario.repose`), SI."""

    radius: PositiveFloat = 0.2  # m, inner radius of the cylinder
    count: Annotated[int, Field(ge=10)] = 900  # clumps settled in the cylinder's square box
    lift_speed: PositiveFloat = 0.05  # m/s
    replicates: Annotated[int, Field(ge=2, le=20)] = 3  # heaps (seeds seed, seed + 1, ...)
    sectors: Annotated[int, Field(ge=3, le=36)] = 8  # azimuthal sectors of the slope fit


class LabTests(Strict):
    """The virtual lab tests (``soilbin labtest``): run on the particles, contact laws and
    parameters of a preset's base and a soil model; ``damping`` is their local damping
    (Yade's default 0.2: a quasi-static test, not the undamped tool pass)."""

    damping: Annotated[float, Field(ge=0, lt=1)] = 0.2
    shear: ShearTest = ShearTest()
    repose: ReposeTest = ReposeTest()


def members_ratios(mean_members: float) -> dict:
    """Clump ratios with ``mean_members`` spheres per clump on average (1..4), mixing the two
    neighbouring templates of sphere, pair, triangle, tetrahedron (3.0: all triangles)."""
    if not 1.0 <= mean_members <= 4.0:
        raise ValueError(f"mean spheres per clump must be in [1, 4] (got {mean_members})")
    lower = min(int(math.floor(mean_members)), 3)
    upper_share = mean_members - lower
    ratios = {name: 0.0 for name in BUILTIN_TEMPLATES}
    ratios[BUILTIN_TEMPLATES[lower - 1]] = 1.0 - upper_share
    ratios[BUILTIN_TEMPLATES[lower]] += upper_share
    return ratios


class Factor(Strict):
    """A factor of a global (Morris) study: a run's key path and its range."""

    parameter: str
    lower: float
    upper: float
    log: bool = False  # sample log-uniformly (lower > 0)
    # mean_members: the value is the mean spheres per clump, set as base.particles.ratios
    transform: Literal["none", "mean_members"] = "none"

    @model_validator(mode="after")
    def _range(self):
        if not self.lower < self.upper:
            raise ValueError(f"lower ({self.lower}) must be below upper ({self.upper})")
        if self.log and self.lower <= 0:
            raise ValueError(f"a log-scaled factor needs lower > 0 (got {self.lower})")
        return self

    def run_value(self, x):
        """The value set at ``parameter`` for factor value ``x``."""
        return members_ratios(x) if self.transform == "mean_members" else float(x)


class Study(Strict):
    """A sensitivity study: one-at-a-time (``oat``: ``parameter`` over ``values``) or a global
    Morris screening (``morris``: ``factors``, ``trajectories`` x (factors + 1) runs per
    condition) on the conditions ``tools`` x ``speeds`` x ``models``."""

    method: Literal["oat", "morris"] = "oat"
    parameter: Optional[str] = None  # key path into a run, e.g. base.contact.young
    values: list = []
    factors: dict[str, Factor] = {}
    trajectories: Annotated[int, Field(ge=2)] = 4
    levels: Annotated[int, Field(ge=2)] = 4
    seed: Annotated[int, Field(ge=0)] = 1
    tools: list[str] = ["medium"]
    speeds: list[PositiveFloat] = [2.0]
    models: list[str] = ["cohesion"]
    preset: Optional[str] = None

    @model_validator(mode="after")
    def _method_needs(self):
        if self.method == "oat" and (self.parameter is None or not self.values):
            raise ValueError("a one-at-a-time study needs a parameter and a list of values")
        if self.method == "morris" and len(self.factors) < 2:
            raise ValueError("a Morris study needs at least two factors")
        if self.method == "morris" and self.levels % 2:
            raise ValueError(f"levels must be even for Morris trajectories (got {self.levels})")
        return self

    def points(self) -> list[dict]:
        """The OAT studies' overrides, one dict per value (Morris points come from SALib)."""
        return [{self.parameter: v} for v in self.values]


class Execution(Strict):
    """Workers from a batch queue for ``--cluster slurm`` or ``--cluster pbs`` (dask-jobqueue):
    ``jobs`` batch jobs of one Dask worker each, with ``cores`` threads (one run per thread) and
    ``memory``; keys left out come from dask's own configuration (``jobqueue.slurm.*``,
    ``jobqueue.pbs.*`` in ``~/.config/dask/jobqueue.yaml``). The results folder, with its bed
    cache, must be on a path the batch nodes share."""

    queue: Optional[str] = None
    account: Optional[str] = None
    walltime: Optional[Annotated[str, Field(pattern=r"^\d+:\d{2}:\d{2}$")]] = None
    cores: Optional[Annotated[int, Field(ge=1)]] = None
    memory: Optional[Annotated[str, Field(pattern=r"^\d+(\.\d+)?\s*[KMGT]i?B$")]] = None
    jobs: Annotated[int, Field(ge=1)] = 1
    job_extra_directives: list[str] = []
    python: Optional[str] = None  # the batch nodes' Python (default: this one)


class Experiments(Strict):
    name: str
    description: str = ""
    base: Base = Base()
    presets: dict[str, dict] = {"paper": {}}
    tools: dict[str, Tool]
    models: dict[str, SoilModel]
    campaign: Campaign
    measured: Optional[Measured] = None
    studies: dict[str, Study] = {}
    default_preset: str = "paper"  # what `soilbin run` runs without --preset
    labtests: LabTests = LabTests()  # not part of any run: the runs' ids do not depend on it
    execution: Execution = Execution()  # how runs are executed, not what they compute

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v):
        if not v or any(c in v for c in "/\\ ") or v.startswith("."):
            raise ValueError("must be a non-empty folder name without spaces or slashes")
        return v


class RunSpec(Strict):
    """Everything one run depends on (the preset's overrides already applied)."""

    campaign: str
    preset: str
    tool_name: str
    tool: Tool
    model_name: str
    model: SoilModel
    speed: PositiveFloat
    base: Base
    replicate: Annotated[int, Field(ge=0)] = 0  # which bed: base.seed is the first seed + this


def replicate_specs(spec: RunSpec) -> list[RunSpec]:
    """The runs of ``spec`` on its ``base.replicates`` beds: replicate k has the seed
    ``base.seed + k`` (``spec`` itself is replicate 0)."""
    return [spec.model_copy(update=dict(
        replicate=k, base=spec.base.model_copy(update=dict(seed=spec.base.seed + k))))
        for k in range(spec.base.replicates)]


# --- loading -----------------------------------------------------------------------------

# discriminator values pydantic inserts into error locations, after the key two or one
# levels up: tools.<name>.<type>, size_distribution.<kind>
_UNION_TAGS = {("tools", 2): {"sweep", "stl"},
               ("size_distribution", 1): {"uniform", "lognormal", "sieve"}}


def _is_union_tag(parts, i):
    return any(i >= up and parts[i - up] == key and parts[i] in tags
               for (key, up), tags in _UNION_TAGS.items())


def _format_error(path, err: ValidationError, prefix=()):
    lines = []
    for e in err.errors():
        parts = [str(p) for p in (*prefix, *e["loc"])]
        parts = [p for i, p in enumerate(parts)
                 if not p.startswith("function-") and not _is_union_tag(parts, i)]
        loc = ".".join(parts)
        value = e.get("input")
        shown = repr(value) if not isinstance(value, dict) else "{...}"
        lines.append(f"{path}: {loc}: {e['msg']} (got {shown})")
    return "\n".join(lines)


def _merge(base: dict, override: dict, where=""):
    out = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value, f"{where}{key}.")
        else:
            out[key] = value
    return out


def load_experiments(path) -> Experiments:
    """Read and validate an experiments file (raises :class:`ConfigError`)."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except yaml.YAMLError as e:
        raise ConfigError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: the top level must be a mapping of keys")
    try:
        exp = Experiments.model_validate(raw)
    except ValidationError as e:
        raise ConfigError(_format_error(path, e)) from None
    _check_semantics(path, exp)
    return exp


def _check_semantics(path, exp: Experiments):
    problems = []

    def need(ok, key, msg):
        if not ok:
            problems.append(f"{path}: {key}: {msg}")

    for i, t in enumerate(exp.campaign.tools):
        need(t in exp.tools, f"campaign.tools.{i}",
             f"unknown tool {t!r}; allowed: {sorted(exp.tools)}")
    for i, m in enumerate(exp.campaign.models):
        need(m in exp.models, f"campaign.models.{i}",
             f"unknown model {m!r}; allowed: {sorted(exp.models)}")
    for name, study in exp.studies.items():
        for t in study.tools:
            need(t in exp.tools, f"studies.{name}.tools",
                 f"unknown tool {t!r}; allowed: {sorted(exp.tools)}")
        for m in study.models:
            need(m in exp.models, f"studies.{name}.models",
                 f"unknown model {m!r}; allowed: {sorted(exp.models)}")
        if study.preset is not None:
            need(study.preset in exp.presets, f"studies.{name}.preset",
                 f"unknown preset {study.preset!r}; allowed: {sorted(exp.presets)}")
    if exp.measured is not None:
        for moisture, model in exp.measured.conditions.items():
            need(model in exp.models, f"measured.conditions.{moisture:g}",
                 f"unknown model {model!r}; allowed: {sorted(exp.models)}")
    for name, tool in exp.tools.items():
        if isinstance(tool, StlTool):
            stl = (path.parent / tool.file)
            need(stl.is_file(), f"tools.{name}.file", f"STL file not found: {stl}")
    need(exp.default_preset in exp.presets, "default_preset",
         f"unknown preset {exp.default_preset!r}; allowed: {sorted(exp.presets)}")
    if problems:
        raise ConfigError("\n".join(problems))
    for preset in exp.presets:
        base = resolve_base(exp, preset, path)
        for name in exp.campaign.tools:
            _check_tool_fits(path, f"tools.{name}", exp.tools[name], base, preset)
        for model in set(exp.campaign.models).union(*(s.models for s in exp.studies.values())):
            resolve_run(exp, preset, exp.campaign.tools[0], 1.0, model, where=path)
    for name, study in exp.studies.items():
        _check_study_values(path, exp, name, study)


def _check_study_values(path, exp: Experiments, name, study: Study):
    """Every value of a study must give a valid run (its key path and its type)."""
    preset = study.preset or exp.default_preset
    checks = [(f"values.{i}", point) for i, point in enumerate(study.points())
              if study.method == "oat"]
    for key, f in study.factors.items():
        checks += [(f"factors.{key}.{end}", {f.parameter: f.run_value(getattr(f, end))})
                   for end in ("lower", "upper")]
    for where, overrides in checks:
        resolve_run(exp, preset, study.tools[0], study.speeds[0], study.models[0], overrides,
                    where=f"{path}: studies.{name}.{where}")


def _check_tool_fits(path, key, tool, base: Base, preset):
    width = tool.width
    if width is not None and width >= base.bin.width:
        raise ConfigError(f"{path}: {key}.width: {width} m is not narrower than the bin "
                          f"({base.bin.width} m, preset {preset!r}); allowed: < bin width")
    if base.depth >= base.bin.height:
        raise ConfigError(f"{path}: presets.{preset}.depth: {base.depth} m reaches below the "
                          f"bin floor (height {base.bin.height} m); allowed: < bin height")


def resolve_base(exp: Experiments, preset: str, path="experiments.yaml") -> Base:
    """The base model with preset ``preset``'s overrides applied and validated."""
    if preset not in exp.presets:
        raise ConfigError(f"{path}: presets: unknown preset {preset!r}; "
                          f"allowed: {sorted(exp.presets)}")
    merged = _merge(exp.base.model_dump(), exp.presets[preset] or {})
    try:
        return Base.model_validate(merged)
    except ValidationError as e:
        raise ConfigError(_format_error(path, e, ("presets", preset))) from None


def resolve_run(exp: Experiments, preset, tool, speed, model, overrides=None,
                where="experiments.yaml") -> RunSpec:
    """The :class:`RunSpec` of one condition.

    The soil model's ``base_overrides`` apply first, then ``overrides``, which maps key paths
    of the run (``base.contact.young``, ``model.shear_cohesion``...) to values (studies); a
    key ``models.<name>.<key path>`` applies to the runs of soil model ``<name>`` only (an
    adhesion of the wet soil to the tool, say). Errors name ``where`` (the experiments file)
    and the key that caused them.
    """
    spec = dict(campaign=exp.name, preset=preset, tool_name=tool,
                tool=_with_mesh_digest(exp.tools[tool], where), model_name=model,
                model=exp.models[model].model_dump(), speed=float(speed),
                base=resolve_base(exp, preset, where).model_dump())
    changes = [(f"base.{k}", v, f"models.{model}.base_overrides.{k}")
               for k, v in exp.models[model].base_overrides.items()]
    for key, value in (overrides or {}).items():
        scope, path = model_scope(key, exp.models, where)
        if scope in (None, model):
            changes.append((path, value, f"override {key}"))
    for key, value, origin in changes:
        try:
            set_path(spec, key, value)
        except ConfigError as e:
            raise ConfigError(f"{where}: {origin}: {e}") from None
    try:
        return RunSpec.model_validate(spec)
    except ValidationError as e:
        origins = ", ".join(origin for _, _, origin in changes) or f"presets.{preset}"
        raise ConfigError(_format_error(f"{where} (run {tool}/{speed:g}/{model}, preset "
                                        f"{preset!r}, with {origins})", e)) from None


MODEL_SCOPE = "models."  # prefix of an override of one soil model's runs


def model_scope(key: str, models, where="experiments.yaml"):
    """``(model name, key path)`` of an override key ``models.<name>.<key path>``, ``(None,
    key)`` of any other; an unknown model name or a path outside ``base`` and ``model`` is an
    error that lists the allowed ones."""
    if not key.startswith(MODEL_SCOPE):
        return None, key
    name, _, path = key[len(MODEL_SCOPE):].partition(".")
    if name not in models:
        raise ConfigError(f"{where}: override {key}: no soil model {name!r}; allowed: "
                          f"{sorted(models)}")
    if path.partition(".")[0] not in ("base", "model"):
        raise ConfigError(f"{where}: override {key}: the key path after {MODEL_SCOPE}{name}. "
                          f"must start with 'base.' or 'model.', got {path!r}")
    return name, path


def _with_mesh_digest(tool, where):
    """The tool as a dict; an STL tool with the SHA-256 of its file's bytes (None while the
    file is missing: the run then fails when it reads the mesh)."""
    d = tool.model_dump()
    if tool.type == "stl":
        try:
            d["sha256"] = hashlib.sha256((Path(where).parent / tool.file).read_bytes()).hexdigest()
        except OSError:
            d["sha256"] = None
    return d


def set_path(tree: dict, key: str, value):
    """Set ``tree[a][b][c] = value`` for ``key = "a.b.c"`` (the path must exist; a block
    that is off, None, becomes one)."""
    parts = key.split(".")
    node = tree
    created = False
    for i, p in enumerate(parts[:-1]):
        if isinstance(node, dict) and p in node and node[p] is None:
            node[p] = {}  # an optional block that is off (its schema validates the result)
            created = True
        if not isinstance(node, dict) or p not in node:
            raise ConfigError(f"parameter path {key!r}: no key {p!r} at "
                              f"{'.'.join(parts[:i]) or 'top level'}; allowed: "
                              f"{sorted(node) if isinstance(node, dict) else []}")
        node = node[p]
    if not isinstance(node, dict) or (parts[-1] not in node and not created):
        raise ConfigError(f"parameter path {key!r}: no key {parts[-1]!r}; allowed: "
                          f"{sorted(node) if isinstance(node, dict) else []}")
    node[parts[-1]] = value


def drop_none(tree):
    """``tree`` without the keys whose value is None (options that are off), recursively, so
    that adding an optional parameter does not change the identity of existing runs."""
    if isinstance(tree, dict):
        return {k: drop_none(v) for k, v in tree.items() if v is not None}
    if isinstance(tree, list):
        return [drop_none(v) for v in tree]
    return tree


def get_path(tree: dict, key: str):
    node = tree
    for p in key.split("."):
        node = node[p]
    return node


REPLICATES_KEY = "base.replicates"  # an override of the bed count makes no variant


def qualified_key(key: str) -> str:
    """``key`` with ``base.`` in front when it starts with a key of the base model
    (``recording.frames.interval`` is ``base.recording.frames.interval``)."""
    return f"base.{key}" if key.partition(".")[0] in Base.model_fields else key


def parse_condition(text, exp, flag="--on"):
    """``"medium/2/cohesion"`` -> ``("medium", 2.0, "cohesion")``, the names checked against
    ``exp``; a ValueError names ``flag`` and the allowed names."""
    parts = text.split("/")
    try:
        if len(parts) != 3:
            raise ValueError
        tool, speed, model = parts[0], float(parts[1]), parts[2]
    except ValueError:
        raise ValueError(f"{flag} {text!r}: expected TOOL/SPEED/MODEL, e.g. medium/2/cohesion"
                         ) from None
    if tool not in exp.tools or model not in exp.models:
        raise ValueError(f"{flag} {text!r}: tools {sorted(exp.tools)}, soil models "
                         f"{sorted(exp.models)}")
    return tool, speed, model


def parse_overrides(items, replicates=None) -> dict:
    """``["base.contact.young=1e6", ...]`` -> ``{"base.contact.young": 1e6}`` (YAML values;
    keys of the base model may leave out ``base.``); ``replicates`` (``--replicates K``) sets
    :data:`REPLICATES_KEY`."""
    out = {} if replicates is None else {REPLICATES_KEY: replicates}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise CommandError(f"--set {item!r}: expected KEY.PATH=VALUE")
        out[qualified_key(key.strip())] = yaml.safe_load(value)
    return out
