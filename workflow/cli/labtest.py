"""Handler of the ``labtest`` verb: the virtual lab tests of the soil models (triaxial shear
strength, angle of repose), with measured lab strengths beside them."""

from tqdm import tqdm

from ..analysis.context import Context
from ..analysis.labtest import (
    KINDS,
    measured_fits,
    paired_cohesion_difference,
    repose_summary,
    shear_summary,
    strength_table,
)
from ..analysis.mohr_coulomb import cohesion_difference
from ..campaign.config import CommandError
from ..campaign.labtest import (
    SHEAR,
    execute_specimens,
    lab_dataset,
    lab_dataset_path,
    lab_specimens,
)
from ..campaign.progress import Progress
from ..campaign.storage import write_atomic
from .logs import log


def labtest(args):
    ctx = Context(args)
    exp, args.preset = ctx.exp, ctx.preset
    models = args.models or list(dict.fromkeys(exp.campaign.models))
    unknown = [m for m in models if m not in exp.models]
    if unknown:
        raise CommandError(f"--models: {unknown} not in {args.config}; allowed: "
                           f"{sorted(exp.models)}")
    # measured strengths first: a bad file stops the command before anything runs or is written
    measured = ctx.measured_lab(args.measured_lab) if args.test == SHEAR else None
    try:
        specs = lab_specimens(exp, args.preset, args.test, models, args.config)
    except ValueError as e:
        raise CommandError(str(e)) from None
    bar = tqdm(total=len(specs), desc=f"labtest {args.test}", unit="specimen",
               disable=Progress.disable)
    shown = {}

    def progress(spec, fraction):  # the postfix every tenth of a specimen
        tenth = int(10 * fraction)
        if shown.get(id(spec)) != tenth:
            shown[id(spec)] = tenth
            bar.set_postfix(model=spec.model_name, stress=f"{spec.stress:g}",
                            replicate=spec.replicate, done=f"{10 * tenth}%")

    ran = execute_specimens(specs, args.results, args.jobs, args.threads, progress)
    bar.update(len(specs))
    bar.close()
    log.info(f"{args.test}: {len(specs)} specimens, {len(specs) - ran} already done, {ran} run "
             "now")
    fits, datasets = {}, {}
    for model in models:
        mine = [s for s in specs if s.model_name == model]
        ds = datasets[model] = lab_dataset(mine, args.results)
        path = lab_dataset_path(args.results, mine[0].campaign, args.preset, args.test, model)
        if args.test == SHEAR:
            fits[model] = shear_summary(ds)
            for kind, fit in fits[model].items():
                ds.attrs.update(fit.as_dict(f"{kind}_"))
            _print_shear(model, ds, fits[model])
        else:
            summary = repose_summary(ds)
            ds.attrs.update(summary)
            print(f"{model}: angle of repose {summary['angle_deg']:.1f} +- "
                  f"{summary['angle_se_deg']:.1f} deg (mean of {summary['heaps']} heaps, "
                  f"se from their scatter; within a heap +- "
                  f"{summary['within_heap_se_deg']:.1f} deg), heap height "
                  f"{summary['heap_height']:.3f} m")
        write_atomic(ds, path)
        log.info(f"  wrote {path}")
    if args.test == SHEAR:
        _print_differences(models, fits, datasets)
        if measured is not None:
            _print_measured(measured, models, fits)
    return 0


def _print_shear(model, ds, fits):
    print(f"\n{model}: triaxial strength, sigma_1 at failure per confining stress [Pa]")
    for kind in KINDS:
        table = strength_table(ds, kind, fits[kind])
        print(f"  {kind}: " + "; ".join(
            f"sigma_3 {r.sigma_3:.0f}: sigma_1 {r.sigma_1:.0f} +- {r.sigma_1_std:.0f} (n "
            f"{r.n}), tau {r.shear_strength:.0f} at sigma_n {r.normal_stress:.0f}"
            for r in table.itertuples()))
        f = fits[kind]
        print(f"  {kind}: c = {f.c:.0f} +- {f.c_se:.0f} Pa, phi = {f.phi_deg:.1f} +- "
              f"{f.phi_se_deg:.1f} deg (n = {f.n}, dof {f.fit.dof})")
    rising = int(ds.peak_at_end.sum())
    if rising:
        print(f"  the peak ended the test in {rising} of {ds.sizes['specimen']} specimens: the "
              f"strength may still have been rising (raise labtests.shear.axial_strain)")


def _print_differences(models, fits, datasets):
    reference = models[0]
    for model in models[1:]:
        for kind in KINDS:
            dc, se, pairs = paired_cohesion_difference(datasets[reference], datasets[model],
                                                       kind)
            _, independent = cohesion_difference(fits[reference][kind], fits[model][kind])
            print(f"c({model}) - c({reference}), {kind}: {dc:.0f} +- {se:.0f} Pa (jackknife "
                  f"over {pairs} specimens on the same beds; +- {independent:.0f} Pa with the "
                  f"two fits' errors as if independent)")


def _print_measured(measured, models, fits):
    print(f"\nmeasured lab strengths: {measured.path}")
    for model in models:
        for kind, f in measured_fits(measured, model).items():
            dem = fits[model][kind]
            print(f"  {model}, {kind}: measured c = {f.c:.0f} +- {f.c_se:.0f} Pa, phi = "
                  f"{f.phi_deg:.1f} +- {f.phi_se_deg:.1f} deg (chi2 {f.fit.chi2:.1f}, dof "
                  f"{f.fit.dof}); DEM c = {dem.c:.0f} +- {dem.c_se:.0f} Pa, phi = "
                  f"{dem.phi_deg:.1f} +- {dem.phi_se_deg:.1f} deg")
