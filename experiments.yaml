# yaml-language-server: $schema=experiments.schema.json
# soilbin campaign: the study of Tamas et al. (soil bin, NARIC Godollo) and its DEM model.
# SI units (m, s, kg, Pa); angles in degrees where the key ends in _deg.
# Validate with:  soilbin validate experiments.yaml
name: paper
description: >
  Three sweeps (100, 230, 300 mm) at 0.5, 1 and 2 m/s, 0.15 m deep, in sandy soil modelled
  with clumps of 2-4 spheres: frictional model (dry soil, 2 % moisture) and cohesive model
  (wet soil, 15 % moisture); Table 1 parameters of the study.

base:
  bin: {length: 2.0, width: 1.0, height: 1.0}
  particles:
    count: 20000                # clumps (each replaces one 20-24 mm sphere)
    radius_min: 0.020
    radius_max: 0.024
    density: 2600.0
    ratios: {pair: 0.05, triangle: 0.90, tetrahedron: 0.05}
    mass_rule: union            # true union volume (Yade's default double-counts overlaps)
  contact:
    young: 2.0e+5                # Pa, Yade's "young"
    poisson: 0.4                # Yade's "poisson" = ks/kn
    friction_angle_deg: 30.0
    eta_roll: 0.001             # rolling friction (both models)
    eta_twist: -1.0             # negative: no twisting cap
    rolling_on_frictional: true
  walls: {young: 2.0e+5, poisson: 0.4, friction_angle_deg: 30.0}
  tool_material: {young: 2.0e+5, poisson: 0.4, friction_angle_deg: 30.0}
  settling: {damping: 0.8, unbalanced_force: 0.001, max_steps: 200000, check_every: 500}
  recording:
    sample_interval: 0.005      # s between force samples (each the mean over the interval)
    run_in: 0.3                 # m of travel before the steady window
    end_margin: 0.1             # m of travel after it
    front_clearance: 0.05       # m between the start wall and the tool
    sections: [0.35, 0.5, 0.65] # surface-profile sections, as fractions of the bin length
  depth: 0.15
  timestep_factor: 0.1          # dt = 0.1 x P-wave time step
  seed: 1
  replicates: 1                 # beds per condition (seeds seed, seed + 1, ...): one at the
                                # paper's scale, where the scatter between beds is then unknown

default_preset: paper            # what `soilbin run` runs
presets:
  paper: {}                     # the study's scale: 2 x 1 x 1 m bin, 20,000 clumps
  smoke:                        # same particles, a small bin: CI and quick looks
    bin: {length: 0.8, width: 0.5, height: 0.45}
    particles: {count: 1500}
    settling: {unbalanced_force: 0.01, max_steps: 60000}
    recording: {run_in: 0.12, end_margin: 0.04, sample_interval: 0.005}
    replicates: 3               # three beds per condition: the scatter between beds is measured

tools:
  small:  {type: sweep, width: 0.100, chord: 0.035}
  medium: {type: sweep, width: 0.230, chord: 0.060}
  large:  {type: sweep, width: 0.300, chord: 0.070}

models:
  friction: {law: frict, moisture_pct: 2}
  cohesion: {law: cohfrict, normal_cohesion: 2.0e+3, shear_cohesion: 1.0e+3, moisture_pct: 15}

measured:                       # SYNTHETIC example data made by `soilbin synth`: see data/README.md
  file: data/example_measured_{preset}.csv
  conditions: {2: friction, 15: cohesion}   # moisture % -> soil model

campaign:
  tools: [small, medium, large]
  speeds: [0.5, 1.0, 2.0]
  models: [friction, cohesion]

studies:                        # soilbin study NAME; preset: smoke unless --preset is given
  young_modulus:                # one at a time, log-spaced 5e4 .. 1e7 Pa (dt ~ 1/sqrt(E))
    parameter: base.contact.young
    values: [5.0e+4, 1.0e+5, 2.0e+5, 5.0e+5, 1.0e+6, 3.0e+6, 1.0e+7]
    tools: [small, medium, large]
    speeds: [2.0]
    models: [cohesion]
    preset: smoke
  clump_ratio:                  # clump shapes: spheres, the paper's 5/90/5, thirds, tetrahedra
    parameter: base.particles.ratios
    values:
      - {sphere: 1.0, pair: 0.0, triangle: 0.0, tetrahedron: 0.0}
      - {pair: 0.05, triangle: 0.90, tetrahedron: 0.05}
      - {pair: 0.3333333333333333, triangle: 0.3333333333333333, tetrahedron: 0.3333333333333334}
      - {pair: 0.0, triangle: 0.0, tetrahedron: 1.0}
    tools: [small, medium, large]
    speeds: [2.0]
    models: [cohesion]
    preset: smoke
  screening:                    # global Morris screening: trajectories x (factors + 1) runs
    method: morris
    factors:
      young: {parameter: base.contact.young, lower: 5.0e+4, upper: 1.0e+7, log: true}
      clump_members: {parameter: base.particles.ratios, lower: 1.0, upper: 4.0,
                      transform: mean_members}   # mean spheres per clump
      friction_angle: {parameter: base.contact.friction_angle_deg, lower: 20.0, upper: 40.0}
      cohesion: {parameter: model.cohesion_scale, lower: 0.25, upper: 4.0, log: true}
    trajectories: 4
    levels: 4
    tools: [medium]
    speeds: [2.0]
    models: [cohesion]
    preset: smoke

labtests:                       # soilbin labtest shear | repose: on a preset's base and models
  damping: 0.2                  # local damping of these quasi-static tests (Yade's default)
  shear:                        # a cubical triaxial cell of frictionless planes
    size: 0.44                  # m: 10 particle diameters square
    count: 1000                 # clumps settled in it: a specimen about as high as wide
    confining_stresses: [3.0e+3, 6.0e+3, 9.0e+3]   # Pa: the overburden at 0.15 m, up to 4x
    strain_rate: 0.1            # 1/s, axial (an inertial number well below 1e-2: quasi-static)
    axial_strain: 0.45          # the soft Table 1 contacts peak late in the test
    replicates: 2               # specimens per stress, on the beds of seeds seed, seed + 1
  repose: {radius: 0.2, count: 900, lift_speed: 0.05, replicates: 3}   # lifted cylinder
