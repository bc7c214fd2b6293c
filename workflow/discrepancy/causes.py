"""The cause catalogue: each candidate effect, its physical causes, and the model extensions
that can remove it, each with the one parameter (a key path of a run) that calibrates it.

The causes are the failure modes the DEM tillage literature reports (see
``../shared/reference/tillage-literature.md`` sec. 3): a rate-independent contact law cannot
make draught grow with speed except through inertia; a bed that is too loose under-predicts
the inertial (v^2) part; particles large against the tool blur the tool-size effect; bonds
that are too weak or too strong, or whose strength does not scale with particle size, bias the
cohesive model, and more for one tool size than another.
"""
from dataclasses import dataclass
from typing import Optional


@dataclass(frozen=True)
class Extension:
    """A model extension: its calibration parameter (key path of a run), bounds and scale."""

    name: str
    parameter: str
    lower: float
    upper: float
    log: bool  # search the parameter on a log scale
    description: str
    cohesive_only: bool = False  # acts on the cohesive soil model only
    off: Optional[float] = None  # the value that means "off" when the parameter is None

    def acts_on(self, law: str) -> bool:
        """Whether the extension acts on a soil model of contact law ``law``."""
        return not self.cohesive_only or law == "cohfrict"

EXTENSIONS = {e.name: e for e in (
    Extension("contact_stiffness", "base.contact.young", 5.0e4, 1.0e7, True,
              "Young's modulus of the soil contacts (Yade's young), Pa"),
    Extension("friction_angle", "base.contact.friction_angle_deg", 15.0, 45.0, False,
              "inter-particle friction angle, deg"),
    Extension("bed_density", "base.settling.deposition_friction_deg", 0.0, 30.0, False,
              "friction angle while the bed settles (lower: a denser, heavier packing), deg"),
    Extension("particle_size", "base.particles.size_scale", 0.6, 1.0, False,
              "particle radii relative to the study's 20-24 mm (more, finer clumps)", off=1.0),
    Extension("contact_damping", "base.contact.viscous_damping", 0.02, 0.9, True,
              "critical damping ratio of normal and tangential contact dashpots during the "
              "tool pass (a rate-dependent soil response), -"),
    Extension("bond_strength", "model.cohesion_scale", 0.3, 100.0, True,
              "factor on the normal and shear cohesion of the cohesive model", True),
)}

CAUSES = {
    "none": dict(cause="no systematic error beyond the measured and simulated scatter",
                 extensions=[]),
    "scale": dict(cause="a uniform bias: the soil is too stiff/soft or too frictional "
                        "(contact stiffness, inter-particle friction)",
                  extensions=["contact_stiffness", "friction_angle"]),
    "speed_linear": dict(cause="a rate-dependent soil response the rate-independent contact "
                               "law lacks (viscous resistance of the soil)",
                         extensions=["contact_damping"]),
    "speed_quadratic": dict(cause="wrong soil inertia: the bulk density of the packing, which "
                                  "sets the v^2 (acceleration) part of the draught",
                            extensions=["bed_density"]),
    "width": dict(cause="particles too large against the tool: the tool-size effect is "
                        "blurred by the particle scale",
                  extensions=["particle_size"]),
    "moisture": dict(cause="the soil condition is mis-modelled: bond (cohesion) strength of "
                           "the wet soil",
                     extensions=["bond_strength"]),
    "width_x_moisture": dict(cause="bond strength that does not scale with the failure zone "
                                   "of the tool: the cohesive model's error depends on tool size",
                             extensions=["bond_strength", "particle_size"]),
}
