"""Diagnosis outputs: ``report.json``, ``report.md``, PNG plots and the extended parameter file."""
from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from plant_model.axis import save_axis  # noqa: E402
from discrepancy.analysis import spectrum  # noqa: E402
from discrepancy.diagnose import Diagnosis  # noqa: E402

PARAMS_FILE = "extended_params.json"
PLOTS = ("replay.png", "residual_vs_state.png", "spectrum.png", "candidates.png")


def write(diag: Diagnosis, out: str | Path) -> dict[str, Path]:
    """Write every output of ``diag`` into directory ``out`` (created); return the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = {name: out / name for name in ("report.json", "report.md", PARAMS_FILE, *PLOTS)}
    save_axis(diag.extended.axis, paths[PARAMS_FILE])
    report = {**diag.report, "extended": {**diag.report["extended"], "params_file": PARAMS_FILE}}
    paths["report.json"].write_text(json.dumps(report, indent=2, default=float) + "\n")
    _plot_replay(diag, paths["replay.png"])
    _plot_state(diag, paths["residual_vs_state.png"])
    _plot_spectrum(diag, paths["spectrum.png"])
    _plot_candidates(diag, paths["candidates.png"])
    paths["report.md"].write_text(markdown(report))
    return paths


def _series(rep, dt):
    idx = rep.index.ravel()
    return idx * dt, rep.y.ravel(), rep.pred.ravel()


def _plot_replay(diag: Diagnosis, path: Path) -> None:
    dt = diag.held.dt
    fig, ax = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    t, y, pb = _series(diag.replays["baseline_held"], dt)
    _, _, pe = _series(diag.replays["extended_held"], dt)
    ax[0].plot(t, y, "k", lw=1.2, label="measured")
    ax[0].plot(t, pb, "C0", lw=0.8, label="calibrated nominal (windowed replay)")
    ax[0].plot(t, pe, "C3", lw=0.8, ls="--", label="extended")
    ax[0].set_ylabel("y [m]")
    ax[0].legend(loc="best", fontsize=8)
    ax[1].plot(t, y - pb, "C0", lw=0.8, label="residual, calibrated nominal")
    ax[1].plot(t, y - pe, "C3", lw=0.8, label="residual, extended")
    ax[1].set_ylabel("measured - model [m]")
    ax[1].set_xlabel("time from start of held-out data [s]")
    ax[1].legend(loc="best", fontsize=8)
    fig.suptitle(f"held-out replay ({diag.report['gain']['on']})", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_state(diag: Diagnosis, path: Path) -> None:
    fig, ax = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
    for key, colour, label in (("baseline_held", "C0", "calibrated nominal"), ("extended_held", "C3", "extended")):
        rep = diag.replays[key]
        idx = rep.index.ravel()
        e = rep.residual.ravel()
        step = max(1, e.size // 4000)
        ax[0].plot(diag.held.v[idx][::step], e[::step], ".", ms=2, color=colour, label=label)
        ax[1].plot(diag.held.y[idx][::step], e[::step], ".", ms=2, color=colour, label=label)
    ax[0].set_xlabel("velocity [m/s]")
    ax[1].set_xlabel("position y [m]")
    ax[0].set_ylabel("residual [m]")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_spectrum(diag: Diagnosis, path: Path) -> None:
    fig, ax = plt.subplots(figsize=(7, 4))
    for key, colour, label in (("baseline_held", "C0", "calibrated nominal"), ("extended_held", "C3", "extended")):
        f, p = spectrum(diag.replays[key], diag.held.dt)
        ax.semilogy(f[1:], p[1:], color=colour, label=label)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("residual PSD [m^2/Hz]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_candidates(diag: Diagnosis, path: Path) -> None:
    cands = diag.report["candidates"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    names = [c["effect"] for c in cands]
    ve = [100 * max(c["evidence"]["variance_explained"], 0.0) for c in cands]
    colours = ["C2" if c["evidence"]["accepted"] else "0.6" for c in cands]
    ax.barh(names[::-1], ve[::-1], color=colours[::-1])
    ax.set_xlabel("training residual variance explained alone [%] (green: accepted)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def markdown(r: dict) -> str:
    """The human-readable report of a ``report.json`` dictionary."""
    g, b, e = r["gain"], r["baseline"], r["extended"]
    lines = [
        f"# Diagnosis ({r['model']} model): verdict **{r['verdict']}**", "",
        f"Training data: {r['data']['train']} ({r['data']['train_samples']} samples, dt = "
        f"{_fmt(r['data']['dt_s'])} s). Gain measured on: {g['on']}.", "",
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
              "![spectrum](spectrum.png)", "", "## Candidate effects (each alone on the calibrated model)", "",
              "| effect | variance explained | dAIC | dBIC | params | accepted | why not |",
              "|---|---|---|---|---|---|---|"]
    for c in r["candidates"]:
        ev = c["evidence"]
        lines.append(f"| {c['effect']} | {100 * ev['variance_explained']:.1f} % | {ev['delta_aic']:.1f} | "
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
                     f"{100 * e['excess_variance_explained']:.0f} % of the excess variance).")
    lines += ["", "## Gain", "",
              f"RMSE on {g['on']}: {_fmt(g['rmse_baseline'])} m (calibrated nominal) -> "
              f"{_fmt(g['rmse_extended'])} m (extended): **{g['rmse_reduction_pct']:.1f} %** reduction.",
              "", f"Extended model parameters: `{e['params_file']}`.", "",
              "Rules: " + ", ".join(f"{k} = {v}" for k, v in r["rules"].items()) + ".", ""]
    return "\n".join(lines)


def _params(p: dict) -> str:
    return ", ".join(f"{k} = {_fmt(v)}" for k, v in p.items())


def _effects(effects: dict) -> str:
    return "; ".join(f"{n}({_params(v)})" for n, v in effects.items()) or "no effects"


def _with_sigma(params: dict, sigma: dict) -> str:
    return ", ".join(f"{k} = {_fmt(v)}" + (f" +- {_fmt(sigma[k])}" if k in sigma else "")
                     for k, v in params.items())
