"""Physically hidden truths on DEM runs: the confusion table of the cause and the gain.

For each mechanism and trial, the measurement is made by the engine on other beds (seed
``101 + 10 trial``) with the mechanism moved to a hidden value drawn uniformly over its trust
range (the signature points widened by one step, inside its bounds), at least one step from
the campaign's value and a fifth of a step from every signature point and from the range's
ends; one measured pass per bed with a gamma noise of ``--cv``. The
simulation is the campaign of the experiments file on its own beds, its signatures those of
``--mechanism``. Each trial runs the protocol (:func:`soilbin.workflow.discrepancy.protocol.
assess`) and records the hidden value, the top cause with its posterior, whether the hidden
mechanism is named (first, or an indistinct rival of the first) or is a member of the first
(a pair), the evidence's estimate of it (posterior mean and 95 % interval on the calibration
and selection conditions, in the first hypothesis that holds it), the calibrated value and
standard error of the first candidate that holds it (alone or in a pair; fitted on the
calibration conditions), and the test errors before, after and of the placebo with the
interval of the gain. ``--shape TOOL`` adds out-of-catalogue trials: the truth is the
campaign on other beds with that tool's draught alone multiplied by exp(b), |b| uniform in
[0.15, 0.35] and its sign drawn (a shape no mechanism's signature has); the row records
whether "none of these" ranks first and whether a chosen candidate gains over the
placebo (``gain_over_placebo_low`` above 0). ``--verify surrogate`` takes the signature
curves' prediction at the calibrated values in place of the DEM re-run of the matrix (the
cause and the calibrated value are the same; the errors after are the surrogate's). The
signatures are those of ``--mechanism`` beside any the results folder holds (run
``soilbin signatures`` first for the whole catalogue). Rows go to ``--out``
(CSV, rewritten after every trial; the measured files beside it), and the per-mechanism
counts with every row to ``benchmarks/results/hidden_truth.jsonl`` at the end::

    python benchmarks/hidden_truth.py --config smoke/experiments.yaml --preset smoke \
        --mechanism soil_metal_friction --mechanism contact_damping --trials 5 \
        --verify surrogate --out ht/ht.csv --label "..."
"""
import argparse
import datetime
import json
import socket
import time
from pathlib import Path

import numpy as np
import pandas as pd

from results_log import record

from soilbin.workflow.analysis.conditions import (diagnosis_input, matrix_conditions,
                                                  simulated_from_campaign)
from soilbin.workflow.analysis.context import Context
from soilbin.workflow.analysis.measured import write_measured
from soilbin.workflow.campaign.dataset import campaign_dataset
from soilbin.workflow.campaign.executor import campaign_specs, execute_campaign
from soilbin.workflow.campaign.storage import write_text_atomic
from soilbin.workflow.discrepancy.causes import MECHANISMS
from soilbin.workflow.discrepancy.curves import curves, trust_range
from soilbin.workflow.discrepancy.evidence import NONE
from soilbin.workflow.discrepancy.improve import dem_model, mechanism_overrides
from soilbin.workflow.discrepancy.protocol import assess
from soilbin.workflow.discrepancy.signatures import (compute_signatures, current_value,
                                                     signature_points)

def hidden_value(mech, current, rng):
    """A moved value of the mechanism: drawn uniformly over the trust range of its signature
    (the points widened by one step), at least one step from the campaign's ``current`` (a
    parameter moved by one of the catalogue's physical steps or more: a change the evidence
    is asked to see), a fifth of a step or more from each signature point and from the trust
    range's ends (never a grid point or a search bound)."""
    values, _ = signature_points(mech, current)
    u = np.array([mech.to_unit(v) for v in values])
    low, high = trust_range(mech, u)
    here, margin = mech.to_unit(current), 0.2 * mech.step
    while True:
        x = rng.uniform(low + margin, high - margin)
        if abs(x - here) >= mech.step and np.min(np.abs(u - x)) >= margin:
            return mech.from_unit(x)


