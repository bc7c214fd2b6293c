"""The campaign report: ``results/<campaign>/<preset>/report.md`` and a self-contained HTML.

It gathers what a campaign produced: the relative-error table (when measured data are
given), the figures (draught against travel, means against measurements, the error heat map,
surface profiles, the coordination view and the 3-D bed view of the calibration run, the
studies' curves and tornado charts), the validity of the runs (contact overlaps, a steady
window that is steady), the diagnosis when one was made, and the provenance of every run.
"""
import base64
import json
import re
from pathlib import Path

import markdown
import numpy as np
import pandas as pd
import xarray as xr

from ..analysis.analytic import asabe_d497_draught
from ..analysis.labtest import KINDS, measured_fits, repose_summary, shear_summary
from ..analysis.measured import load_series
from ..analysis.relerror import compare, signed_error, to_markdown
from ..campaign.executor import DONE, run_state
from ..campaign.run import run_path
from ..campaign.storage import write_text_atomic
from ..discrepancy.diagnose import where_words
from ..discrepancy.evidence import blocks_sentence
from ..discrepancy.pattern import pattern_summary, pattern_table
from ..discrepancy.protocol import (chosen_text, improvement_header, values_text,
                                    why_not_compared)
from ..discrepancy.signatures import read_signatures
from ..scenario.contact_overlaps import SOFT_LIMIT
from ..scenario.steady_window import ALPHA, DRIFT_LIMIT
from . import figures, lab_figures

CALIBRATION = ("medium", 2.0, "cohesion")  # the study calibrated on the medium sweep at 2 m/s
FLAG_WORDS = {-1: "-", 0: "no", 1: "yes"}  # the campaign's non_stationary flag (-1: not run)
VERDICT_KEYS = ("effect", "estimate", "interval", "p_value", "model", "cause")  # in the text


