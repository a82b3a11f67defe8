"""Diagnosis outputs: ``report.json``, ``report.md``, PNG plots and the extended parameter file."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import NullLocator

from plant_model.axis import save_axis
from discrepancy.analysis import spectrum
from discrepancy.apvsea import UNITS
from discrepancy.diagnose import Diagnosis

PARAMS_FILE = "extended_params.json"
PLOTS = ("replay.png", "residual_vs_state.png", "spectrum.png", "candidates.png")


def _subplots(*grid, figsize, **kwargs):
    """A figure on its own Agg canvas (no pyplot state, no backend switch) and its axes."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(*grid, **kwargs)


def _margins(fig, left: float, right: float, bottom: float, top: float, hspace: float = 0.2,
             wspace: float = 0.2) -> None:
    """Fixed margins [inch] and gaps (``hspace``, ``wspace`` [inch], between axes) instead of
    ``tight_layout``: the layout pass measured every tick label once more, about a third of
    a figure's drawing time (1.3 of 4 s for an APVSEA report's four figures)."""
    w, h = fig.get_size_inches()
    gs = fig.axes[0].get_subplotspec().get_gridspec()
    rows, cols = gs.get_geometry()
    aw = (w - left - right - (cols - 1) * wspace) / cols
    ah = (h - bottom - top - (rows - 1) * hspace) / rows
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        wspace=wspace / aw, hspace=hspace / ah)