def measured_file(ctx, ds, conditions, cv, seed, path, factor=None, vertical_cv=None):
    """The measurement of the truth campaign ``ds`` on ``conditions``, written to ``path`` and
    read back as the CLI reads a measured file: one pass per truth bed, its draught times a
    gamma factor of mean 1 and coefficient of variation ``cv``, so that the measured mean and
    std carry the soil's bed-to-bed scatter as a soil-bin series over fresh soil does;
    ``factor(row)`` (default 1) multiplies a condition's truth. With ``vertical_cv`` the
    vertical force is measured too: each pass's, plus a normal error of ``vertical_cv`` times
    its draught (a dynamometer's cross-talk and noise)."""
    rng = np.random.default_rng(seed)
    rows = []
    for r in conditions.itertuples():
        at = dict(tool=r.tool, speed=r.speed_m_s, model=r.model)
        beds = ds.draught_mean_replicate.sel(**at).to_numpy()
        done = np.isfinite(beds)
        beds = beds[done] * (1.0 if factor is None else factor(r))
        passes = beds * rng.gamma(1.0 / cv**2, cv**2, len(beds))
        extra = {}
        if vertical_cv:
            v = (ds.vertical_mean_replicate.sel(**at).to_numpy()[done]
                 + vertical_cv * beds * rng.standard_normal(len(beds)))
            extra = dict(vertical_mean_N=v.mean(), vertical_std_N=v.std(ddof=1))
        rows.append(dict(tool=r.tool, width_m=r.width_m, speed_m_s=r.speed_m_s,
                         moisture_pct=r.moisture_pct, depth_m=r.depth_m,
                         draught_mean_N=passes.mean(), draught_std_N=passes.std(ddof=1),
                         n=len(passes), **extra))
    write_measured(pd.DataFrame(rows), path,
                   dict(synthetic="true", generator="benchmarks/hidden_truth.py",
                        note="one pass per bed of a DEM truth campaign"))
    return ctx.measured(path)


def surrogate_model(table, signatures):
    """``simulate({mechanism: value})`` by the signature curves on the conditions of ``table``:
    its simulated draught times the exponential of the curves' changes at the values."""
    found, _ = curves(signatures, table)

    def simulate(values):
        shift = sum(found[m].change([MECHANISMS[m].to_unit(v)])[0][0]
                    for m, v in values.items())
        return pd.DataFrame(dict(simulated_N=table.simulated_N * np.exp(shift),
                                 simulated_se_N=table.simulated_se_N * np.exp(shift)))

    return simulate


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--config", required=True)
    p.add_argument("--preset", required=True)
    p.add_argument("--results", default=None, help="default: results/ beside the config")
    p.add_argument("--mechanism", action="append", default=[], choices=sorted(MECHANISMS))
    p.add_argument("--shape", action="append", default=[], metavar="TOOL",
                   help="out-of-catalogue trials: this tool's draught alone is off")
    p.add_argument("--trials", type=int, default=5)
    p.add_argument("--cv", type=float, default=0.08)
    p.add_argument("--vertical-cv", type=float, default=None,
                   help="also measure the vertical force, with a normal error of this times "
                        "the draught per pass")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--verify", choices=("dem", "surrogate"), default="dem")
    p.add_argument("--out", required=True)
    p.add_argument("--label", default="")
    args = p.parse_args()
    config = Path(args.config)
    results = Path(args.results) if args.results else config.parent / "results"
    ctx = Context(argparse.Namespace(config=config, preset=args.preset, results=results))
    exp, widths, out = ctx.exp, ctx.widths, Path(args.out)
    models = {m: exp.models[m].law for m in exp.campaign.models}
    start = time.time()
    base = campaign_specs(exp, args.preset, str(config))
    execute_campaign(base, results, config.parent, args.jobs, args.threads)
    conditions = matrix_conditions(base, widths)
    simulated = simulated_from_campaign(campaign_dataset(base, results), conditions)
    signatures = compute_signatures(exp, args.preset, results, widths, config.parent, args.jobs,
                                    args.threads, args.mechanism, where=str(config))
    keys = list(zip(simulated.tool, simulated.speed_m_s.round(6), simulated.model))
    simulate = dem_model(exp, args.preset, results, widths, config.parent, args.jobs,
                         args.threads, where=str(config), keys=keys)
    rows = []

    def trial(name, kind, value, overrides, seed, factor=None, current=np.nan):
        """One trial: the truth campaign of ``overrides`` on the beds of ``seed`` (times
        ``factor``), its measurement, the protocol; its row."""
        specs = campaign_specs(exp, args.preset, str(config), {**overrides, "base.seed": seed})
        execute_campaign(specs, results, config.parent, args.jobs, args.threads)
        data = diagnosis_input(simulated, measured_file(
            ctx, campaign_dataset(specs, results), conditions, args.cv, 7 + (seed - 101) // 10,
            out.with_name(f"{out.stem}_{name}_{len(rows)}.csv"), factor, args.vertical_cv))
        result = assess(data, signatures, simulate if args.verify == "dem"
                        else surrogate_model(data, signatures))
        top, chosen = result["causes"][0], result["chosen"]
        row = dict(mechanism=name, kind=kind, trial=(seed - 101) // 10, hidden=value,
                   current=current,
                   top=top["mechanism"], top_posterior=top["posterior"],
                   chosen=chosen["mechanism"] if chosen else None,
                   test_re_before=result["protocol"]["test_re_before"],
                   test_re_after=chosen["test_re_after"] if chosen else np.nan,
                   placebo_re=result["placebo"]["test_re"],
                   gain_low=chosen["gain_ci"][0] if chosen else np.nan,
                   gain_high=chosen["gain_ci"][1] if chosen else np.nan,
                   gain_over_placebo_low=chosen["gain_over_placebo_ci"][0] if chosen
                   else np.nan)
        if kind == "mechanism":
            row.update(hidden_row(name, result))
        rows.append(dict(row, elapsed_s=time.time() - start))
        write_text_atomic(out, pd.DataFrame(rows).to_csv(index=False))
        print(rows[-1], flush=True)

    for k, name in enumerate(args.mechanism):
        mech = MECHANISMS[name]
        current = current_value(mech, base)
        for t in range(args.trials):
            value = hidden_value(mech, current, np.random.default_rng(1000 * k + t))
            trial(name, "mechanism", value, mechanism_overrides({name: value}, models),
                  101 + 10 * t, current=current)
    for k, tool in enumerate(args.shape):
        for t in range(args.trials):
            rng = np.random.default_rng(5000 + 1000 * k + t)
            size = rng.uniform(0.15, 0.35) * rng.choice([-1.0, 1.0])
            trial(f"shape:{tool}", "shape", size, {}, 101 + 10 * t,
                  lambda r, tool=tool, size=size: np.exp(size) if r.tool == tool else 1.0)
    record("hidden_truth", dict(
        label=args.label, preset=args.preset, verify=args.verify,
        vertical_cv=args.vertical_cv, host=socket.gethostname(),
        date=datetime.datetime.now().isoformat(timespec="seconds"), trials=args.trials,
        wall_s=round(time.time() - start, 1), per_mechanism=summary(pd.DataFrame(rows)),
        rows=json.loads(pd.DataFrame(rows).drop(columns="elapsed_s").to_json(orient="records"))))


