"""The energy ledger of a tool pass as run-file series and attributes (J, J/m; SI).

The engine's :meth:`~soilbin.engine.simulation.Simulation.energy` terms are sampled with the
forces; the dissipated terms and the balance tell where the tool's work went, which is what
the particle-shape question of the study asks.
"""
import numpy as np

# run-file series of the energy ledger (engine Simulation.energy() terms) [J]: the kinetic
# energy as it is, the potential and spring energy as changes since the tool was placed, the
# cumulative terms since then
ENERGY_SERIES = dict(
    tool_work="tool_work", kinetic_energy="kinetic", potential_energy_change="gravity_potential",
    elastic_energy_change="elastic", friction_dissipated="friction_dissipated",
    bond_rupture_energy="bond_rupture", adhesion_rupture_energy="adhesion_rupture",
    erased_elastic="erased_elastic",
    viscous_dissipated="viscous_dissipated", damping_dissipated="damping_dissipated")
STATE_TERMS = ("gravity_potential", "elastic")  # recorded as changes
DISSIPATED = ("friction_dissipated", "bond_rupture_energy", "adhesion_rupture_energy",
              "erased_elastic", "viscous_dissipated",
              "damping_dissipated")  # taken from mechanical energy


def energy_attribute(series):
    """Run-file attribute of an energy series' end value: ``energy_<series>`` without the
    series' own ``_energy`` (``kinetic_energy`` -> ``energy_kinetic``)."""
    return "energy_" + series.replace("_energy", "")


def energy_scalars(energy, kinetic_start, travel):
    """End-of-pass energy attributes [J, J/m] of the series ``energy`` (ENERGY_SERIES names):
    each term, the dissipated total and the tool's work per metre of ``travel`` [m] (the
    travel at the last sample), and the relative imbalance ``(work - dKE - dPE - dElastic -
    dissipated) / work`` (the engine's ledger closes it to O(dt)); ``kinetic_start`` [J] is
    the soil's kinetic energy when the tool was placed."""
    end = {k: float(v[-1]) for k, v in energy.items()}
    dissipated = sum(end[k] for k in DISSIPATED)
    work = end["tool_work"]
    stored = (end["kinetic_energy"] - kinetic_start + end["potential_energy_change"]
              + end["elastic_energy_change"])
    return dict(**{energy_attribute(k): v for k, v in end.items()},
                energy_dissipated=dissipated,
                dissipated_per_metre=dissipated / max(travel, 1e-12),
                work_per_metre=work / max(travel, 1e-12),
                energy_imbalance=(work - stored - dissipated) / work if work > 0 else np.nan)
