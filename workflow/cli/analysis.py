"""Handlers of the analysis verbs: synth, table, study, report, diagnose, signatures,
calibrate, improve, compare."""
import json
from pathlib import Path

import numpy as np
import xarray as xr

from ..analysis.compare import CONDITION, compare_campaigns
from ..analysis.conditions import (
    diagnosis_input,
    measured_without_simulation,
    simulated_from_campaign,
)
from ..analysis.context import CommandError, Context
from ..analysis.relerror import compare as relative_errors
from ..analysis.relerror import to_markdown, write_csv, write_netcdf
from ..analysis.study import study_dataset, study_specs
from ..campaign.config import ConfigError, load_experiments, parse_condition
from ..campaign.dataset import REALISATION_UNKNOWN, campaign_file
from ..campaign.executor import campaign_specs, execute_campaign
from ..campaign.labtest import is_done
from ..campaign.progress import Progress, job_count
from ..campaign.run import run_id
from ..campaign.storage import write_atomic, write_text_atomic
from ..discrepancy.calibrate import (
    REFINEMENTS,
    Parameter,
    grid_values,
    point_overrides,
    point_specs,
)
from ..discrepancy.calibrate import calibrate as run_calibration
from ..discrepancy.causes import MECHANISMS
from ..discrepancy.diagnose import diagnose as run_diagnosis
from ..discrepancy.diagnose import explain
from ..discrepancy.evidence import evidence, explain_evidence
from ..discrepancy.improve import improve as run_improvement
from ..discrepancy.lab_evidence import (lab_block, lab_signature_specimens,
                                        run_lab_signatures)
from ..discrepancy.pattern import explain_pattern, pattern_table
from ..discrepancy.protocol import MAX_JOINT, ROUNDS, explain_improvement
from ..discrepancy.signatures import compute_signatures, read_signatures, signature_file
from ..discrepancy.signatures import plan as signature_plan
from ..discrepancy.synth import synthesize, write_synthetic
from ..report.document import build_report, study_summary
from .logs import log
from .plan import dry_run, execution_target, print_job_script, remote


def synth(args):
    """Write a synthetic measured-data CSV (see :mod:`..discrepancy.synth`)."""
    ctx = Context(args)
    if args.source == "analytic":
        truth, source = ctx.analytic(), "analytic McKyes-Ali model (workflow/analysis/analytic.py)"
    else:
        truth = ctx.simulated()
        if len(truth) < len(ctx.conditions):
            raise CommandError(f"{campaign_file(ctx.results, ctx.specs, ctx.variant)}: "
                               f"{len(ctx.conditions) - len(truth)} runs are not done")
        what = ", ".join(f"{k} = {v}" for k, v in ctx.overrides.items()) or "no overrides"
        source = f"DEM campaign {ctx.exp.name!r}, preset {ctx.preset!r} ({what})"
    try:
        rows = synthesize(truth, {args.effect: args.magnitude}, args.cv, args.n, args.seed,
                          args.vertical_cv)
    except ValueError as e:
        raise CommandError(str(e)) from None
    write_synthetic(rows, args.out, source, args.effect, args.magnitude, args.cv, args.n,
                    args.seed)
    log.info(f"wrote {args.out}: {len(rows)} synthetic conditions from the {source}; hidden "
          f"effect {args.effect} ({args.magnitude:g}), replicate cv {args.cv:g}, n = {args.n}, "
          f"seed {args.seed}")


def table(args):
    """Print the relative-error table and write it as Markdown, CSV and netCDF."""
    ctx = Context(args)
    simulated = ctx.simulated()
    measured = ctx.measured(args.measured)
    try:
        errors = relative_errors(simulated, measured, ctx.analytic(), labels=("DEM", "analytic"))
    except ValueError as e:
        raise CommandError(str(e)) from None
    text = to_markdown(errors)
    stem = ctx.folder / (f"table-{ctx.variant}" if ctx.variant else "table")
    write_text_atomic(stem.with_suffix(".md"), text + "\n")
    write_csv(errors, stem.with_suffix(".csv"))
    write_netcdf(errors, stem.with_suffix(".nc"))
    print(text)
    log.info(f"\nwrote {stem}.md, .csv and .nc")


