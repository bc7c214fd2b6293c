"""Extend the model where the diagnosis says it is wrong, and measure the gain on held-out data.

For the diagnosed effect(s), every extension of the catalogue (:mod:`.causes`) is tried:
its one parameter is calibrated (:mod:`.calibrate`) on a calibration subset of conditions, the
whole campaign matrix is re-run with the calibrated value (a campaign variant), and the
relative error of eq. (1) is compared before and after on the conditions *not* used for the
calibration. The variant is diagnosed again: a good extension leaves no effect behind. The
best extension is one that leaves none, and among those the one of the lowest held-out error
(a parameter that trades the diagnosed bias for another systematic error, such as a friction
angle pushed to its bound that fits the mean but leaves a speed trend, ranks after it).

Calibration subsets (DESIGN 6.2): the study calibrated on the medium sweep at 2 m/s; an effect
is identifiable only if the subset spans its factor, so speed effects add the slowest speed
and width effects (and an additive offset, whose share falls with the draught) the tool whose
width differs most from the medium sweep's; an effect of one tool adds that tool. Extensions
of the bond strength act on the cohesive model only, so they calibrate on its conditions. Besides
the extensions of the diagnosed effect, the uniform parameters (contact stiffness, friction
angle: the extensions of ``scale``) are always tried: a wrong friction angle, for one, biases
wide and narrow tools differently and so shows up as a width trend.
"""
import numpy as np

from .calibrate import Parameter, calibrate
from ..campaign.executor import campaign_specs, execute_campaign
from .causes import CAUSES, MECHANISMS, cause_of
from ..campaign.config import get_path
from ..analysis.conditions import diagnosis_input, matrix_conditions, simulated_from_campaign
from ..campaign.dataset import campaign_dataset
from .diagnose import diagnose
from .effects import TOOL_LEVEL
from ..analysis.relerror import unsigned_error

CALIBRATION_TOOL, CALIBRATION_SPEED = "medium", 2.0


def calibration_conditions(effects, extension, exp, widths, chosen=None):
    """The (tool, speed, model) conditions an extension is calibrated on for ``effects``:
    ``chosen`` (the user's) if given, else the default subset; an extension of the cohesive
    model keeps the cohesive conditions only."""
    c = exp.campaign

    def applies(model):
        return extension.acts_on(exp.models[model].law)

    if chosen:
        return sorted(cond for cond in chosen if applies(cond[2]))
    tool = CALIBRATION_TOOL if CALIBRATION_TOOL in c.tools else c.tools[0]
    speed = CALIBRATION_SPEED if CALIBRATION_SPEED in c.speeds else max(c.speeds)
    points = {(tool, speed)}
    if any(e.startswith("speed") for e in effects):
        points.add((tool, min(c.speeds)))
    if any(e.startswith("width") or e == "offset" for e in effects):
        other = max(c.tools, key=lambda t: abs(widths[t] - widths[tool]))
        points.add((other, speed))
    for e in effects:  # an effect of one tool: that tool beside the reference
        if e.startswith(TOOL_LEVEL) and e[len(TOOL_LEVEL):] in c.tools:
            points.add((e[len(TOOL_LEVEL):], speed))
    return sorted((t, v, m) for t, v in points for m in c.models if applies(m))


def extensions_to_try(effects, chosen=None):
    """Extension names for the verdict's ``effects``: ``chosen`` if given, else the
    catalogue's for each effect followed by the uniform parameters (a wrong friction angle,
    for one, bends a shape too); none for ``["none"]``."""
    if chosen:
        return list(dict.fromkeys(chosen))
    names = list(dict.fromkeys(x for e in effects for x in cause_of(e)["mechanisms"]))
    if effects != ["none"]:
        names += [x for x in CAUSES["scale"]["mechanisms"] if x not in names]
    return names


def _current_value(specs, extension):
    """The value the extension's parameter has in the campaign (its first run of a model the
    extension acts on; a parameter that is off has its ``off`` value); None when unknown or
    off the extension's (log) scale."""
    spec = next((s for s in specs if extension.acts_on(s.model.law)), None)
    try:
        value = get_path(spec.model_dump(), extension.parameter) if spec else None
    except KeyError:
        return None
    value = extension.off if value is None else value
    if not isinstance(value, (int, float)) or (extension.log and value <= 0):
        return None
    return float(value)