class Report:
    """Markdown blocks and the figures they show, written under ``folder``."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.blocks = []

    def text(self, *lines):
        self.blocks.append("\n".join(lines))

    def figure(self, name, caption, draw, *args, **kwargs):
        """Draw a figure with ``draw(*args, path=..., **kwargs)`` into figures/<name>.png."""
        path = self.folder / "figures" / f"{name}.png"
        draw(*args, path=path, **kwargs)
        self.blocks.append(f"![{caption}](figures/{name}.png)\n\n*{caption}*")

    def markdown(self) -> str:
        return "\n\n".join(self.blocks) + "\n"

    def html(self, title) -> str:
        """The report as one HTML file with the figures embedded."""
        body = markdown.markdown(self.markdown(), extensions=["tables"])

        def embed(match):
            data = base64.b64encode((self.folder / match.group(1)).read_bytes()).decode()
            return f'src="data:image/png;base64,{data}"'

        body = re.sub(r'src="(figures/[^"]+\.png)"', embed, body)
        style = ("body{font-family:sans-serif;max-width:60em;margin:auto;padding:1em}"
                 "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:2px 6px}"
                 "img{max-width:100%}")
        return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{title}</title>"
                f"<style>{style}</style></head><body>{body}</body></html>\n")

    def write(self, title):
        md, html = self.folder / "report.md", self.folder / "report.html"
        write_text_atomic(md, self.markdown())
        write_text_atomic(html, self.html(title))
        return md, html


def _run_file(ctx, tool, speed, model):
    for spec in ctx.specs:
        if (spec.tool_name, spec.speed, spec.model_name) == (tool, speed, model):
            if run_state(spec, ctx.results) == DONE:
                return run_path(spec, ctx.results)
    done = [s for s in ctx.specs if run_state(s, ctx.results) == DONE]
    return run_path(done[0], ctx.results) if done else None


def _with_d497(conditions, widths_by_tool, depth):
    """``conditions`` plus the ASABE D497 sweep line at working depth ``depth`` [m] as a
    source (a reference, no scatter)."""
    first = conditions[conditions.source == conditions.source.iloc[0]]
    line = first.assign(source="ASABE D497", simulated_std_N=np.nan)
    line["simulated_N"] = [asabe_d497_draught(widths_by_tool[t], v, depth)
                           for t, v in zip(line.tool, line.speed_m_s)]
    line["signed_re_pct"] = signed_error(line.simulated_N, line.measured_N)
    return pd.concat([conditions, line], ignore_index=True)


def _measured_series(measured):
    """``{(tool, model, speed): DataFrame(travel_m, draught_N)}`` of the measured series."""
    d = measured.data
    rows = d[d.series.notna()] if "series" in d else d.iloc[:0]
    return {(r.tool, r.model, float(r.speed_m_s)): load_series(r.series)
            for r in rows.itertuples()} or None


def _table_section(report, ctx, errors):
    report.text("## Relative error (the study's Table 2 layout)", to_markdown(errors))
    report.figure("means_vs_measured", "Measured and simulated mean draught (+-1 std) per tool "
                  "and model (the study's figs 17-18), with the ASABE D497 sweep line (its "
                  "stated range is about +-50 %) as a reference",
                  figures.means_vs_measured,
                  _with_d497(errors.conditions, ctx.widths, ctx.specs[0].base.depth))
    report.figure("relative_error", "Signed relative error 100 (S - M)/M [%] per condition",
                  figures.relative_error_heatmap, errors)


def _calibration_section(report, ctx):
    path = _run_file(ctx, *CALIBRATION)
    if path is None:
        return
    with xr.open_dataset(path, engine="netcdf4") as run:
        run = run.load()
    a = run.attrs
    report.text(f"## One run: {a['tool']} sweep, {a['speed']:g} m/s, {a['model']} model",
                f"Draught {a['draught_mean']:.1f} +- {a['draught_std']:.1f} N over the steady "
                f"window (n = {a['draught_n']} samples); {a['n_clumps']} clumps, "
                f"{a['removed_clumps']} removed at placement; bonds broken {a['bonds_broken']} "
                f"of {a['bonds_created']}; dt = {a['dt']:.3g} s, {a['steps']} steps, "
                f"{a['wall_time']:.1f} s. File: `{path}`.")
    report.figure("surface_profiles", "Surface height across the bin before and after the pass "
                  "(the study's figs 9-10)", figures.surface_profiles, run)
    report.figure("coordination", "The bin after the pass coloured by coordination number "
                  "(the study's figs 15-16)", figures.coordination_view, run)
    report.figure("bed_view", "The bed and the tool at the end of the pass, every clump "
                  "coloured by its vertical displacement during the pass (red: lifted, blue: "
                  "sunk; mm): a 3-D view and a cross-section through the furrow at the bin's "
                  "middle", figures.bed_view, run)


def _study_sections(report, ctx):
    for path in sorted((ctx.folder / "studies").glob("*.nc")):
        with xr.open_dataset(path, engine="netcdf4") as ds:
            ds = ds.load()
        name = ds.attrs["study"]
        report.text(f"## Study: {name}", study_summary(ds))
        if ds.attrs["method"] == "oat":
            report.figure(f"study_{name}", f"Response of the mean draught in study {name} "
                          "(error bars: standard error of the mean; twin axis: wall time)",
                          figures.sensitivity_curve, ds.swap_dims(point="value"))
            if np.isfinite(ds.dissipated_per_metre.values).any():
                report.figure(f"study_{name}_dissipated", f"Energy dissipated per metre of "
                              f"travel in study {name}", figures.sensitivity_curve,
                              ds.swap_dims(point="value"), response="dissipated_per_metre")
        effects = _tornado_table(ds)
        if effects is not None:
            report.figure(f"tornado_{name}", f"Tornado chart of study {name}", figures.tornado,
                          effects)


def _tornado_table(ds):
    """The tornado input of a study: Morris mu*/sigma, or the OAT low/high response change."""
    first = dict(tool=0, speed=0, model=0)
    if "mu_star" in ds:
        sel = ds.isel(**first)
        return pd.DataFrame(dict(factor=sel.factor.values, mu_star=sel.mu_star.values,
                                 sigma=sel.sigma.values))
    y = ds.draught_mean.isel(**first).values
    if not np.any(np.isfinite(y)):
        return None
    base = np.nanmedian(y)
    return pd.DataFrame(dict(factor=[ds.attrs["parameter"]], low=[np.nanmin(y) - base],
                             high=[np.nanmax(y) - base]))


def _made_from(data, measured, path, verb):
    """Whether the result ``data`` (of ``path``, written by ``soilbin <verb>``) was made from
    the report's ``measured`` data, and the line that says from which file it was made."""
    made = data.get("measured")
    if made is None:
        return True, f"Measured data of `{path.name}`: not recorded (an earlier version)."
    if measured is not None and made["sha256"] != measured.provenance()["sha256"]:
        return False, (f"`{path.name}` was made from another measured file ({made['file']}) "
                       f"than this report's ({measured.path}): not shown; run `soilbin "
                       f"{verb} --measured {measured.path}` to have it here.")
    return True, f"Made from the measured file {made['file']} (sha256 {made['sha256'][:12]})."


