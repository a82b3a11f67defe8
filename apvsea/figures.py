"""The paper's kind of figures of a scenario run: residuals with thresholds; alarms and doubt
indices; mode, isolated component and torque.  Uses matplotlib's object API (no pyplot state,
no backend switch: the figures are drawn on their own Agg canvas)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from plant_model.parameters import defaults
from rfdi_fmu.residuals import ARRS

from .scenarios import FaultScenario

N_ARR = len(ARRS)


def subplots(rows: int, figsize: tuple[float, float]):
    """A figure on an Agg canvas with ``rows`` axes sharing x."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, 1, sharex=True)


def plot(result: np.ndarray, scenario: FaultScenario, out: Path) -> list[Path]:
    """The paper's kind of figures: residuals with thresholds; alarms and doubt indices;
    mode, isolated component and torque."""
    t = result["time"]
    paths = []
    tf = scenario.fault_time

    def mark(ax):
        if tf is not None:
            ax.axvline(tf, color="k", ls=":", lw=1)

    fig, axes = subplots(N_ARR, (9, 8))
    for i, ax in enumerate(axes, start=1):
        r, a = result[f"supervisor.r{i}"], result[f"supervisor.thr{i}"]
        ax.plot(t, r, lw=0.8, label=f"r{i}")
        ax.plot(t, a, "g", lw=0.8, label="threshold")
        ax.plot(t, -a, "r", lw=0.8)
        finite = np.isfinite(a) & (t < (tf if tf is not None else t[-1]))
        if finite.any():
            lim = 3 * max(np.abs(a[finite]).max(), 1e-12)
            ax.set_ylim(-lim, lim)
        ax.set_ylabel(f"ARR{i}")
        mark(ax)
        ax.legend(loc="upper left", fontsize=7)
    paths.append(finish(fig, axes, f"{scenario.name}: residuals and adaptive thresholds ({scenario.paper})",
                         out / "residuals.png"))

    fig, axes = subplots(3, (9, 7))
    for i in range(1, N_ARR + 1):
        axes[0].step(t, result[f"supervisor.alarm{i}"] + 1.2 * (i - 1), where="post", label=f"A{i}")
        axes[1].plot(t, result[f"supervisor.doubt{i}"], lw=0.8, label=f"D{i}")
    axes[0].set_ylabel("alarm index (offset)")
    axes[0].legend(loc="upper left", fontsize=7, ncol=4)
    axes[1].set_ylabel("doubt index")
    axes[1].legend(loc="upper left", fontsize=7, ncol=4)
    axes[2].step(t, result["supervisor.mode"], where="post", label="mode (0 normal, 1 zgc, 2 estop)")
    axes[2].step(t, result["supervisor.isolated"], where="post", label="isolated (1..6)")
    axes[2].legend(loc="upper left", fontsize=7)
    for ax in axes:
        mark(ax)
    paths.append(finish(fig, axes, f"{scenario.name}: alarm indices, doubt indices, supervision", out / "alarms.png"))

    fig, axes = subplots(2, (9, 5.5))
    axes[0].plot(t, result["supervisor.theta_ref_used"], "k--", lw=0.8, label="theta_ref")
    axes[0].plot(t, result["plant.theta_o_true"], lw=1, label="theta_o (true)")
    axes[0].plot(t, result["plant.theta_o"], lw=0.8, alpha=0.7, label="theta_o (encoder)")
    axes[0].set_ylabel("link angle [rad]")
    axes[0].legend(loc="upper left", fontsize=7)
    axes[1].plot(t, result["supervisor.tau_m"], lw=0.8, label="torque command")
    axes[1].plot(t, result["plant.tau_act_true"], lw=0.8, label="applied torque")
    axes[1].set_ylabel("motor torque [N m]")
    axes[1].legend(loc="upper left", fontsize=7)
    for ax in axes:
        mark(ax)
    paths.append(finish(fig, axes, f"{scenario.name}: tracking and fault-tolerant control", out / "control.png"))
    if scenario.released_at is not None:
        switch = next(t for t, c in scenario.commands if c == 2)
        paths.append(plot_hold(result, scenario, out, switch))
    return paths


