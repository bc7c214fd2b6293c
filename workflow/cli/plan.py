"""Handlers of the planning verbs: show-config (the resolved parameters of runs, with units,
ids and what is cached), schema (the JSON schema of experiments.yaml) and completion (shell
completion scripts); the ``--dry-run`` of the verbs that run campaigns and where they run
(``--scheduler``, ``--cluster``)."""
import json
from dataclasses import replace

import shtab

from ..campaign.config import (
    CommandError,
    Experiments,
    load_experiments,
    parameter_table,
    parse_condition,
    parse_overrides,
    replicate_specs,
    resolve_run,
)
from ..campaign.executor import DONE, FAILED, PENDING, campaign_specs, label, run_state
from ..campaign.cluster import cluster_class, job_script, scheduler_address
from ..campaign.live import duration
from ..campaign.plan import estimate, measured_rates, plan_runs
from ..campaign.run import bed_cache, run_id, run_path
from ..campaign.storage import write_text_atomic
from ..scenario.bed import bed_key, bed_path
from .logs import log
from .main import build_parser


def _run_record(spec, results):
    bed = bed_key(spec.base)
    return dict(run=label(spec), replicate=spec.replicate, run_id=run_id(spec),
                run_file=str(run_path(spec, results)), state=run_state(spec, results),
                bed_key=bed, bed_cached=bed_path(bed_cache(results), bed).exists())


def _parameters(model):
    return {path: dict(value=value, units=units) for path, value, units in parameter_table(model)}


def _format(value, units):
    unit = "" if units in (None, "1") or value is None else f" {units}"
    return f"{json.dumps(value)}{unit}"


def show_config(args):
    exp = load_experiments(args.config)
    preset = args.preset or exp.default_preset
    overrides = parse_overrides(args.set)
    if args.run:
        try:
            tool, speed, model = parse_condition(args.run, exp, "--run")
        except ValueError as e:
            raise CommandError(str(e)) from None
        specs = replicate_specs(resolve_run(exp, preset, tool, speed, model, overrides,
                                            where=args.config))
    else:
        specs = campaign_specs(exp, preset, args.config, overrides)
    records = [_run_record(s, args.results) for s in specs]
    if args.json:
        shown = specs[0] if args.run else None
        print(json.dumps(dict(preset=preset, overrides=overrides,
                              parameters=_parameters(shown if shown else specs[0].base),
                              parameters_of="run" if shown else "base", runs=records),
                         indent=1, default=str))
        return 0
    what = (f"run {args.run}" if args.run else f"the base model of preset {preset!r} (every "
            f"run's, before its soil model's base_overrides)")
    print(f"# {what}, from {args.config}" + (f" with {overrides}" if overrides else ""))
    rows = parameter_table(specs[0] if args.run else specs[0].base,
                           "" if args.run else "base.")
    width = max(len(path) for path, _, _ in rows)
    for path, value, units in rows:
        print(f"{path:{width}s} = {_format(value, units)}")
    print(f"\n# runs ({len(records)}): state, run id, bed (cached or to settle)")
    for r in records:
        bed = "cached" if r["bed_cached"] else "to settle"
        print(f"{r['state']:8s} {r['run']:28s} bed {r['replicate']} {r['run_id']}  "
              f"bed-{r['bed_key']} ({bed})")
    return 0


def schema(args):
    text = json.dumps(Experiments.model_json_schema(), indent=1)
    if args.out is None:
        print(text)
    else:
        write_text_atomic(args.out, text + "\n")
        log.info(f"wrote {args.out}")
    return 0


def completion(args):
    print(shtab.complete(build_parser(), shell=args.shell))
    return 0


def dry_run(specs, results, config_dir, jobs=None, threads=None, later=None):
    """Print what executing ``specs`` would do and an estimate of its wall time (``later``:
    a sentence on the runs that only the results decide, and the time each costs at the same
    rate); writes nothing. Returns 0."""
    plans = plan_runs(specs, results, config_dir)
    rates = measured_rates(results)
    seconds, core_seconds, notes = estimate(plans, specs, rates, jobs, threads)
    print(f"{'state':8s} {'run':28s} {'bed':>3s} {'dt [s]':>10s} {'steps':>8s} "
          f"{'sphere-steps':>13s}  bed")
    for p in plans:
        action = "skip" if p.state == DONE else "rerun" if p.state == FAILED else "run"
        bed = "cached" if p.bed_cached else "to settle"
        steps = f"{p.dt:10.4g} {p.steps:8d} {p.sphere_steps:13.3g}" if p.steps else " " * 33
        print(f"{action:8s} {p.label:28s} {p.replicate:3d} {steps}  bed-{p.bed_key} ({bed})")
    todo = [p for p in plans if p.state != DONE]
    settle = {p.bed_key for p in todo if not p.bed_cached}
    source = (f"{rates.runs} earlier runs on this machine" if rates.runs
              else "the default rate")
    wall = "unknown" if seconds is None else duration(seconds)
    print(f"\n{len(todo)} runs to do, {len(plans) - len(todo)} done (skipped), {len(settle)} "
          f"beds to settle; estimated wall time {wall}, core time {core_seconds / 3600:.2g} h "
          f"({rates.core_seconds:.3g} core-s per sphere-step from {source})")
    for note in notes:
        print(f"note: {note}")
    if later is not None:
        sentence, n_runs = later
        like = [replace(p, state=PENDING, bed_cached=True) for p in plans[:n_runs]]
        each, core, _ = estimate(like, specs[:n_runs], rates, jobs, threads)
        cost = f"{core / 3600:.2g} core-h" if each is None else duration(each)
        print(f"then: {sentence} (about {cost} per {n_runs} runs like these)")
    return 0


def print_job_script(args, exp):
    """``--job-script``: print the batch script of a ``--cluster`` worker job; returns 0."""
    if args.cluster is None:
        raise CommandError("--job-script: give --cluster slurm or --cluster pbs")
    try:
        print(job_script(args.cluster, exp.execution))
    except ValueError as e:
        raise CommandError(str(e)) from None
    return 0


def execution_target(args, exp):
    """The scheduler address to run on, as a context (``--scheduler``, the scheduler of a
    ``--cluster`` of batch jobs, or None)."""
    if args.cluster is not None:
        try:
            cluster_class(args.cluster)
        except ValueError as e:
            raise CommandError(str(e)) from None
    return scheduler_address(args.scheduler, args.cluster, exp.execution)


def remote(args):
    """Whether the runs go to Dask workers (``--scheduler`` or ``--cluster``)."""
    return args.scheduler is not None or args.cluster is not None