def _diagnosis_section(report, ctx, measured):
    path = ctx.folder / "diagnosis.json"
    if not path.is_file():
        return
    data = json.loads(path.read_text())
    same, source = _made_from(data, measured, path, "diagnose")
    if not same:
        report.text("## Diagnosis: what the simulation gets wrong", source)
        return
    v = data["verdict"]
    report.text("## Diagnosis: what the simulation gets wrong", source, "",
                data.get("explanation", ""),
                *_misfit_lines(v.get("lack_of_fit")), *_outlier_lines(v.get("outliers")),
                "", f"Scatter between beds: {data.get('realisation_noise', 'not recorded')}.",
                "", "Verdict: " + ", ".join(f"{k} `{json.dumps(v.get(k))}`" for k in VERDICT_KEYS)
                + f" (the whole verdict: `{path.name}`).")
    report.figure("residuals", "Residuals ln(S/M) against each factor (error bars: 1 sd)",
                  figures.residual_plots,
                  pd.DataFrame(data["residuals"]).rename(columns={"sd_r": "r_sd"}))
    if data.get("causes"):
        rows = ["| cause | parameters | posterior |", "|---|---|---|"]
        rows += [f"| {c['mechanism']} | {', '.join(f'`{k}`' for k in c['parameters'])} | "
                 f"{c['posterior']:.3f} |" for c in data["causes"][:8]]
        report.text("### Causes by posterior probability",
                    "From the signatures of the catalogue's mechanisms (`soilbin "
                    "signatures`); see the explanation above for the values and for the "
                    "mechanisms this design cannot tell apart. "
                    + blocks_sentence(data.get("evidence", {})), "", *rows)


def _improve_section(report, ctx, measured):
    """The honest-gain protocol of ``soilbin improve``: folds, candidates, placebo, choice."""
    path = ctx.folder / "improve.json"
    if not path.is_file():
        return
    result = json.loads(path.read_text())
    if "protocol" not in result:  # written by an earlier version
        return
    same, source = _made_from(result, measured, path, "improve")
    if not same:
        report.text("### Model extensions: calibrated, chosen and tested out of sample", source)
        return
    rows = ["| candidate | calibrated values (+- se) | selection RE [%] | test RE before "
            "[%] | after [%] | gain 95 % CI | placebo test RE [%] | gain over placebo 95 % CI |",
            "|---|---|---|---|---|---|---|---|"]
    for c in result["candidates"]:
        if c["status"] != "ok":
            rows.append(f"| {c['mechanism']} | {c['status']}: {why_not_compared(c)}; not "
                        f"compared | | | | | | |")
            continue
        bound = [m for m, b in c["at_bound"].items() if b]
        rows.append(f"| {c['mechanism']} | {values_text(c)}"
                    + (f" (end of trust range: {', '.join(bound)})" if bound else "")
                    + f" | {c['selection_re']:.1f} | {c['test_re_before']:.1f} | "
                    f"{c['test_re_after']:.1f} | [{c['gain_ci'][0]:.1f}, {c['gain_ci'][1]:.1f}]"
                    f" | {c['placebo_re']:.1f} | [{c['gain_over_placebo_ci'][0]:.1f}, "
                    f"{c['gain_over_placebo_ci'][1]:.1f}] |")
    report.text("### Model extensions: calibrated, chosen and tested out of sample",
                source, "", *[line + "\n" for line in improvement_header(result)],
                "Gain = test RE before - after, paired over the test conditions (bootstrap "
                "95 % interval); relative errors in %.", "", *rows, "",
                f"**{chosen_text(result)}**")
    chosen = result["chosen"]
    if chosen is not None:
        cond = pd.DataFrame(result["protocol"]["conditions"])
        before = cond.assign(r=np.log(cond.simulated_N / cond.measured_N))
        after = cond.assign(r=np.log(np.array(chosen["simulated_after_N"]) / cond.measured_N))
        fitted = chosen.get("fitted_on", "calibration").split("+")
        calibration = [(r.tool, r.speed_m_s, r.model) for r in cond.itertuples()
                       if r.fold in fitted]
        report.figure("improvement", f"Residuals before and after {chosen['mechanism']}",
                      figures.improvement, before, after, calibration, chosen["mechanism"])