def _re(table, keys):
    """Unsigned RE [%] of eq. (1) of a diagnosis-input table over the conditions ``keys``."""
    sel = table[[(r.tool, round(r.speed_m_s, 6), r.model) in keys for r in table.itertuples()]]
    return unsigned_error(sel.simulated_N, sel.measured_N) if len(sel) else float("nan")


def trial_rank(trial):
    """Sort key of an extension's trial: those that leave no effect behind first, then by the
    held-out relative error [%]."""
    return bool(trial["rediagnosis"]["effect"]), trial["re_after"]


def improve(exp, preset, measured, diagnosis, results, widths, config_dir=".", jobs=1,
            threads=None, on_outcome=None, on_phase=None, where="experiments.yaml",
            calibrate_on=None, extensions=None):
    """Try the catalogue's extensions for the verdict of ``diagnosis``; returns a JSON-able
    dict (see the module docstring) with the best extension first in ``extension``.
    ``calibrate_on`` [(tool, speed, model)] replaces the default calibration subset,
    ``extensions`` (names of :data:`.causes.MECHANISMS`) the catalogue's choice."""
    effects = diagnosis.verdict["effect"] or ["none"]
    # an effect the design cannot tell from others stands for its whole group
    groups = {g[0]: g for g in diagnosis.verdict.get("ambiguous", [])}
    effects = [e for name in effects for e in groups.get(name, [name])]
    names = extensions_to_try(effects, extensions)
    base_specs = campaign_specs(exp, preset, where)
    conditions = matrix_conditions(base_specs, widths)
    before = diagnosis_input(simulated_from_campaign(campaign_dataset(base_specs, results),
                                                     conditions), measured)
    trials, skipped = [], []
    for name in names:
        ext = MECHANISMS[name]
        cal_conditions = calibration_conditions(effects, ext, exp, widths, calibrate_on)
        if not cal_conditions:
            skipped.append(dict(extension=name, reason="no calibration condition of a model "
                                                       "it acts on"))
            continue
        models = {m: exp.models[m].law for m in exp.campaign.models}
        cal = calibrate(exp, preset, [Parameter.of(ext, models)],
                        cal_conditions, measured, results, config_dir, jobs, threads,
                        on_outcome=on_outcome, on_phase=on_phase,
                        start=_current_value(base_specs, ext))
        overrides = ext.overrides(cal.values[0], models)
        specs = campaign_specs(exp, preset, where, overrides)
        execute_campaign(specs, results, config_dir, jobs, threads, None, on_outcome, on_phase)
        after = diagnosis_input(simulated_from_campaign(campaign_dataset(specs, results),
                                                        conditions), measured)
        calibrated = {(t, round(v, 6), m) for t, v, m in cal_conditions}
        heldout = sorted({(r.tool, round(r.speed_m_s, 6), r.model) for r in before.itertuples()}
                         - calibrated)
        keys = set(heldout)
        rediagnosis = diagnose(after)
        trials.append(dict(
            extension=name, parameter=ext.parameter, value=cal.values[0],
            calibration_conditions=[list(c) for c in cal_conditions],
            heldout_conditions=[list(c) for c in heldout],
            re_before=_re(before, keys), re_after=_re(after, keys),
            rediagnosis=rediagnosis.verdict, calibration=cal.to_json(),
            residuals_after=after.assign(r=np.log(after.simulated_N / after.measured_N))
            .to_dict(orient="records")))
    if not trials:
        why = (f"the verdict is {' + '.join(effects)!r}: the catalogue has no implemented extension for it"
               if not names else "no extension could be calibrated (see skipped)")
        return dict(extension=None, parameter=None, value=None, calibration_conditions=[],
                    heldout_conditions=[], re_before=None, re_after=None,
                    rediagnosis=diagnosis.verdict, trials=[], skipped=skipped, note=why)
    best = min(trials, key=trial_rank)
    return dict({k: best[k] for k in ("extension", "parameter", "value", "calibration_conditions",
                                      "heldout_conditions", "re_before", "re_after",
                                      "rediagnosis")},
                diagnosed_effect=diagnosis.verdict["effect"], trials=trials, skipped=skipped)
