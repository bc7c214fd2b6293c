"""Handlers of the campaign verbs: demo, simulate, run, status, export, validate. A user error is
raised as :class:`~..campaign.config.CommandError` or ``ConfigError`` (exit status 2)."""
import math
import time
from pathlib import Path

from tqdm import tqdm

from ..campaign.config import (
    CommandError,
    load_experiments,
    parse_overrides,
    resolve_run,
)
from ..campaign.dataset import (
    campaign_file,
    campaign_is_current,
    write_campaign_dataset,
)
from ..campaign.executor import (
    DONE,
    campaign_specs,
    execute_campaign,
    failure_reason,
    label,
    run_state,
    variant_name,
)
from ..campaign.live import describe, read_progress
from ..campaign.progress import Progress, job_count
from ..campaign.run import CHECKPOINT_EVERY, execute_run, progress_path, run_id, run_path
from ..interop.vtk_export import NoFrames, export_vtk
from ..scenario.demo import run_demo
from . import analysis, plan
from .logs import log


def demo(args):
    _, _, converged = run_demo(n_clumps=args.clumps, seed=args.seed, threshold=args.threshold,
                               max_steps=args.max_steps, threads=args.threads)
    return 0 if converged else 1


def simulate(args):
    exp = load_experiments(args.config)
    if args.checkpoint_every is not None and not 0 <= args.checkpoint_every < math.inf:
        raise CommandError(f"--checkpoint-every: {args.checkpoint_every}; allowed: a finite "
                           "number of seconds >= 0 (0: after every sample)")
    try:
        spec = resolve_run(exp, args.preset or exp.default_preset, args.tool, args.speed,
                           args.model, parse_overrides(args.set), where=args.config)
    except KeyError as e:
        raise CommandError(str(e)) from None
    target = spec.base.settling
    settle_bar = tqdm(desc="settling bed", unit="step", total=target.max_steps, leave=False,
                      disable=Progress.disable)
    pass_bar = tqdm(total=100, desc="tool pass", unit="%", disable=Progress.disable)

    def on_settle(steps, unbalanced):
        settle_bar.update(steps - settle_bar.n)
        settle_bar.set_postfix_str(f"unbalanced force {unbalanced:.4f} -> "
                                   f"{target.unbalanced_force:g}")

    def on_pass(fraction, steps):
        pass_bar.update(round(100 * fraction) - pass_bar.n)

    every = CHECKPOINT_EVERY if args.checkpoint_every is None else args.checkpoint_every
    path, ds = execute_run(spec, args.results, Path(args.config).parent, on_settle, on_pass,
                           every)
    settle_bar.close()
    pass_bar.close()
    a = ds.attrs
    print(f"{args.tool} sweep, {args.speed:g} m/s, {args.model} model ({args.preset}): draught "
          f"{a['draught_mean']:.2f} +- {a['draught_std']:.2f} N (steady window, "
          f"n = {a['draught_n']} samples of {a['steps_per_sample'] * a['dt']:.4f} s); "
          f"{a['n_clumps']} clumps, {a['removed_clumps']} removed at placement, bonds broken "
          f"{a['bonds_broken']} of {a['bonds_created']}; {a['wall_time']:.1f} s")
    if a.get("resumes"):
        log.info("the pass resumed from a checkpoint (%d time(s))", a["resumes"])
    log.info("wrote %s", path)
    return 0


def _campaign_specs(args, exp):
    """``(matrix, selected)``: every run of the campaign, and those the options select."""
    preset = args.preset or exp.default_preset
    args.overrides = parse_overrides(getattr(args, "set", None),
                                     getattr(args, "replicates", None))
    matrix = specs = campaign_specs(exp, preset, args.config, args.overrides)
    for option, attr in (("tools", "tool_name"), ("speeds", "speed"), ("models", "model_name")):
        chosen = getattr(args, option)
        if chosen is None:
            continue
        allowed = list(dict.fromkeys(getattr(s, attr) for s in specs))
        unknown = [c for c in chosen if c not in allowed]
        if unknown:
            raise CommandError(f"--{option}: {unknown} not in the campaign matrix of "
                               f"{args.config}; allowed: {allowed}")
        specs = [s for s in specs if getattr(s, attr) in chosen]
    return matrix, specs