def study(args):
    """Run a sensitivity study, write its dataset and print its points with their cost."""
    try:
        exp = load_experiments(args.config)
    except ConfigError as e:
        raise CommandError(str(e)) from None
    if args.name not in exp.studies:
        raise CommandError(f"{args.config}: studies: unknown study {args.name!r}; allowed: "
                           f"{sorted(exp.studies)}")
    if args.job_script:
        return print_job_script(args, exp)
    definition = exp.studies[args.name]
    preset = args.preset or definition.preset or exp.default_preset
    try:
        specs = study_specs(exp, definition, preset, args.config)
        jobs = job_count(args.jobs, remote(args))
    except (ConfigError, ValueError) as e:
        raise CommandError(str(e)) from None
    if args.dry_run:
        return dry_run([s for _, s in specs], args.results, Path(args.config).parent, jobs,
                       args.threads)
    progress = Progress()
    with execution_target(args, exp) as scheduler:
        execute_campaign([s for _, s in specs], args.results, Path(args.config).parent, jobs,
                         args.threads, scheduler, progress.outcome, progress.phase)
    progress.close()
    ds = study_dataset(args.name, definition, specs, args.results)
    path = campaign_file(args.results, [specs[0][1]]).parent / "studies" / f"{args.name}.nc"
    write_atomic(ds, path)
    print(study_summary(ds))
    log.info(f"\nwrote {path}")
    if progress.failures:
        raise CommandError(f"{len(progress.failures)} runs of the study failed: " + "; ".join(
            f"{f.label}: {f.reason}" for f in progress.failures))


def report(args):
    """Write the campaign report (Markdown and HTML) and print where it is."""
    ctx = Context(args)
    measured = None
    if args.measured or (ctx.exp.measured is not None and ctx.measured_path(None).is_file()):
        measured = ctx.measured(args.measured)
    md, html = build_report(ctx, measured)
    log.info(f"report: {md}\n        {html}")


def _diagnosis_input(ctx, given):
    return diagnosis_input(ctx.simulated(), ctx.measured(given))


def _listed(missing):
    """The measured conditions without a simulation, as JSON rows and as one line of text."""
    rows = [dict(row=int(r.measured_row), tool=r.tool, model=r.model, speed_m_s=r.speed_m_s)
            for r in missing.itertuples()]
    text = "; ".join(f"row {r['row']} ({r['tool']}, {r['model']}, {r['speed_m_s']:g} m/s)"
                     for r in rows)
    return rows, text


def lab_evidence(ctx, given, signatures):
    """The lab block of the measured lab strengths (``--measured-lab``, else the experiments
    file's ``measured.lab_file``) with the lab curves of the catalogue's mechanisms in
    ``signatures``, or None (said on the log): no file named, the campaign's shear specimens
    not all done, or a mechanism the shear test sees without its lab curve (it would be
    taken not to move the lab's strengths)."""
    lab = ctx.measured_lab(given)
    if lab is None:
        return None
    names = [str(m) for m in signatures.mechanism.to_numpy() if str(m) in MECHANISMS]
    block = lab_block(ctx.exp, ctx.preset, ctx.results, lab, str(ctx.config), names)
    path = ctx.lab_path(given)
    if block is None:
        log.warning(f"warning: the measured lab strengths ({path}) are not weighed: no lab "
                    f"row of a campaign model, or its shear specimens are not all done (run "
                    f"`soilbin labtest shear --preset {ctx.preset}`)")
    elif block.skipped:
        log.warning(f"warning: the measured lab strengths ({path}) are not weighed: the lab "
                    f"curves of {', '.join(sorted(block.skipped))} are missing (run `soilbin "
                    f"signatures --lab --preset {ctx.preset}`)")
        return None
    return block


def vertical_note(measured_vertical, signatures):
    """Say on the log when the measured vertical forces (N,) cannot weigh: a signature file
    made before the signatures recorded them."""
    if np.isfinite(np.asarray(measured_vertical, float)).any() and "vertical" not in signatures:
        log.warning("warning: the measured vertical force is not weighed: the signature file "
                    "has no vertical forces (made by an earlier version); run `soilbin "
                    "signatures` again (it reruns nothing)")


