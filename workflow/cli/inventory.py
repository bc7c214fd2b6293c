"""Handlers of the result-browsing verbs: list (campaigns, variants, states, disk use) and gc
(remove what no current configuration or code can reuse)."""
from pathlib import Path

from ..analysis.study import study_specs
from ..campaign.config import CommandError, ConfigError, load_experiments
from ..campaign.executor import campaign_specs
from ..campaign.inventory import campaigns, garbage, size_of
from ..campaign.labtest import TESTS, lab_specimens
from ..campaign.live import read_progress
from ..campaign.run import bed_cache, run_path
from ..discrepancy.signatures import plan as signature_plan
from ..scenario.bed import bed_key
from .logs import log


def _megabytes(n):
    return f"{n / 1e6:.1f} MB"


def _specs_of(exp, where):
    """``specs_of(campaign, preset, overrides)`` for :func:`~..campaign.inventory.campaigns`."""
    def specs_of(campaign, preset, overrides):
        if campaign != exp.name or preset not in exp.presets:
            return None
        try:
            return campaign_specs(exp, preset, where, overrides)
        except ConfigError:
            return None  # overrides the current schema no longer takes
    return specs_of


def list_results(args):
    exp = load_experiments(args.config)
    entries = campaigns(args.results, _specs_of(exp, args.config))
    listed = set()
    for e in entries:
        if e.error:
            print(f"{e.campaign}/{e.preset}  {e.path.name}: {e.error}")
            continue
        specs = _specs_of(exp, args.config)(e.campaign, e.preset, e.overrides) or []
        listed |= {run_path(s, args.results) for s in specs}
        what = f"variant {e.variant}: {e.overrides}" if e.variant else "the campaign"
        counts = ", ".join(f"{n} {state}" for state, n in e.states.items())
        print(f"{e.campaign}/{e.preset}  {what}\n    {e.path.name}: {sum(e.states.values())} "
              f"runs ({counts}); {_megabytes(e.bytes)}")
    if not entries:
        print(f"no campaign file under {args.results}")
    beds = sorted(bed_cache(args.results).glob("bed-*.npz"))
    print(f"settled beds: {len(beds)} ({_megabytes(size_of(beds))}) in {bed_cache(args.results)}")
    others = [p for p in Path(args.results).glob("*/*/runs/*.nc") if p not in listed]
    print(f"other run files (studies, signatures, calibrations, single runs): {len(others)} "
          f"({_megabytes(size_of(others))})")
    return 0


def _needed_beds(exp, where, results):
    """Bed keys of every run of the current configuration: the presets' campaigns, their
    variants on disk, the studies, the signatures and the lab tests' specimens."""
    specs = []
    for preset in exp.presets:
        try:
            specs += campaign_specs(exp, preset, where)
            specs += [s for _, _, points in signature_plan(exp, preset, None, where)[1].values()
                      for ss in points for s in ss]
            for test in TESTS:
                specs += lab_specimens(exp, preset, test, exp.campaign.models, where)
        except (ConfigError, ValueError):
            continue
    for e in campaigns(results, lambda *_: None):
        specs += _specs_of(exp, where)(e.campaign, e.preset, e.overrides) or []
    for study in exp.studies.values():
        try:
            specs += [s for _, s in study_specs(exp, study, study.preset or exp.default_preset,
                                                where)]
        except ConfigError:
            continue
    return {bed_key(s.base) for s in specs}


def gc(args):
    exp = load_experiments(args.config)
    records = Path(args.results).glob("*/*/runs/*.progress.json")
    live = [r["run"] for r in map(read_progress, records) if r is not None]
    if live:
        raise CommandError(f"gc: {len(live)} runs in flight under {args.results} "
                           f"({', '.join(live)}): their beds and checkpoints may not be listed "
                           "yet; run gc when they end")
    files, total = garbage(args.results, _needed_beds(exp, args.config, args.results))
    for f in files:
        print(("would remove " if args.dry_run else "remove ") + str(f))
    if not args.dry_run:
        for f in files:
            f.unlink(missing_ok=True)
    verb = "would free" if args.dry_run else "freed"
    log.info(f"{len(files)} files, {verb} {_megabytes(total)}")
    return 0
