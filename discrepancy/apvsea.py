"""FMI-free APVSEA core for the measured-data workflow: batched simulation and windowed replay.

The plant's own generated sub-step (linearly implicit midpoint rule from the bond graph) is
executed on numpy arrays: :mod:`plant_model._equations_np` is the numpy twin of
:mod:`plant_model._equations`, generated from the same expressions with the same operations,
so every column of a state batch is one window (or one parameter set) and the physics is
never typed twice.
Parameters enter as the generated functions take them (``p``, all of
:data:`plant_model.parameters.PARAMETERS` in order); an entry may be an array over the batch.

Replay (as :mod:`discrepancy.replay` for the axis): the log is cut into windows; each starts
from the measured state and its unknown initial state is fitted by Gauss-Newton on all three
channels (variable projection):

* rigid belt: ``(theta_m0, omega_m0, theta_o0, omega_o0)``, ``x0 = beta theta_m0 - alpha theta_o0``
  (the rigid transmission conserves ``x - beta theta_m + alpha theta_o``, zero on the rig);
* with backlash also ``x0`` (the moving plant's place in the play, ``delta0 = beta theta_m0 -
  alpha theta_o0 - x0``), started from the potentiometer reading.

Each Gauss-Newton update is the linear least-squares step from the simulated window and its
finite-difference sensitivities; the window's replay is the linearised prediction of the
iteration whose simulated start fitted best (without a line search the step can overshoot
where the play is crossed).

The torque command ``tau_m`` of a row acts over ``[t_n, t_n+1)`` (zero-order hold, as the
supervisor's output does); saturation clips it, the potentiometer delay shifts the simulated
``x`` (before a window's start ``x`` is extrapolated with the initial compression rate).
Residuals are measured minus replayed readings, encoders taken at mid-count (floor
quantisation), each channel divided by its noise floor so that the channels can be summed.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
from scipy.signal import savgol_filter

from common.names import SENSOR_UNITS, SENSORS
from plant_model import _equations_np
from plant_model import effects as plant_effects
from plant_model.parameters import BY_NAME, PARAMETERS, PLANT_NAMES, ParameterError, read_parameter_file, resolve
from plant_model.plant import contact_mode, contact_substeps
from plant_model.plant import substeps as plant_substeps
from discrepancy import kernel
from discrepancy.replay import Replay
from discrepancy.analysis import noise_floor

CHANNELS = SENSORS
UNITS = SENSOR_UNITS
INDEX = {q.name: i for i, q in enumerate(PARAMETERS)}
NAMES = tuple(q.name for q in PARAMETERS)
#: Savitzky-Golay window for the measured angular velocities [samples] (quadratic fit); wider
#: than the axis's: the encoders are floor-quantised.
SG_SAMPLES = 21


SUBSTEP = {v: getattr(_equations_np, f"substep_{v}") for v in ("rigid", "backlash")}
RHS = {v: getattr(_equations_np, f"rhs_{v}") for v in ("rigid", "backlash")}


# ----------------------------------------------------------------------------- the model

@dataclass(frozen=True)
class Model:
    """The APVSEA's parameters (all of :data:`PARAMETERS`, validated): nominal ones and the
    effects switched on by their parameters (:mod:`plant_model.effects`)."""

    params: dict

    @classmethod
    def from_dict(cls, values: Mapping[str, float] | None = None) -> "Model":
        return cls(resolve(values))

    def with_values(self, values: Mapping[str, float]) -> "Model":
        """A copy with ``values`` (plant parameter names) changed and checked."""
        return Model(resolve({**self.params, **values}))

    @property
    def variant(self) -> str:
        return "backlash" if self.params["backlash"] > 0.0 else "rigid"

    @property
    def effects(self) -> dict[str, dict[str, float]]:
        """Active effects as ``{"effect @ location": {param: value}}``."""
        return {f"{e.name} @ {e.location}": {n: self.params[n] for n in e.params}
                for e in plant_effects.active(self.params)}

    def to_file(self, rig: Mapping[str, float] | None = None) -> dict[str, float]:
        """A parameter file for ``apvsea build`` / ``simulate --params``: the rig's entries,
        every nominal plant parameter, and the parameters of the active effects."""
        out = {k: v for k, v in (rig or {}).items()}
        out.update({n: self.params[n] for n in PLANT_NAMES})
        for e in plant_effects.active(self.params):
            out.update({n: self.params[n] for n in e.params})
            if e.name == "coulomb_friction":
                out["omega_s"] = self.params["omega_s"]
        resolve(out)
        return out


def load_rig(path: str | Path) -> tuple[Model, dict]:
    """Read a rig JSON of plant parameter names; return the model and the raw entries.
    Raises :class:`ParameterError` naming the file and the entry."""
    raw = read_parameter_file(path, "plant parameter")
    try:
        return Model.from_dict(raw), raw
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None


def quanta(params: Mapping[str, float]) -> dict[str, float]:
    """Sensor resolutions [rad, rad, m]: encoders ``2 pi / cpr``, potentiometer ``2 range / 2^bits``."""
    return {"theta_m": 2 * math.pi / params["enc_m_cpr"], "theta_o": 2 * math.pi / params["enc_o_cpr"],
            "x": 2 * params["pot_range"] / (1 << int(params["pot_bits"]))}


def parameter_tuple(models: Sequence[Model], repeat: int) -> tuple:
    """Generated-code parameter tuple for a batch: ``repeat`` columns per model; an entry
    shared by all models stays a float."""
    out = []
    for q in PARAMETERS:
        vals = [m.params[q.name] for m in models]
        out.append(float(vals[0]) if all(v == vals[0] for v in vals) else np.repeat(np.asarray(vals, float), repeat))
    return tuple(out)


def simulate(models: Sequence[Model], X0: np.ndarray, tau: np.ndarray, dt: float, substeps: int = 1,
             tau_h: np.ndarray | float = 0.0) -> np.ndarray:
    """True outputs ``(theta_m, theta_o, x)`` of a batch, shape ``(3, B, L)``.

    ``models``: one per ``B / len(models)`` consecutive columns (all of one belt variant);
    ``X0`` ``(6, B)`` initial states; ``tau`` ``(B, L)`` torque commands [N m], row ``n`` held
    over ``[t_n, t_n + dt)``; ``substeps`` sub-steps per sample.  With backlash, the columns
    whose belt enters or leaves the play during a sample's sub-steps retake that sample with
    the plant's contact sub-steps (:func:`plant_model.plant.contact_substeps` of the column's
    model), as :class:`~plant_model.plant.APVSEAPlant` does.  The potentiometer delay is
    applied to ``x`` (see module doc).  Every column is integrated on its own: its result does
    not depend on the rest of the batch.  The loop runs in C (:mod:`discrepancy.kernel`) where
    a compiler is at hand, else in numpy.
    """
    variants = {m.variant for m in models}
    if len(variants) != 1:
        raise ValueError("a batch mixes belt variants")
    variant = variants.pop()
    B, L = tau.shape
    rep = B // len(models)
    P = np.array([[m.params[name] for name in NAMES] for m in models], dtype=float)   # (M, parameters)
    col = np.repeat(np.arange(len(models)), rep)
    tmax = P[col, INDEX["tau_max"]]
    if np.any(tmax > 0.0):
        lim = np.where(tmax > 0.0, tmax, np.inf)[:, None]
        tau = np.clip(tau, -lim, lim)
    fine = np.array([max(substeps, contact_substeps(m.params, dt)) if variant == "backlash" else substeps
                     for m in models], dtype=np.int64)
    fn = kernel.load()
    if fn is not None:
        out = kernel.simulate(fn, variant, P, col, X0, tau, tau_h, dt, substeps, fine)
    else:
        out = _simulate_numpy(SUBSTEP[variant], parameter_tuple(models, rep), B, L, X0, tau, tau_h, dt, substeps,
                              fine[col])
    delay = P[col, INDEX["pot_delay"]]
    if np.any(delay > 0.0):
        beta, alpha = P[col, INDEX["beta"]], P[col, INDEX["alpha"]]
        rate0 = beta * X0[1] - alpha * X0[3]
        for d in np.unique(delay[delay > 0.0]):
            cols = np.flatnonzero(delay == d)
            out[2, cols] = _delayed(out[2, cols], rate0[cols], d / dt, dt)
    return out


def _simulate_numpy(f, p: tuple, B: int, L: int, X0: np.ndarray, tau: np.ndarray, tau_h, dt: float,
                    substeps: int, fine: np.ndarray) -> np.ndarray:
    """:func:`simulate`'s loop in numpy (without the compiled :mod:`discrepancy.kernel`):
    undelayed true outputs ``(3, B, L)``; ``fine`` the contact sub-steps of each column."""
    h = dt / substeps
    half = 0.5 * np.asarray(p[INDEX["alpha"]]) * np.asarray(p[INDEX["backlash"]])
    X = [np.array(X0[i], dtype=float) for i in range(6)]
    out = np.empty((3, B, L))
    out[0, :, 0], out[1, :, 0], out[2, :, 0] = X[0], X[2], X[4]
    th = np.broadcast_to(np.asarray(tau_h, float), (B, L)) if np.ndim(tau_h) else None
    for n in range(L - 1):
        u = (tau[:, n], th[:, n] if th is not None else float(tau_h), 0.0, 0.0, 0.0)
        Xn = X
        if fine.max() > substeps:
            mode = contact_mode(X[5], half)
            switched = np.zeros(B, dtype=bool)
            for _ in range(substeps):
                X = f(X, u, p, h)
                switched |= contact_mode(X[5], half) != mode
            switched &= fine > substeps
            for n_fine in np.unique(fine[switched]):
                X = _retake(f, Xn, X, u, p, dt / n_fine, int(n_fine), np.flatnonzero(switched & (fine == n_fine)))
        else:
            for _ in range(substeps):
                X = f(X, u, p, h)
        out[0, :, n + 1], out[1, :, n + 1], out[2, :, n + 1] = X[0], X[2], X[4]
    return out


def _retake(f, X0: list, X: list, u: tuple, p: tuple, h: float, n: int, cols: np.ndarray) -> list:
    """``X`` with the columns ``cols`` re-integrated from ``X0`` in ``n`` sub-steps of ``h``."""
    def pick(v):
        return v[cols] if isinstance(v, np.ndarray) and v.ndim else v
    Y = [x[cols] for x in X0]
    uc, pc = tuple(pick(v) for v in u), tuple(pick(v) for v in p)
    for _ in range(n):
        Y = f(Y, uc, pc, h)
    X = [np.array(x, dtype=float) for x in X]
    for i in range(6):
        X[i][cols] = Y[i]
    return X


def _delayed(x: np.ndarray, rate0: np.ndarray, lag: float, dt: float) -> np.ndarray:
    """``x(t - lag dt)`` by linear interpolation, extrapolated before the start with ``rate0``."""
    j = int(math.floor(lag))
    f = lag - j
    pre = x[:, :1] + rate0[:, None] * dt * np.arange(-(j + 1), 0)[None, :]
    ext = np.concatenate([pre, x], axis=1)
    L = x.shape[1]
    return (1.0 - f) * ext[:, 1:L + 1] + f * ext[:, 0:L]


# ----------------------------------------------------------------------------- records

@dataclass(frozen=True)
class ApvseaRecord:
    """A measured APVSEA log part: torque ``tau`` [N m], readings ``y[c]`` (encoders at
    mid-count), angular velocities ``w_m``, ``w_o`` [rad/s] (Savitzky-Golay), channel noise
    floors ``noise[c]`` (in the channel's unit), ``dt`` [s]."""

    label: str
    tau: np.ndarray
    y: dict
    w_m: np.ndarray
    w_o: np.ndarray
    noise: dict
    dt: float

    @classmethod
    def from_columns(cls, label: str, cols: Mapping[str, np.ndarray], dt: float,
                     params: Mapping[str, float]) -> "ApvseaRecord":
        q = quanta(params)
        y = {"theta_m": np.asarray(cols["theta_m"], float) + 0.5 * q["theta_m"],
             "theta_o": np.asarray(cols["theta_o"], float) + 0.5 * q["theta_o"],
             "x": np.asarray(cols["x"], float)}
        noise = {c: max(noise_floor(y[c]), q[c] / math.sqrt(12.0)) for c in CHANNELS}
        n = min(SG_SAMPLES, len(y["x"]) - (1 - len(y["x"]) % 2))
        w_m = savgol_filter(y["theta_m"], n, 2, deriv=1, delta=dt)
        w_o = savgol_filter(y["theta_o"], n, 2, deriv=1, delta=dt)
        return cls(label, np.asarray(cols["tau_m"], float), y, w_m, w_o, noise, dt)

    def __len__(self) -> int:
        return len(self.tau)

    @property
    def u(self) -> np.ndarray:
        """The input (for rules shared with the axis)."""
        return self.tau


@dataclass(frozen=True)
class MultiReplay:
    """Replay of the three channels: one :class:`~discrepancy.replay.Replay` per channel
    (its unit) and the noise floors that weight them."""

    channels: dict
    noise: dict

    @property
    def residual(self) -> np.ndarray:
        """Noise-weighted residuals [1], channels stacked along the windows: ``(3 W, L)``."""
        return np.concatenate([self.channels[c].residual / self.noise[c] for c in CHANNELS])

    @property
    def rmse(self) -> float:
        """Root-mean-square noise-weighted residual [1] (1 = at the noise floor)."""
        return float(np.sqrt(np.mean(self.residual ** 2)))

    @property
    def index(self) -> np.ndarray:
        return self.channels["theta_m"].index


# ----------------------------------------------------------------------------- replay

def substeps_of(model: Model, dt: float) -> int:
    """Sub-steps per sample: the plant's own with backlash (:func:`plant_model.plant.substeps`,
    steps across the play's edges retaken as the plant does, see :func:`simulate`); one for
    the rigid belt (the difference to the plant's step is far below the sensor noise there)."""
    if model.variant == "backlash":
        return plant_substeps(model.params, dt)
    return 1


def replay_apvsea(models: Sequence[Model], rec: ApvseaRecord, length: int, iterations: int | None = None) -> list[MultiReplay]:
    """Windowed replay of ``rec`` through each of ``models`` (one batch); see the module doc.
    ``iterations`` Gauss-Newton updates of the windows' initial states (default 2, 3 with
    backlash: the play makes the start non-smooth)."""
    W = _windows(rec, length)
    groups: dict[str, list[int]] = {}
    for i, m in enumerate(models):
        groups.setdefault(m.variant, []).append(i)
    out: list = [None] * len(models)
    for variant, idx in groups.items():
        ms = [models[i] for i in idx]
        its = iterations if iterations is not None else _iterations(variant)
        for i, r in zip(idx, _replay_group(ms, rec, length, W, its, substeps_of(ms[0], rec.dt))[0]):
            out[i] = r
    return out


def replay_tangents(model: Model, perturbed: Sequence[Model], rec: ApvseaRecord, length: int):
    """The replay of ``model`` and, for each of the ``perturbed`` models (parameters moved by a
    small step), the change of the noise-weighted residual it brings to first order, at the
    windows' fitted initial states: ``(replay, [(3 W, L) changes])``.

    Variable projection (Kaufman's form): the residual is what the windows' initial states
    cannot explain, ``(I - P_S) e`` with ``S`` the sensitivities to those states, so its change
    with a parameter is ``-(I - P_S)`` times the change of the simulated readings from the same
    start.  One extra simulated window per parameter, where re-replaying each perturbed model
    costs ``iterations x (states + 1)``.  ``None`` if a perturbed model has another belt variant
    (the play switched on or off: the unknowns per window differ)."""
    if any(m.variant != model.variant for m in perturbed):
        return None
    W = _windows(rec, length)
    reps, tangents, _ = _replay_group([model], rec, length, W, _iterations(model.variant),
                                      substeps_of(model, rec.dt), list(perturbed))
    return reps[0], [np.concatenate(list(t)) for t in tangents]


def _windows(rec: ApvseaRecord, length: int) -> int:
    W = len(rec) // length
    if W < 1:
        raise ValueError(f"record {rec.label!r} has {len(rec)} samples, fewer than one window ({length})")
    return W


def _iterations(variant: str) -> int:
    return 3 if variant == "backlash" else 2


#: Largest batch of one replay [floats per array, ``3 models runs windows samples``]: the
#: windows are replayed in chunks under it, so that memory does not grow with the log.
BATCH_FLOATS = 4_000_000


def _replay_group(models, rec: ApvseaRecord, L: int, W: int, iterations: int, substeps: int, perturbed=(),
                  keep: bool = False):
    """Replays of ``models``, the residual tangents of ``perturbed`` (those of
    :func:`replay_tangents`, with ``models`` one model; ``(3, W, L)`` each) and, with ``keep``
    (one model), its :class:`Starts` (else ``None``)."""
    n = W * L
    M = len(models)
    backlash = models[0].variant == "backlash"
    Y = np.stack([rec.y[c][:n].reshape(W, L) for c in CHANNELS])              # (3, W, L)
    steps = [1e-6 * max(float(np.ptp(rec.y["theta_m"])), 1e-9),
             1e-4 * max(float(np.std(rec.w_m)), 1e-9),
             1e-6 * max(float(np.ptp(rec.y["theta_o"])), 1e-9),
             1e-4 * max(float(np.std(rec.w_o)), 1e-9)]
    if backlash:
        steps.append(1e-3 * max(rec.noise["x"], 1e-12))
    chunk = max(1, BATCH_FLOATS // (3 * (M * (len(steps) + 1) + len(perturbed)) * L))
    keep = keep and M == 1
    parts = [_replay_chunk(models, rec, L, w, min(w + chunk, W), iterations, substeps, np.array(steps), perturbed,
                           keep) for w in range(0, W, chunk)]
    pred = np.concatenate([a for a, _, _ in parts], axis=2)
    tangents = np.concatenate([t for _, t, _ in parts], axis=2) if perturbed else np.empty((3, 0, W, L))
    index = np.arange(n).reshape(W, L)
    reps = [MultiReplay({ch: Replay(Y[j], pred[j, i], index) for j, ch in enumerate(CHANNELS)},
                        dict(rec.noise)) for i in range(M)]
    starts = Starts(models[0], rec, L, substeps, [s for _, _, s in parts]) if keep else None
    return reps, [tangents[:, k] for k in range(tangents.shape[1])], starts


@dataclass(frozen=True)
class Starts:
    """What the tangents of a replay need (:func:`tangents_at`): for each chunk of windows, at
    the Gauss-Newton iteration each window kept, the simulated start ``X0`` ``(6, W)``, the
    simulated readings ``base`` ``(3, W, L)``, the weighted sensitivities ``Sw`` ``(3, nz, W,
    L)`` and the regularised normal matrices ``A`` ``(W, nz, nz)``; with the ``model``,
    record, window length and sub-steps they were replayed with."""

    model: Model
    rec: ApvseaRecord
    length: int
    substeps: int
    chunks: list

    def matches(self, model: Model, rec: ApvseaRecord, length: int) -> bool:
        """Whether these are the starts of ``model``'s replay of ``rec`` in windows of ``length``."""
        return rec is self.rec and length == self.length and model.params == self.model.params


def replay_with_starts(model: Model, rec: ApvseaRecord, length: int) -> tuple[MultiReplay, Starts]:
    """:func:`replay_apvsea` of one model, with the :class:`Starts` its tangents need."""
    W = _windows(rec, length)
    reps, _, starts = _replay_group([model], rec, length, W, _iterations(model.variant), substeps_of(model, rec.dt),
                                    keep=True)
    return reps[0], starts


def tangents_at(starts: Starts, perturbed: Sequence[Model]) -> list[np.ndarray] | None:
    """The tangents of :func:`replay_tangents` (flat per perturbed model: ``(3 W, L)``) from the
    :class:`Starts` of the replay already done: only the perturbed models are simulated, once,
    from the kept starts (the same numbers as :func:`replay_tangents`, at a fraction of its
    cost).  ``None`` if a perturbed model has another belt variant."""
    if any(m.variant != starts.model.variant for m in perturbed):
        return None
    rec, L = starts.rec, starts.length
    E = len(perturbed)
    wts = np.array([1.0 / rec.noise[c] for c in CHANNELS])
    out = []
    for st in starts.chunks:
        W = st["X0"].shape[1]
        sub = max(1, BATCH_FLOATS // (3 * E * L))
        for s0 in range(0, W, sub):
            s1 = min(s0 + sub, W)
            a, b_ = (st["w0"] + s0) * L, (st["w0"] + s1) * L
            tau = rec.tau[a:b_].reshape(s1 - s0, L)
            out.append(_tangents(list(perturbed), st["X0"][:, s0:s1], tau, rec.dt, starts.substeps,
                                 st["base"][:, s0:s1], st["Sw"][:, :, s0:s1], st["A"][s0:s1], wts))
    t = np.concatenate(out, axis=2)
    return [np.concatenate(list(t[:, k])) for k in range(E)]


def _tangents(perturbed, X0, tau, dt, substeps, base, Sw, A, wts):
    """Residual tangents ``(3, E, W, L)`` of the ``perturbed`` models simulated from the starts
    ``X0`` ``(6, W)`` against the model's ``base`` readings, with its weighted sensitivities
    ``Sw`` and normal matrices ``A`` (see :func:`replay_tangents`)."""
    E = len(perturbed)
    W, L = tau.shape
    sims = simulate(perturbed, np.tile(X0, (1, E)), np.tile(tau, (E, 1)), dt, substeps)
    v = (sims.reshape(3, E, W, L) - base[:, None]) * wts[:, None, None, None]
    cv = np.linalg.solve(A[None], np.einsum("ciwl,cewl->ewi", Sw, v)[..., None])[..., 0]
    return -(v - np.einsum("ciwl,ewi->cewl", Sw, cv))


def _replay_chunk(models, rec: ApvseaRecord, L: int, w0: int, w1: int, iterations: int, substeps: int,
                  steps: np.ndarray, perturbed=(), keep: bool = False):
    """Replayed readings of windows ``w0:w1``, shape ``(3, M, w1 - w0, L)`` (module doc), the
    residual tangents of ``perturbed`` ``(3, E, w1 - w0, L)`` (:func:`replay_tangents`) or
    ``None``, and (``keep`` or ``perturbed``, one model) the chunk's entry of :class:`Starts`
    (else ``None``).  Every window keeps the iteration whose start fitted best, as for the
    replay; the perturbed models are simulated once, from the kept starts."""
    W = w1 - w0
    M = len(models)
    E = len(perturbed)
    keep = (keep or E > 0) and M == 1
    a, b_ = w0 * L, w1 * L
    backlash = models[0].variant == "backlash"
    Y = np.stack([rec.y[c][a:b_].reshape(W, L) for c in CHANNELS])           # (3, W, L)
    wts = np.array([1.0 / rec.noise[c] for c in CHANNELS])
    tau = rec.tau[a:b_].reshape(W, L)
    # initial unknowns z: (M, W, nz)
    z0 = [Y[0, :, 0], rec.w_m[a:b_:L], Y[1, :, 0], rec.w_o[a:b_:L]]
    if backlash:
        z0.append(Y[2, :, 0])
    nz = len(z0)
    z = np.broadcast_to(np.stack(z0, axis=-1), (M, W, nz)).copy()
    beta = np.array([m.params["beta"] for m in models])[:, None]
    alpha = np.array([m.params["alpha"] for m in models])[:, None]
    runs = nz + 1
    U = np.tile(tau, (M * runs, 1))
    batch = [m for m in models for _ in range(runs)]                          # W columns each
    best = st = None
    for _ in range(iterations):
        Z = np.repeat(z[:, None], runs, axis=1)                               # (M, runs, W, nz)
        for k in range(nz):
            Z[:, k + 1, :, k] += steps[k]
        th_m, w_m, th_o, w_o = (Z[..., k] for k in range(4))
        kin = beta[:, :, None] * th_m - alpha[:, :, None] * th_o
        xs = Z[..., 4] if backlash else kin
        X0 = np.stack([th_m, w_m, th_o, w_o, xs, kin - xs]).reshape(6, -1)
        sims = simulate(batch, X0, U, rec.dt, substeps)
        base = sims.reshape(3, M, runs, W, L)
        S = (base[:, :, 1:] - base[:, :, :1]) / steps[None, None, :, None, None]   # (3, M, nz, W, L)
        base = base[:, :, 0]                                                  # (3, M, W, L)
        e = (Y[:, None] - base) * wts[:, None, None, None]                    # weighted (3, M, W, L)
        Sw = S * wts[:, None, None, None, None]
        A = np.einsum("cmiwl,cmjwl->mwij", Sw, Sw)
        b = np.einsum("cmiwl,cmwl->mwi", Sw, e)
        ridge = 1e-12 * np.trace(A, axis1=2, axis2=3)[..., None, None] * np.eye(nz) + 1e-300 * np.eye(nz)
        c = np.linalg.solve(A + ridge, b[..., None])[..., 0]                  # (M, W, nz)
        z = z + c
        pred = base + np.einsum("cmiwl,mwi->cmwl", S, c)
        cost = np.einsum("cmwl,cmwl->mw", e, e)
        # the model's own start (column block 0, W columns) and what its tangents need
        now = {"X0": X0[:, :W], "base": base[:, 0], "Sw": Sw[:, 0], "A": (A + ridge)[0]} if keep else None
        if best is None:
            best, best_cost, st = pred, cost, now
        else:   # Gauss-Newton without a line search may overshoot where the play is crossed
            better = cost < best_cost
            best = np.where(better[None, :, :, None], pred, best)
            if keep:
                w = better[0]
                st = {"X0": np.where(w[None], now["X0"], st["X0"]),
                      "base": np.where(w[None, :, None], now["base"], st["base"]),
                      "Sw": np.where(w[None, None, :, None], now["Sw"], st["Sw"]),
                      "A": np.where(w[:, None, None], now["A"], st["A"])}
            best_cost = np.where(better, cost, best_cost)
    tang = (_tangents(list(perturbed), st["X0"], tau, rec.dt, substeps, st["base"], st["Sw"], st["A"], wts)
            if E else None)
    if st is not None:
        st["w0"] = w0
    return best, tang, st