def _signature_section(report, ctx):
    """The signatures of ``soilbin signatures`` and what they say of the study's pattern."""
    signatures = read_signatures(ctx.results, ctx.exp, ctx.preset)
    if signatures is None:
        return
    report.text("## Signatures of the catalogue's mechanisms",
                "How each mechanism changes ln(draught) per unit of its search axis (log10 "
                "of a log-scale parameter) at the campaign's value, from DEM runs at three "
                "points on the replicate beds (`soilbin signatures`).")
    report.figure("signatures", "Signatures d ln S / du per condition (error bars: standard "
                  "error between beds)", figures.signature_panels, signatures)
    laws = {m: ctx.exp.models[m].law for m in ctx.exp.campaign.models}
    try:
        table = pattern_table(signatures, laws)
    except ValueError as e:
        report.text("### The study's pattern", f"Not assessed: {e}.")
        return
    rows = ["| mechanism | verdict | contrast reachable | at | least-squares value | "
            "contrast there | r2 of Table 2 |", "|---|---|---|---|---|---|---|"]
    rows += [f"| {r.mechanism} | {r.verdict} | {r.reachable:+.2f} | {r.reachable_at:.4g} | "
             f"{r.value:.4g}{' (end of trust range)' if r.at_bound else ''} | "
             f"{r.contrast:+.2f} | {r.r2:.2f} |" for r in table.itertuples()]
    report.text("### The study's pattern: which mechanisms can produce it",
                pattern_summary(), "", *rows)


def _lab_datasets(ctx, test):
    """``{model: gathered dataset}`` of a lab test written by ``soilbin labtest``."""
    out = {}
    for path in sorted((ctx.folder / "labtests").glob(f"{test}_*.nc")):
        with xr.open_dataset(path, engine="netcdf4") as ds:
            out[ds.attrs["model"]] = ds.load()
    return out


def _lab_section(report, ctx):
    """The virtual lab tests, when ``soilbin labtest`` ran: the Mohr-Coulomb parameters of
    each soil model (and of the measured lab strengths, if given), the shear curves, the
    envelopes, the heaps."""
    shear, repose = _lab_datasets(ctx, "shear"), _lab_datasets(ctx, "repose")
    if not shear and not repose:
        return
    report.text("## Virtual lab tests",
                "On the particles, contact laws and parameters of the runs (`soilbin "
                "labtest`): triaxial tests in a cubical cell of frictionless planes, the "
                "angle of repose of heaps from a lifted cylinder. Standard errors: of the "
                "fit, from the specimens' scatter about the Mohr-Coulomb line (n - 2 degrees "
                "of freedom).")
    if shear:
        fits = {model: shear_summary(ds) for model, ds in shear.items()}
        named = ctx.lab_path()
        lab = ctx.measured_lab() if named is not None and named.is_file() else None
        measured = {model: measured_fits(lab, model) for model in shear} if lab else {}
        rows = [] if named is None or lab is not None else [
            f"Measured lab strengths: `{named}` not found.", ""]
        rows += ["| model | strength | source | c [Pa] | phi [deg] | tests |",
                 "|---|---|---|---|---|---|"]
        for model in shear:
            for kind in KINDS:
                for source, f in (("DEM", fits[model][kind]),
                                  ("measured", measured.get(model, {}).get(kind))):
                    if f is not None:
                        rows.append(f"| {model} | {kind} | {source} | {f.c:.0f} +- "
                                    f"{f.c_se:.0f} | {f.phi_deg:.1f} +- {f.phi_se_deg:.1f} | "
                                    f"{f.n} |")
        report.text("### Shear strength (Mohr-Coulomb)", *rows)
        report.figure("lab_shear_curves", "Triaxial tests: shear stress (sigma_1 - sigma_3) / 2 "
                      "and volumetric strain against axial strain (dots: the peaks)",
                      lab_figures.shear_curves, shear)
        report.figure("lab_mohr_coulomb", "Mohr circles at peak and the fitted Mohr-Coulomb "
                      "lines (peak solid, residual dashed; black: measured)",
                      lab_figures.mohr_coulomb_envelopes, shear, fits, lab, measured)
    if repose:
        rows = ["| model | angle of repose [deg] | heaps | within a heap [deg] |",
                "|---|---|---|---|"]
        for model, ds in repose.items():
            r = repose_summary(ds)
            rows.append(f"| {model} | {r['angle_deg']:.1f} +- {r['angle_se_deg']:.1f} | "
                        f"{r['heaps']} | +- {r['within_heap_se_deg']:.1f} |")
        report.text("### Angle of repose", *rows)
        report.figure("lab_heaps", "Heap surfaces against the distance from the axis, with "
                      "the mean slope", lab_figures.heap_profiles, repose)