def run(args):
    if args.baseline is not None:
        analysis.check_tolerances(args.rtol, args.sigma)
        analysis.open_campaign(args.baseline, "--baseline")  # before hours of runs
    exp = load_experiments(args.config)
    if args.job_script:
        return plan.print_job_script(args, exp)
    matrix, specs = _campaign_specs(args, exp)
    try:
        jobs = job_count(args.jobs, plan.remote(args))
    except ValueError as e:
        raise CommandError(str(e)) from None
    if args.dry_run:
        return plan.dry_run(specs, args.results, Path(args.config).parent, jobs, args.threads)
    for s in specs:
        log.debug(f"{label(s)}, bed {s.replicate}: run {run_id(s)}, {run_path(s, args.results)}")
    progress = Progress()
    t0 = time.perf_counter()
    with plan.execution_target(args, exp) as scheduler:
        outcomes = execute_campaign(specs, args.results, Path(args.config).parent, jobs,
                                    args.threads, scheduler, progress.outcome, progress.phase)
    progress.close()
    failures = progress.failures
    variant = variant_name(args.overrides)
    path = campaign_file(args.results, matrix, variant)
    if outcomes or not campaign_is_current(path, matrix, args.results):
        path = write_campaign_dataset(matrix, args.results, Path(args.config).read_text(),
                                      variant, args.overrides)
    done = len(outcomes) - len(failures)
    log.info(f"campaign {specs[0].campaign!r}, preset {specs[0].preset!r}: {len(specs)} runs; "
             f"{len(specs) - len(outcomes)} already done, {done} run now, {len(failures)} "
             f"failed ({time.perf_counter() - t0:.1f} s)\ncampaign dataset: {path}")
    for f in failures:
        log.error(f"failed: {f.label}: {f.reason}")
    if not args.no_report and len(failures) < len(matrix):
        args.measured = None
        analysis.report(args)
    if args.baseline is not None:
        args.a, args.b = args.baseline, str(path)
        if analysis.compare(args):
            return 1
    return 1 if failures else 0


def status(args):
    specs = _campaign_specs(args, load_experiments(args.config))[1]
    counts = {}
    for s in specs:
        state = run_state(s, args.results)
        live = read_progress(progress_path(s, args.results)) if state != DONE else None
        if live is not None:
            state, detail = "running", describe(live)
        else:
            detail = (run_path(s, args.results) if state == DONE
                      else failure_reason(s, args.results))
        counts[state] = counts.get(state, 0) + 1
        print(f"{state:8s} {label(s):28s} {detail}")
    print(", ".join(f"{n} {state}" for state, n in sorted(counts.items())))
    return 0


def _region(text):
    """``--region`` ``X0,X1,Y0,Y1,Z0,Z1`` [m] as six floats, or None."""
    if text is None:
        return None
    try:
        box = [float(v) for v in text.split(",")]
    except ValueError:
        box = []
    if len(box) != 6 or not all(box[2 * i] < box[2 * i + 1] for i in range(3)):
        raise CommandError(f"--region {text!r}: expected six numbers X0,X1,Y0,Y1,Z0,Z1 [m] "
                           "with X0 < X1, Y0 < Y1, Z0 < Z1")
    return box


def export(args):
    if not Path(args.run).is_file():
        raise CommandError(f"export: {args.run}: no such run file")
    if args.every < 1:
        raise CommandError(f"--every: {args.every}; allowed: a whole number >= 1")
    try:
        out = export_vtk(args.run, args.out, args.every, _region(args.region))
    except (NoFrames, OSError, KeyError) as e:
        raise CommandError(f"export: {e}") from None
    log.info(f"wrote {out}/particles.pvd and {out}/tool.pvd (open them in ParaView)")
    return 0


def validate(args):
    exp = load_experiments(args.file)
    n = len(exp.campaign.tools) * len(exp.campaign.speeds) * len(exp.campaign.models)
    print(f"{args.file}: valid; campaign {exp.name!r}: {n} runs per preset "
          f"({', '.join(exp.presets)}), studies: {', '.join(exp.studies) or 'none'}")
    return 0