def write(diag: Diagnosis, out: str | Path) -> dict[str, Path]:
    """Write every output of ``diag`` into directory ``out`` (created); return the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {name: out / name for name in ("report.json", "report.md", PARAMS_FILE, *PLOTS)}
    apvsea = diag.report["model"] == "apvsea"
    if apvsea:
        paths[PARAMS_FILE].write_text(json.dumps(diag.extra["params_file"], indent=2) + "\n")
    else:
        save_axis(diag.extended.model, paths[PARAMS_FILE])
    report = {**diag.report, "extended": {**diag.report["extended"], "params_file": PARAMS_FILE}}
    paths["report.json"].write_text(json.dumps(report, indent=2, default=float) + "\n")
    _plot_replay(diag, paths["replay.png"])
    _plot_state(diag, paths["residual_vs_state.png"])
    _plot_spectrum(diag, paths["spectrum.png"])
    _plot_candidates(diag, paths["candidates.png"])
    paths["report.md"].write_text(markdown_apvsea(report) if apvsea else markdown(report))
    return paths


def _channels(diag: Diagnosis, key: str) -> dict:
    """``{channel: (replay, unit)}`` of a replay (the axis has the one channel ``y``)."""
    rep = diag.replays[key]
    if hasattr(rep, "channels"):
        return {c: (r, UNITS[c]) for c, r in rep.channels.items()}
    return {"y": (rep, "m")}


def _states(diag: Diagnosis) -> list[tuple[np.ndarray, str]]:
    """State signals of the held-out record to plot the residual against."""
    h = diag.held
    if diag.report["model"] == "apvsea":
        return [(h.w_o, "link speed omega_o [rad/s]"), (h.y["x"], "spring compression x [m]"),
                (h.y["theta_o"], "link angle theta_o [rad]")]
    return [(h.v, "velocity [m/s]"), (h.y, "position y [m]")]


def _plot_replay(diag: Diagnosis, path: Path) -> None:
    dt = diag.held.dt
    base, ext = _channels(diag, "baseline_held"), _channels(diag, "extended_held")
    fig, ax = _subplots(2 * len(base), 1, figsize=(10, 3 + 2.2 * len(base)), sharex=True, squeeze=False)
    ax = ax[:, 0]
    for i, (ch, (rb, unit)) in enumerate(base.items()):
        t, y, pb, pe = rb.index.ravel() * dt, rb.y.ravel(), rb.pred.ravel(), ext[ch][0].pred.ravel()
        top, bottom = ax[2 * i], ax[2 * i + 1]
        top.plot(t, y, "k", lw=1.2, label="measured")
        top.plot(t, pb, "C0", lw=0.8, label="calibrated nominal (windowed replay)")
        top.plot(t, pe, "C3", lw=0.8, ls="--", label="extended")
        top.set_ylabel(f"{ch} [{unit}]")
        bottom.plot(t, y - pb, "C0", lw=0.8, label="residual, calibrated nominal")
        bottom.plot(t, y - pe, "C3", lw=0.8, label="residual, extended")
        bottom.set_ylabel(f"measured - model [{unit}]")
        if i == 0:
            top.legend(loc="best", fontsize=8)
            bottom.legend(loc="best", fontsize=8)
    ax[-1].set_xlabel("time from start of held-out data [s]")
    fig.suptitle(f"held-out replay ({diag.report['gain']['on']})", fontsize=9)
    _margins(fig, left=0.95, right=0.15, bottom=0.5, top=0.35, hspace=0.25)
    fig.savefig(path, dpi=110)


def _plot_state(diag: Diagnosis, path: Path) -> None:
    base, ext = _channels(diag, "baseline_held"), _channels(diag, "extended_held")
    states = _states(diag)
    fig, ax = _subplots(len(base), len(states), figsize=(4.5 * len(states), 3.2 * len(base)),
                           sharey="row", squeeze=False)
    for i, ch in enumerate(base):
        for rep, colour, label in ((base[ch][0], "C0", "calibrated nominal"), (ext[ch][0], "C3", "extended")):
            idx = rep.index.ravel()
            e = rep.residual.ravel()
            step = max(1, e.size // 4000)
            for j, (signal, _) in enumerate(states):
                ax[i, j].plot(signal[idx][::step], e[::step], ".", ms=2, color=colour, label=label)
        ax[i, 0].set_ylabel(f"{ch} residual [{base[ch][1]}]")
    for j, (_, name) in enumerate(states):
        ax[-1, j].set_xlabel(name)
    ax[0, 0].legend(fontsize=8)
    _margins(fig, left=0.95, right=0.15, bottom=0.5, top=0.15, hspace=0.4, wspace=0.1)
    fig.savefig(path, dpi=110)


def _plot_spectrum(diag: Diagnosis, path: Path) -> None:
    base, ext = _channels(diag, "baseline_held"), _channels(diag, "extended_held")
    fig, ax = _subplots(1, len(base), figsize=(6 * len(base), 4), squeeze=False)
    for i, ch in enumerate(base):
        for rep, colour, label in ((base[ch][0], "C0", "calibrated nominal"), (ext[ch][0], "C3", "extended")):
            f, p = spectrum(rep, diag.held.dt)
            ax[0, i].semilogy(f[1:], p[1:], color=colour, label=label)
        ax[0, i].yaxis.set_minor_locator(NullLocator())    # decades labelled; minor ticks cost seconds to draw
        ax[0, i].set_xlabel("frequency [Hz]")
        ax[0, i].set_ylabel(f"{ch} residual PSD [{base[ch][1]}^2/Hz]")
    ax[0, 0].legend(fontsize=8)
    _margins(fig, left=0.95, right=0.15, bottom=0.5, top=0.15, wspace=0.75)
    fig.savefig(path, dpi=110)


def _plot_candidates(diag: Diagnosis, path: Path) -> None:
    cands = diag.report["candidates"]
    r_model = diag.report["model"]
    fig, ax = _subplots(figsize=(7, 3.5))
    names = [c["effect"] if r_model == "axis" else f"{c['effect']}\n({c['location']})" for c in cands]
    ve = [100 * max(c["evidence"]["variance_explained"], 0.0) for c in cands]
    colours = ["C2" if c["evidence"]["accepted"] else "0.6" for c in cands]
    ax.barh(names[::-1], ve[::-1], color=colours[::-1])
    ax.set_xlabel("training residual variance explained alone [%] (green: accepted)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def markdown(r: dict) -> str:
    """The human-readable report of a ``report.json`` dictionary."""
    g, b, e = r["gain"], r["baseline"], r["extended"]
    lines = [
        f"# Diagnosis ({r['model']} model): verdict **{r['verdict']}**", "",
        f"Training data: {r['data']['train']} ({r['data']['train_samples']} samples, dt = "
        f"{_fmt(r['data']['dt_s'])} s). Gain measured on: {g['on']}.", "",
        *_conventions(r),
        f"Replay: multiple shooting over windows of {_fmt(r['data']['window_s'])} s, each started from "
        "the measured position with its initial state fitted, so that a free integrator cannot drift.", "",
        "## What the calibrated nominal model gets wrong", "",
        "| model | params | RMSE held-out [m] | fit % |", "|---|---|---|---|",
        f"| nominal (rig file) | {_params(r['nominal']['params'])} | {_fmt(r['nominal']['rmse'])} | |",
        f"| calibrated nominal | {_params(b['params'])} | {_fmt(b['rmse'])} | {b['fit_pct']:.2f} |",
        f"| extended | {_params(e['params'])}; {_effects(e['effects'])} | {_fmt(e['rmse'])} | {e['fit_pct']:.2f} |",
        "",
        f"Calibrated residual: {_fmt(b['rmse_train'])} m on the training data, "
        f"{b['ratio_to_noise']:.1f} x the measurement noise floor ({_fmt(r['noise_rms'])} m); "
        f"dominant residual frequency {b['spectrum_peak_hz']:.2f} Hz.", "",
        "Where the residual concentrates (rms inside the region / rms overall):", "",
        "| region | share of samples | calibrated nominal | extended |", "|---|---|---|---|",
    ]
    for name, reg in b["regions"].items():
        lines.append(f"| {name} | {100 * reg['share_of_samples']:.1f} % | {reg['concentration']:.2f} | "
                     f"{e['regions'][name]['concentration']:.2f} |")
    lines += ["", "![replay](replay.png)", "", "![residual vs state](residual_vs_state.png)", "",
              "![spectrum](spectrum.png)", ""]
    lines += _candidates_and_cause(r, with_location=False)
    lines += ["", "## Gain", "",
              f"RMSE on {g['on']}: {_fmt(g['rmse_baseline'])} m (calibrated nominal) -> "
              f"{_fmt(g['rmse_extended'])} m (extended): **{g['rmse_reduction_pct']:.1f} %** reduction.", ""]
    if "fmu" in r:
        f = r["fmu"]
        lines += [f"Extended model through `{f['fmu']}` ({f['master']}, {f['seconds']:.2f} s of the held-out "
                  f"input from its first state): **{'confirmed' if f['confirmed'] else 'NOT confirmed'}** "
                  f"against the FMI-free core, max |difference| {_fmt(f['max_abs_diff_y'])} m.", ""]
    lines += [f"Extended model parameters: `{e['params_file']}`.", "",
              "Rules: " + ", ".join(f"{k} = {v}" for k, v in r["rules"].items()) + ".", ""]
    return "\n".join(lines)


def _conventions(r: dict) -> list[str]:
    """The conventions check (sign, unit, offset of each channel) and the noise floor's method."""
    c = r.get("conventions")
    lines = []
    if c:
        lines.append("Conventions checked before the fit: " + "; ".join(c["checked"]) + ".")
        if c["maps"]:
            lines.append("Channel expressions given with --map: "
                         + ", ".join(f"`{k}={v}`" for k, v in c["maps"].items()) + ".")
        for path, found in c["applied"].items():
            for f in found:
                lines.append(f"- **fixed** in {path} (--fix-conventions): `{f['fix']}` ({f['reason']})")
        if not c["applied"]:
            lines.append("No sign, unit or offset error found.")
        for path, found in c.get("despiked", {}).items():
            for g in found:
                lines.append(f"- **despiked** in {path} (--despike): column `{g['channel']}`, line {g['line']} "
                             f"(t = {g['time']:g} s): {_fmt(g['value'])} replaced by its neighbours' trend "
                             f"{_fmt(g['trend'])}")
        lines.append("")
    nf = r.get("noise_floor")
    if nf:
        lines += ["Noise floor: " + "; ".join(f"{ch} {_fmt(v['value'])} ({v['method']})" for ch, v in nf.items())
                  + " (methods: see discrepancy/analysis.py noise_floor).", ""]
    return lines