def _misfit_lines(lof):
    """Markdown lines on the part of the error that no catalogue effect explains: the
    decomposition of what is left over factor levels and interactions, in words."""
    if not lof or not lof.get("detected"):
        why = ("" if not lof or lof.get("testable", True) else
               " (not testable here: the file's n counts samples of a force series, so the "
               "measured scatter gives no absolute level to exceed)")
        return ["", f"Lack of fit: none; what the verdict leaves is within the measured and "
                    f"simulated scatter{why}."] if lof else []
    rows = ["", f"**Lack of fit** (p = {lof['p_value']:.3g}): the verdict leaves more error than "
                "the measured and simulated scatter allow. Where it lies:", "",
            "| term | in words | share of what is left |", "|---|---|---|"]
    rows += [f"| `{term}` | {where_words(term)} | {100 * share:.0f} % |"
             for term, share in zip(lof["where"], lof["shares"])]
    if not lof["where"]:
        rows.append("| (none) | no single factor level or two-way interaction carries it | |")
    return rows


def _outlier_lines(outliers):
    """Markdown lines listing the conditions the verdict does not explain."""
    if not outliers:
        return []
    return ["", "**Conditions that do not fit** (studentised residual beyond the threshold "
                "corrected for the number of conditions): check the measurement and the run.", "",
            "| tool | speed [m/s] | moisture [%] | z |", "|---|---|---|---|"] + [
        f"| {o['tool']} | {o['speed_m_s']:g} | {o['moisture_pct']:g} | {o['z']:+.1f} |"
        for o in outliers]


def _done_conditions(campaign):
    """``(label, condition)`` of every done condition of the campaign dataset, in its order;
    the label is the table's first three cells."""
    for index in np.ndindex(*campaign.status.shape):
        c = campaign.isel(tool=index[0], speed=index[1], model=index[2])
        if c.status.item() == DONE:
            yield f"| {c.tool.item()} | {c.speed.item():g} | {c.model.item()} |", c


def _not_done_line(campaign, shown):
    """A line saying how many conditions are left out of a table of ``shown`` rows."""
    left = campaign.status.size - shown
    return [] if not left else ["", f"Left out: {left} of the {campaign.status.size} "
                                    "conditions, not done."]


def _pct(value):
    return f"{100 * value:.1f}" if np.isfinite(value) else "-"


