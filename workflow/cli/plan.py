"""Handlers of the planning verbs: show-config (the resolved parameters of runs, with units,
ids and what is cached), schema (the JSON schema of experiments.yaml) and completion (shell
completion scripts)."""
import json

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
from ..campaign.executor import campaign_specs, label, run_state
from ..campaign.run import bed_cache, run_id, run_path
from ..campaign.storage import write_text_atomic
from ..scenario.bed import bed_key
from .logs import log
from .main import build_parser


def _run_record(spec, results):
    bed = bed_key(spec.base)
    return dict(run=label(spec), replicate=spec.replicate, run_id=run_id(spec),
                run_file=str(run_path(spec, results)), state=run_state(spec, results),
                bed_key=bed, bed_cached=(bed_cache(results) / f"bed-{bed}.npz").exists())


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