def _candidates_and_cause(r: dict, with_location: bool) -> list[str]:
    """The candidate table and the cause section of a report (both models)."""
    loc_head, loc_rule = ("location | ", "---|") if with_location else ("", "")
    lines = ["## Candidate effects (each alone on the calibrated model)", "",
             f"| effect | {loc_head}variance explained | dAIC | dBIC | params | accepted | why not |",
             f"|---|{loc_rule}---|---|---|---|---|---|"]
    for c in r["candidates"]:
        ev = c["evidence"]
        loc = f"{c['location']} | " if with_location else ""
        lines.append(f"| {c['effect']} | {loc}{100 * ev['variance_explained']:.1f} % | {ev['delta_aic']:.1f} | "
                     f"{ev['delta_bic']:.1f} | {_with_sigma(c['params'], ev['sigma'])} | "
                     f"{'yes' if ev['accepted'] else 'no'} | {'; '.join(ev['reasons'])} |")
    lines += ["", "![candidates](candidates.png)", "", "## Cause", ""]
    if r["causes"]:
        for c in r["causes"]:
            lines.append(f"- **{c['effect']}** ({c['location']}): {_with_sigma(c['params'], c['evidence']['sigma'])}"
                         f", explains {100 * c['evidence']['variance_explained']:.1f} % of the residual left "
                         f"before it, dBIC {c['evidence']['delta_bic']:.1f}")
    elif r["verdict"] == "none":
        lines.append("None: the calibrated nominal model is within the measurement noise.")
    else:
        lines.append("Unknown: the residual is structured but no library effect explains it "
                     f"(selected so far: {', '.join(r['selected']) or 'none'}, "
                     f"{100 * r['extended']['excess_variance_explained']:.0f} % of the excess variance).")
    return lines