def overlap_lines(campaign):
    """Markdown lines: the overlap table of the campaign and, when a 95th percentile exceeds
    SOFT_LIMIT, the warning of the soft-contact regime."""
    rows = ["| tool | speed [m/s] | model | soil-soil mean / p95 / max [%] | soil-tool mean / "
            "p95 / max [%] |", "|---|---|---|---|---|"]
    soft = []
    for label, c in _done_conditions(campaign):
        cells = []
        for kind in ("soil", "tool"):
            stats = [float(c[f"overlap_{kind}_{s}"]) for s in ("mean", "p95", "max")]
            cells.append(" / ".join(_pct(v) for v in stats))
            if stats[1] > SOFT_LIMIT:
                soft.append((stats[1], kind, label))
        rows.append(f"{label} {cells[0]} | {cells[1]} |")
    lines = ["### Contact overlaps",
             "Overlap relative to the smaller radius (the sphere's own against the tool), "
             "pooled over the samples of the steady window; mean over the replicate beds, the "
             "largest maximum.", "", *rows, *_not_done_line(campaign, len(rows) - 2)]
    if soft:
        worst, kind, label = max(soft)
        where = label.strip("| ").replace(" | ", " / ")
        lines += ["", f"**Warning: soft contacts.** In {len(soft)} of {2 * (len(rows) - 2)} "
                  f"cases (condition and kind of contact) the 95th percentile of the overlap "
                  f"exceeds {100 * SOFT_LIMIT:g} % of the radius (largest {100 * worst:.1f} %, "
                  f"soil-{kind} contacts of {where}). In this regime the draught is not a "
                  "property of the soil but of the contact stiffness: the packing ahead of the "
                  "tool yields by compressing its springs rather than by rearranging, so the "
                  "draught changes with Young's modulus, and with speed through the deeper "
                  "overlaps a faster tool drives. A draught calibrated at one modulus or one "
                  "speed does not carry over to another; raise the modulus (the time step "
                  "shrinks as 1/sqrt(E)) until the draught stops changing before reading it as "
                  "the soil's."]
    return lines


def stationarity_lines(campaign):
    """Markdown lines: the stationarity table of the steady windows and, when a condition is
    flagged, the warning that its mean depends on where the window sits."""
    level = f"{100 * (1 - ALPHA):g} %"
    rows = [f"| tool | speed [m/s] | model | slope [N/m] ({level} interval) | dof | change "
            "across the window [%] | last / first third | flagged beds | not steady |",
            "|---|---|---|---|---|---|---|---|---|"]
    flagged = []
    for label, c in _done_conditions(campaign):
        beds = c.non_stationary_replicate.values
        flag = int(c.non_stationary)
        if flag == 1:
            flagged.append(label.strip("| ").replace(" | ", " / "))
        rows.append(f"{label} {float(c.draught_slope):.0f} ({float(c.draught_slope_low):.0f} "
                    f"to {float(c.draught_slope_high):.0f}) | {int(c.draught_slope_dof)} | "
                    f"{_pct(float(c.draught_window_change))} | "
                    f"{float(c.draught_thirds_ratio):.2f} | {int(np.sum(beds == 1))} of "
                    f"{int(np.sum(beds >= 0))} | {FLAG_WORDS[flag]} |")
    lines = ["### Is the steady window steady?",
             f"Slope of draught against travel through the window's batch means, one line "
             f"through those of every replicate bed with an intercept per bed (dof: beds x "
             f"(batches - 1) - 1); a window is not steady when the slope's {level} interval "
             f"excludes 0 and the fitted change across the window exceeds "
             f"{100 * DRIFT_LIMIT:g} % of its mean. Flagged beds: the same test on each bed's "
             f"window alone.", "", *rows, *_not_done_line(campaign, len(rows) - 2)]
    if flagged:
        lines += ["", f"**Warning: not steady** in {len(flagged)} of {len(rows) - 2} conditions "
                  f"({', '.join(flagged)}): the draught drifts through the steady window, so "
                  "its mean depends on where the window sits and on the bin's length; compare "
                  "these conditions with care (`non_stationary` in `campaign.nc`, which the "
                  "diagnosis can read, and `draught_window_change` for the size of the drift)."]
    return lines