def plot_hold(result: np.ndarray, scenario: FaultScenario, out: Path, switch: float) -> Path:
    """Figure 15's layout: output-link angle and motor angle (in link units, beta theta_m /
    alpha) in stage 1 (motor off) and stage 2 (ZGC), the release marked; the motor torque and
    the user's torque below."""
    t = result["time"]
    fig, axes = subplots(2, (9, 5.5))
    ratio = defaults()["beta"] / defaults()["alpha"]       # the runs keep the transmission's defaults
    axes[0].plot(t, result["plant.theta_o_true"], lw=1, label="output link theta_o")
    axes[0].plot(t, result["plant.theta_m_true"] * ratio, lw=0.8, label="motor 01, beta theta_m / alpha")
    axes[0].set_ylabel("angle [rad]")
    axes[1].plot(t, result["supervisor.tau_m"], lw=0.8, label="motor torque command [N m]")
    axes[1].plot(t, result["plant.tau_h"], lw=0.8, label="user torque on the link [N m]")
    axes[1].set_ylabel("torque [N m]")
    for ax in axes:
        ax.axvline(switch, color="k", ls=":", lw=1)
        ax.axvline(scenario.released_at, color="r", ls="--", lw=1)
        ax.legend(loc="upper left", fontsize=7)
    top = axes[0].get_ylim()[1]
    axes[0].text(switch / 2, top * 0.9, "stage 1: motor off", ha="center", fontsize=8)
    axes[0].text((switch + t[-1]) / 2, top * 0.9, "stage 2: ZGC (released at the dashed line)", ha="center",
                 fontsize=8)
    return finish(fig, axes, f"{scenario.name}: zero-gravity control ({scenario.paper})", out / "zgc.png")


def plot_figure14(results: dict, fault_time: float, out: Path) -> Path:
    """Figure 14's layout, one column per decision policy (``results``: policy name -> run):
    (a) ARR1's residual with the policy's threshold, (b) the alarm index of every ARR; the
    fault time marked.  Written as ``out/fig14.png``."""
    fig = Figure(figsize=(4 * len(results), 6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, len(results), sharex=True, squeeze=False)
    for j, (name, r) in enumerate(results.items()):
        t = r["time"]
        a, b = axes[0, j], axes[1, j]
        a.plot(t, r["supervisor.r1"], lw=0.7, label="r1")
        a.plot(t, r["supervisor.thr1"], "g", lw=0.8, label="threshold")
        a.plot(t, -r["supervisor.thr1"], "r", lw=0.8)
        before = t < fault_time
        lim = 3 * max(np.abs(r["supervisor.thr1"][before]).max(), 1e-12)
        a.set_ylim(-lim, lim)
        a.set_title(f"(a) {name}: ARR1", fontsize=9)
        any_alarm = np.zeros(len(t))
        for i in range(1, N_ARR + 1):
            any_alarm = np.maximum(any_alarm, r[f"supervisor.alarm{i}"])
        b.step(t, any_alarm, where="post", lw=0.8)
        b.set_title(f"(b) {name}: alarm index", fontsize=9)
        b.set_ylim(-0.1, 1.1)
        for ax in (a, b):
            ax.axvline(fault_time, color="k", ls=":", lw=1)
        a.legend(loc="upper left", fontsize=7)
        b.set_xlabel("time [s]")
    fig.suptitle("figure 14: thresholds and alarm index of each approach (external force at "
                 f"{fault_time} s; human torque, model mismatch, joint friction)")
    fig.tight_layout()
    path = out / "fig14.png"
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    return path


def finish(fig, axes, title: str, path: Path) -> Path:
    """Time axis label, title, save as PNG, close; return the path."""
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    return path