def _params(p: dict) -> str:
    return ", ".join(f"{k} = {_fmt(v)}" for k, v in p.items())


def _effects(effects: dict) -> str:
    return "; ".join(f"{n}({_params(v)})" for n, v in effects.items()) or "no effects"


def _with_sigma(params: dict, sigma: dict) -> str:
    return ", ".join(f"{k} = {_fmt(v)}" + (f" +- {_fmt(sigma[k])}" if k in sigma else "")
                     for k, v in params.items())


def markdown_apvsea(r: dict) -> str:
    """The human-readable report of an APVSEA ``report.json`` dictionary."""
    g, b, e = r["gain"], r["baseline"], r["extended"]
    units = r["units"]
    lines = [
        f"# Diagnosis (apvsea model): verdict **{r['verdict']}**", "",
        f"Training data: {r['data']['train']} ({r['data']['train_samples']} samples, dt = "
        f"{_fmt(r['data']['dt_s'])} s). Gain measured on: {g['on']}.", "",
        *_conventions(r),
        f"Replay: the measured torque command through the FMI-free APVSEA core, in windows of "
        f"{_fmt(r['data']['window_s'])} s, each started from the measured state with its initial "
        "angles and speeds fitted, so that the motor's free integrator cannot drift.", "",
        "## What the calibrated nominal model gets wrong", "",
        f"Calibrated ({', '.join(b['calibrated'])}; the rest held at the rig's values):", "",
        "| parameter | rig | calibrated | +- | extended |", "|---|---|---|---|---|",
    ]
    for name, v in b["params"].items():
        lines.append(f"| {name} | {_fmt(r['nominal']['params'][name])} | {_fmt(v)} | "
                     f"{_fmt(b['sigma'].get(name, float('nan')))} | {_fmt(e['params'][name])} |")
    lines += ["", "Held-out RMSE per channel:", "",
              "| channel | noise floor | rig nominal | calibrated nominal | fit % | extended | fit % | reduction |",
              "|---|---|---|---|---|---|---|---|"]
    for c, ch in g["channels"].items():
        lines.append(f"| {c} [{units[c]}] | {_fmt(r['noise_rms'][c])} | {_fmt(r['nominal']['rmse'][c])} | "
                     f"{_fmt(ch['rmse_baseline'])} | {b['channels'][c]['fit_pct']:.2f} | {_fmt(ch['rmse_extended'])} | "
                     f"{e['channels'][c]['fit_pct']:.2f} | {ch['rmse_reduction_pct']:.1f} % |")
    lines += ["", f"Calibrated residual on the training data: {b['rmse_train_weighted']:.2f} x the noise floor "
              f"(noise-weighted over the three channels).", "",
              "Where the residual concentrates (rms inside the region / rms overall, calibrated nominal -> extended):", "",
              "| region | " + " | ".join(g["channels"]) + " |", "|---|" + "---|" * len(g["channels"])]
    for reg in next(iter(b["channels"].values()))["regions"]:
        cells = [f"{b['channels'][c]['regions'][reg]['concentration']:.2f} -> "
                 f"{e['channels'][c]['regions'][reg]['concentration']:.2f}" for c in g["channels"]]
        share = next(iter(b["channels"].values()))["regions"][reg]["share_of_samples"]
        lines.append(f"| {reg} ({100 * share:.0f} % of samples) | " + " | ".join(cells) + " |")
    lines += ["", "Dominant residual frequency: " + ", ".join(
        f"{c} {b['channels'][c]['spectrum_peak_hz']:.2f} Hz" for c in g["channels"]) + ".", "",
        "![replay](replay.png)", "", "![residual vs state](residual_vs_state.png)", "",
        "![spectrum](spectrum.png)", ""]
    lines += _candidates_and_cause(r, with_location=True)
    lines += ["", "## Gain", "",
              f"Noise-weighted RMSE on {g['on']}: {g['rmse_baseline']:.3f} (calibrated nominal) -> "
              f"{g['rmse_extended']:.3f} (extended): **{g['rmse_reduction_pct']:.1f} %** reduction "
              "(per channel in the table above).", "",
              "Supervisor's fault-free residual band on the held-out data (p99 of |r|; rig nominal -> calibrated "
              "-> extended):", "",
              "| ARR | unit | rig nominal | calibrated | extended | reduction total |", "|---|---|---|---|---|---|"]
    for name, a in r["band"]["arrs"].items():
        lines.append(f"| {name} | {a['unit']} | {_fmt(a['rig_nominal']['p99'])} | {_fmt(a['calibrated']['p99'])} | "
                     f"{_fmt(a['extended']['p99'])} | {a['p99_reduction_pct']['total']:.1f} % |")
    if "fmu" in r:
        f = r["fmu"]
        lines += ["", f"Extended model through the plant FMU ({f['master']}, {f['seconds']:.2f} s from rest at "
                  f"theta_o = {f['theta_o_start']:.3f} rad with the measured torque): "
                  f"**{'confirmed' if f['confirmed'] else 'NOT confirmed'}** against the FMI-free core; max |difference| "
                  "of the true outputs: " + ", ".join(f"{c} {_fmt(v['max_abs_diff_true'])}" for c, v in f["channels"].items())
                  + "."]
    lines += ["", f"Extended model parameters (plant parameter names, for `apvsea simulate --params`): "
              f"`{e['params_file']}`.", "",
              "Rules: " + ", ".join(f"{k} = {v}" for k, v in r["rules"].items()) + ".", ""]
    return "\n".join(lines)