def hidden_row(name, result):
    """The columns of a hidden mechanism's trial: whether it is named (first, or an
    indistinct rival of the first) or in the first (a pair), the evidence's estimate of it in
    the first hypothesis that holds it, and the calibrated value and standard error of the
    chosen candidate if it holds it (fitted on calibration and selection), else of the first
    candidate that holds it (alone or paired; fitted on calibration)."""
    ev, top = result["evidence"], result["causes"][0]
    chosen = result["chosen"]
    own = (chosen if chosen and name in chosen["mechanism"].split("+") else
           next((c for c in result["candidates"] if name in c["mechanism"].split("+")), None))
    path = MECHANISMS[name].parameter
    cause = next(d for d in ev["details"] if name in d["estimates"])
    ok = own is not None and own["status"] == "ok"
    return dict(named=top["mechanism"] == name or name in [d["rival"] for d in ev["indistinct"]],
                in_top=name in top["mechanism"].split("+"), estimated_as=cause["mechanism"],
                estimate=cause["estimates"][name]["value"],
                estimate_low=cause["estimates"][name]["low"],
                estimate_high=cause["estimates"][name]["high"],
                calibrated_as=own["mechanism"] if own else None,
                calibrated=own["values"][path] if ok else np.nan,
                calibrated_se=own["uncertainty"][path] if ok else np.nan)


def summary(frame):
    """Per hidden mechanism: trials, how often it ranks first, is named (first or an
    indistinct rival of the first) or is in the first (a pair), and how often its calibrated
    value lies within 25 % of the hidden one (and within half the move from the campaign's
    value, a stricter test where 25 % spans the range); per out-of-catalogue shape: how often
    "none of these" ranks first and how often no chosen candidate gains over the placebo."""
    out = {}
    for name, t in frame[frame.kind == "shape"].groupby("mechanism", sort=False):
        out[name] = dict(trials=len(t), none_first=int((t.top == NONE).sum()),
                         no_gain_over_placebo=int((~(t.gain_over_placebo_low > 0)).sum()))
    for name, t in frame[frame.kind == "mechanism"].groupby("mechanism", sort=False):
        def close(value):
            return int(((value - t.hidden).abs() <= 0.25 * t.hidden.abs()).sum())

        out[name] = dict(trials=len(t), first=int((t.top == name).sum()),
                         named=int(t.named.sum()), in_first=int(t.in_top.sum()),
                         calibrated_within_25_pct=close(t.calibrated),
                         estimate_within_25_pct=close(t.estimate),
                         calibrated_within_half_move=int(
                             ((t.calibrated - t.hidden).abs()
                              <= 0.5 * (t.hidden - t.current).abs()).sum()))
    return out


if __name__ == "__main__":
    main()