def diagnose(args):
    """Diagnose the campaign against measured data; print the verdict, write the JSON."""
    ctx = Context(args)
    campaign = ctx.campaign()
    simulated = simulated_from_campaign(campaign, ctx.conditions)
    measured = ctx.measured(args.measured)
    noise = campaign.attrs.get("realisation_noise", REALISATION_UNKNOWN)
    signatures = read_signatures(ctx.results, ctx.exp, ctx.preset)
    try:
        table = diagnosis_input(simulated, measured)
        result = run_diagnosis(table)
        missing, missing_text = _listed(measured_without_simulation(simulated, measured))
    except ValueError as e:
        raise CommandError(str(e)) from None
    try:
        causes = None
        if signatures is not None:
            vertical_note(table.get("measured_vertical_N", np.nan), signatures)
            causes = evidence(table, signatures, lab_evidence(ctx, args.measured_lab,
                                                              signatures))
        no_causes = None
    except ValueError as e:  # signatures of other conditions: the diagnosis stands alone
        causes, no_causes = None, str(e)
    data = dict(result.to_json(), explanation=explain(result),
                measured_without_simulation=missing, realisation_noise=noise,
                measured=measured.provenance())
    if causes is not None:
        data.update(causes=causes.causes(), evidence=causes.to_json())
    elif no_causes is not None:
        data.update(causes=None, causes_note=no_causes)
    _write_json(ctx, "diagnosis.json", data, args.json)
    scores = sorted(result.effects, key=lambda e: e["bic"])[:5]
    print(explain(result))
    if int(campaign.attrs.get("replicates", 1)) < 2:
        log.warning(f"\nwarning: the scatter between beds is {noise}; a common error of the one "
                    f"bed reads as a bias (scale) here")
    if missing:
        print(f"\nnot diagnosed, the campaign lacks them: {len(missing)} measured conditions of "
              f"{measured.path}: {missing_text}")
    print("\nbest candidates (BIC, weight):", ", ".join(
        f"{e['name']} ({e['bic']:.1f}, {e['weight']:.2f})" for e in scores))
    if causes is not None:
        print("\n" + explain_evidence(causes))
    elif no_causes is not None:
        print(f"\ncauses not ranked: {no_causes}")
    else:
        print(f"\nno signatures ({signature_file(ctx.results, ctx.exp, ctx.preset)}): run "
              f"`soilbin signatures --preset {ctx.preset}` to rank the catalogue's mechanisms "
              f"as causes")


def signatures(args):
    """Run the signature points of the catalogue's mechanisms and write the signature file."""
    ctx = Context(args)
    if args.job_script:
        return print_job_script(args, ctx.exp)
    if args.dry_run:
        _, plans = signature_plan(ctx.exp, ctx.preset, args.mechanism, str(ctx.config))
        specs = {run_id(s): s for _, _, points in plans.values() for ss in points for s in ss}
        if args.lab:
            lab = lab_signature_specimens(ctx.exp, ctx.preset, args.mechanism, str(ctx.config))
            done = sum(is_done(s, ctx.results) for s in lab)
            print(f"lab signatures: {len(lab) - done} shear specimens to run, {done} done "
                  f"(their time is not in the estimate below)")
        return dry_run(list(specs.values()), ctx.results, ctx.config.parent,
                       job_count(args.jobs, remote(args)), args.threads)
    progress = Progress()
    try:
        with execution_target(args, ctx.exp) as scheduler:
            ds = compute_signatures(ctx.exp, ctx.preset, ctx.results, ctx.widths,
                                    ctx.config.parent, job_count(args.jobs, remote(args)),
                                    args.threads, args.mechanism, progress.outcome,
                                    progress.phase, str(ctx.config), scheduler)
        if args.lab:
            ran = run_lab_signatures(ctx.exp, ctx.preset, ctx.results, args.mechanism,
                                     job_count(args.jobs, remote(args)), args.threads,
                                     str(ctx.config))
            log.info(f"lab signatures: {ran} shear specimens run")
    except ValueError as e:
        raise CommandError(str(e)) from None
    progress.close()
    for name in ds.mechanism.to_numpy().astype(str):
        m = ds.sel(mechanism=name)
        g = m.signature.to_numpy()
        print(f"{name}: points {', '.join(f'{v:.4g}' for v in m.value.to_numpy())}; "
              f"d ln S / du from {np.nanmin(g):+.3g} to {np.nanmax(g):+.3g} over "
              f"{np.isfinite(g).sum()} conditions")
    try:
        print("\n" + explain_pattern(pattern_table(
            ds, {m: ctx.exp.models[m].law for m in ctx.exp.campaign.models})))
    except ValueError as e:
        print(f"\n{e}")
    log.info(f"wrote {signature_file(ctx.results, ctx.exp, ctx.preset)} "
             f"({ds.attrs['runs_done']} of {ds.attrs['runs_total']} runs done)")
    if progress.failures:
        raise CommandError(f"{len(progress.failures)} signature runs failed: " + "; ".join(
            f"{f.label}: {f.reason}" for f in progress.failures))


