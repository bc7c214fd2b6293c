"""`soilbin demo`: a box of clumps settling under gravity, with a progress display."""
import time

import numpy as np
from tqdm import tqdm

from soilbin.engine import Material, SceneBuilder, Simulation
from soilbin.engine.packing import add_clumps_for_spheres, default_templates, sphere_cloud

# the paper's soil (Table 1) and particle size
SOIL = Material(young=2e5, poisson=0.4, friction_angle=float(np.radians(30.0)), density=2600.0)
RATIOS = (0.05, 0.90, 0.05)  # pair : triangle : tetrahedron


def build_box(n_clumps, size, seed):
    """A loose cloud of ``n_clumps`` clumps (20-24 mm spheres replaced 5/90/5) in an open box
    of ``size`` (3,) [m]."""
    builder = SceneBuilder()
    soil = builder.add_material(SOIL)
    lo, hi = np.zeros(3), np.asarray(size, float)
    builder.add_box(lo, hi, soil)
    rng = np.random.default_rng(seed)
    centers, radii = sphere_cloud(n_clumps, 0.020, 0.024, lo, hi, rng)
    add_clumps_for_spheres(builder, centers, radii, soil, SOIL.density, default_templates(),
                           RATIOS, rng)
    return builder.build()


def run_demo(n_clumps=1500, size=(0.8, 0.5, 0.45), seed=1, threshold=0.01, max_steps=40_000,
             threads=None):
    """Settle the box with local damping 0.8 until the unbalanced force is below ``threshold``;
    returns ``(steps, unbalanced_force, converged)``."""
    t0 = time.perf_counter()
    scene = build_box(n_clumps, size, seed)
    sim = Simulation(scene, gravity=(0.0, 0.0, -9.81), damping=0.8, threads=threads)
    print(f"{scene.n_bodies} clumps ({scene.n_spheres} spheres, member radii "
          f"{1e3 * scene.spheres.radius.min():.2f}-{1e3 * scene.spheres.radius.max():.2f} mm), "
          f"dt = {sim.dt:.3e} s (0.1 x P-wave); compiling the engine on first use...")
    with tqdm(total=max_steps, unit="step", desc="settling") as bar:
        def progress(steps, unbalanced):
            bar.update(steps - bar.n)
            bar.set_postfix(unbalanced=f"{unbalanced:.4f}", contacts=sum(sim.n_contacts()))

        steps, unbalanced, converged = sim.settle(threshold, check_every=500,
                                                  max_steps=max_steps, progress=progress)
    state = "reached" if converged else "NOT reached (step cap)"
    print(f"unbalanced force {unbalanced:.5f} after {steps} steps ({sim.time:.2f} s simulated, "
          f"{time.perf_counter() - t0:.1f} s wall): threshold {threshold} {state}")
    return steps, unbalanced, converged