def _provenance_section(report, ctx, campaign):
    a = campaign.attrs
    rows = ["| tool | speed [m/s] | model | status | run id | draught [N] | wall time [s] |",
            "|---|---|---|---|---|---|---|"]
    for index in np.ndindex(*campaign.status.shape):
        c = campaign.isel(tool=index[0], speed=index[1], model=index[2])
        rows.append(f"| {c.tool.item()} | {c.speed.item():g} | {c.model.item()} | "
                    f"{c.status.item()} | {c.run_id.item()} | {c.draught_mean.item():.1f} | "
                    f"{c.run_wall_time.item():.1f} |")
    versions = ", ".join(f"{k.replace('_version', '')} {a[k]}" for k in a if k.endswith("_version"))
    report.text("## Provenance", f"git revision {a.get('git_revision')}; {versions}; engine "
                f"math {a.get('engine_math')}; seed "
                f"{a.get('seed')}; {a.get('runs_done')} of {a.get('runs_total')} runs done; "
                f"summed run wall time {a.get('run_wall_time_total', float('nan')):.0f} s. Full "
                f"parameters of every run: the `parameters` variable of `campaign.nc` and the "
                f"attributes of each run file.", "", *rows)


def build_report(ctx, measured=None):
    """Write the report of the campaign of ``ctx`` (an :class:`~..analysis.context.Context`);
    ``measured`` is a :class:`MeasuredData` or None. Returns the paths (md, html)."""
    campaign = ctx.campaign()
    report = Report(ctx.folder)
    a = campaign.attrs
    report.text(f"# soilbin report: campaign {a['campaign']!r}, preset {a['preset']!r}",
                f"{a['runs_done']} of {a['runs_total']} runs done. All quantities SI.")
    if measured is not None:
        errors = compare(ctx.simulated(), measured, ctx.analytic(), labels=("DEM", "analytic"))
        _table_section(report, ctx, errors)
    else:
        report.text("## Relative error", "No measured data given (`measured:` in the "
                    "experiments file or `--measured FILE`): no table.")
    report.text("## Draught against travel")
    report.figure("draught_vs_travel", "Draught against tool travel per tool and model, a line "
                  "per speed (the study's figs 11-14; dashed: measured series)",
                  figures.draught_vs_travel, campaign,
                  measured_series=_measured_series(measured) if measured is not None else None)
    report.text("## Validity of the runs", *overlap_lines(campaign), "",
                *stationarity_lines(campaign))
    _calibration_section(report, ctx)
    _study_sections(report, ctx)
    _diagnosis_section(report, ctx, measured)
    _improve_section(report, ctx, measured)
    _signature_section(report, ctx)
    _lab_section(report, ctx)
    _provenance_section(report, ctx, campaign)
    return report.write(f"soilbin {a['campaign']} {a['preset']}")


def study_summary(ds) -> str:
    """A Markdown table of a study: each point and condition with its response and cost."""
    lines = [f"Study {ds.attrs['study']!r} ({ds.attrs['method']}"
             + (f", {ds.attrs['parameter']}" if ds.attrs["parameter"] else "") + ")", "",
             "| point | tool | speed [m/s] | model | draught [N] | se [N] | dissipated [J/m] "
             "| dt [s] | steps | settle [s] | pass [s] |", "|" + "---|" * 11]
    for index in np.ndindex(*ds.draught_mean.shape):
        p = ds.isel(point=index[0], tool=index[1], speed=index[2], model=index[3])
        lines.append(
            f"| {p.value_label.item()} | {p.tool.item()} | {p.speed.item():g} | {p.model.item()} "
            f"| {p.draught_mean.item():.1f} +- {p.draught_std.item():.1f} "
            f"| {p.draught_se.item():.1f} | {p.dissipated_per_metre.item():.1f} "
            f"| {p.dt.item():.3g} | {p.steps.item():.0f} | {p.bed_wall_time.item():.1f} "
            f"| {p.wall_time.item():.1f} |")
    if "mu_star" in ds:
        lines += ["", "Morris screening of the mean draught (mu*, sigma, mu* 95 % conf) [N]:", "",
                  "| factor | tool | speed | model | mu* | sigma | conf |", "|" + "---|" * 7]
        for index in np.ndindex(*ds.mu_star.shape):
            p = ds.isel(factor=index[0], tool=index[1], speed=index[2], model=index[3])
            lines.append(f"| {p.factor.item()} | {p.tool.item()} | {p.speed.item():g} | "
                         f"{p.model.item()} | {p.mu_star.item():.1f} | {p.sigma.item():.1f} | "
                         f"{p.mu_star_conf.item():.1f} |")
    return "\n".join(lines)