def calibrate(args):
    """Fit one or two parameters by key path to chosen conditions; print the surface."""
    ctx = Context(args)
    if args.job_script:
        return print_job_script(args, ctx.exp)
    measured = ctx.measured(args.measured)
    known = {e.parameter: e for e in MECHANISMS.values()}
    params = []
    for i, path in enumerate(args.param):
        bounds = args.bounds[i] if args.bounds and i < len(args.bounds) else None
        if bounds is None and path not in known:
            raise CommandError(f"--param {path}: no default bounds; give --bounds LOWER UPPER "
                               f"(parameters with defaults: {sorted(known)})")
        lo, hi = (bounds if bounds else (known[path].lower, known[path].upper))
        log = args.log or (path in known and known[path].log and bounds is None)
        # a mechanism's parameter sets what the mechanism sets (its tied and fixed keys)
        mech = known.get(path)
        models = tuple((m, ctx.exp.models[m].law) for m in ctx.exp.campaign.models)
        params.append(Parameter(path, float(lo), float(hi), bool(log), mech,
                                models if mech else ()))
    try:
        conditions = [parse_condition(c, ctx.exp) for c in args.on]
        if args.dry_run:
            points = [point_overrides(params, v) for v in grid_values(params)]
            specs = [s for beds in point_specs(ctx.exp, ctx.preset, points, conditions,
                                               where=str(ctx.config)).values() for s in beds]
            per_point = len(specs) // len(points)
            more = REFINEMENTS if len(params) == 1 else 1
            then = (f"the grid's {len(points)} points above, then up to {more} more points "
                    f"that the grid decides, {per_point} runs each", per_point)
            return dry_run(specs, ctx.results, ctx.config.parent,
                           job_count(args.jobs, remote(args)), args.threads, then)
        progress = Progress()
        with execution_target(args, ctx.exp) as scheduler:
            result = run_calibration(ctx.exp, ctx.preset, params, conditions, measured,
                                     ctx.results, ctx.config.parent,
                                     job_count(args.jobs, remote(args)), args.threads,
                                     on_outcome=progress.outcome, on_phase=progress.phase,
                                     scheduler=scheduler, where=str(ctx.config))
        progress.close()
    except ValueError as e:
        raise CommandError(str(e)) from None
    print(result.surface.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    print("\n" + ", ".join(f"{p.path} = {v:.4g}" for p, v in zip(params, result.values))
          + f" (objective mean ln(S/M)^2 = {result.objective:.4g}; {result.how})")
    _write_json(ctx, "calibration.json", result.to_json(), args.json)


def _write_json(ctx, name, data, also=None):
    """Write ``data`` to ``name`` in the preset's results folder (where the report reads it)
    and, when ``--json FILE`` was given, to FILE too; atomic writes."""
    text = json.dumps(data, indent=1, default=float)
    for out in [ctx.folder / name] + ([Path(also)] if also else []):
        write_text_atomic(out, text)
        log.info(f"wrote {out}")


def _extensions(given):
    """``--extension a+b`` arguments as tuples of mechanism names (validated)."""
    if not given:
        return None
    out = [tuple(x.split("+")) for x in given]
    for names in out:
        unknown = sorted(set(names) - set(MECHANISMS))
        if unknown or len(names) > MAX_JOINT:
            raise CommandError(f"--extension {'+'.join(names)}: up to {MAX_JOINT} mechanisms "
                               f"joined by '+'; unknown {unknown}; allowed: {sorted(MECHANISMS)}")
    return out


def improve(args):
    """The honest-gain protocol (:mod:`..discrepancy.protocol`) on DEM runs; print the
    candidates and the choice, write the JSON."""
    ctx = Context(args)
    if args.job_script:
        return print_job_script(args, ctx.exp)
    measured = ctx.measured(args.measured)
    extensions = _extensions(args.extension)
    signatures = read_signatures(ctx.results, ctx.exp, ctx.preset)
    if signatures is None:
        raise CommandError(f"{signature_file(ctx.results, ctx.exp, ctx.preset)}: no signatures; "
                           f"run `soilbin signatures --preset {ctx.preset}` first")
    if args.dry_run:
        base = campaign_specs(ctx.exp, ctx.preset, str(ctx.config))
        n = len(extensions) if extensions else args.candidates
        return dry_run(base, ctx.results, ctx.config.parent, job_count(args.jobs, remote(args)),
                       args.threads, (f"the campaign above, then up to {ROUNDS} variant "
                                      f"campaigns of {len(base)} runs per candidate (up to "
                                      f"{n}) at the values its fit decides, and up to {ROUNDS} "
                                      f"more for the chosen one's refit", len(base)))
    vertical_note(measured.data.get("vertical_mean_N", np.nan), signatures)
    progress = Progress()
    try:
        with execution_target(args, ctx.exp) as scheduler:
            result = run_improvement(ctx.exp, ctx.preset, measured, signatures, ctx.results,
                                     ctx.widths, ctx.config.parent,
                                     job_count(args.jobs, remote(args)), args.threads,
                                     progress.outcome, progress.phase, str(ctx.config),
                                     extensions, args.candidates, scheduler=scheduler,
                                     lab=lab_evidence(ctx, args.measured_lab, signatures))
    except ValueError as e:  # data the diagnosis or the protocol cannot take
        raise CommandError(str(e)) from None
    finally:
        progress.close()
    _write_json(ctx, "improve.json", dict(result, measured=measured.provenance()), args.json)
    print(explain_improvement(result))


def open_campaign(path, what):
    """The campaign dataset at ``path`` (``what`` names the option in errors)."""
    path = Path(path)
    if not path.is_file():
        raise CommandError(f"{what}: {path}: no such file")
    try:
        with xr.open_dataset(path, engine="netcdf4") as ds:
            ds = ds.load()
    except (OSError, ValueError) as e:
        raise CommandError(f"{what}: {path}: not a netCDF file ({e})") from None
    missing = [v for v in ("draught_mean", "draught_se") if v not in ds]
    if missing or not set(CONDITION) <= set(ds.dims):
        raise CommandError(f"{what}: {path}: not a campaign dataset (needs draught_mean and "
                           f"draught_se on dimensions {', '.join(CONDITION)}; a campaign.nc "
                           "of `soilbin run`)")
    return ds


def check_tolerances(rtol, sigma):
    for flag, value in (("--rtol", rtol), ("--sigma", sigma)):
        if not value >= 0:
            raise CommandError(f"{flag}: {value}; allowed: a number >= 0")


def compare(args):
    """Compare campaign B with the baseline A; exit 1 when a condition differs."""
    check_tolerances(args.rtol, args.sigma)
    try:
        result = compare_campaigns(open_campaign(args.a, "A"), open_campaign(args.b, "B"),
                                   args.rtol, args.sigma)
    except ValueError as e:
        raise CommandError(f"compare: A = {args.a}: {e}") from None
    print(f"A = {args.a}\nB = {args.b}\n{result.text()}")
    return 1 if result.differs else 0
