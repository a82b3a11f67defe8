"""Fault-free bands of the residuals: adaptive (Djeziri et al. 2007) and constant.

With a multiplicative uncertainty ``p (1 + d_p)``, ``|d_p| <= delta_p``, on each parameter of
an ARR, the residual splits into its nominal value and ``sum_p d_p z_p``, ``z_p = p dr/dp``
(:func:`rfdi_fmu._arrs.uncertainty_terms`), so the fault-free band is

    a_i(t) = sum_p delta_p |H[z_p](t)|  +  n_i  +  b_i

* ``H[z_p]``: the uncertain part through the same filter as the residual (raw for ARR2/3);
* ``n_i``: the sensor errors propagated through the ARR and its filter: encoders ``q/2``
  (``q = 2 pi / cpr``, readings taken at mid-count), potentiometer ``q/2 + noise_sigmas *
  pot_noise`` (``q = 2 pot_range / 2^pot_bits``), ``sin theta_o`` by its Lipschitz bound 1;
  each multiplied by the l1 norm of the impulse response of the ARR's combined filter on
  that channel (:meth:`rfdi_fmu.startup.Discretisation.l1_gain`, summed left to right);
* ``b_i``: unknown but bounded quantities: the human torque ``tau_h_max`` and the link
  joint's unmodelled friction ``tau_f_max`` in ARR1 [N m], the spring compression ``x_max /
  beta`` in ARR3 [rad].

Units: those of the residual (N m, N, rad, N m).
"""
from __future__ import annotations

import math

import numpy as np

from . import _arrs
from .differentiator import l1_gain
from .residuals import CHANNELS, HOLDS, Residuals, term_matrix

BOUND_PARAMETER = {"tau_h": "tau_h_max", "x_max": "x_max"}
"""Bounded quantity of an ARR -> the parameter that bounds it."""


def sensor_bounds(p: dict) -> dict[str, float]:
    """Per channel, the bound on its error at every sample [rad, rad, m, 1, N m]."""
    eps_o = math.pi / p["enc_o_cpr"]
    return {
        "theta_m": math.pi / p["enc_m_cpr"],
        "theta_o": eps_o,
        "x": p["pot_range"] / (1 << int(p["pot_bits"])) + p["noise_sigmas"] * p["pot_noise"],
        "sin_theta_o": eps_o,
        "tau_cmd": 0.0,
    }


class Thresholds:
    """``adaptive(V)`` -> a(t) per ARR from the channel vector ``V`` of :class:`Residuals`;
    ``constant`` -> the policy-0 thresholds."""

    def __init__(self, params: dict, residuals: Residuals):
        self.params = params
        rows, deltas = [], []
        for i, entries in enumerate(_arrs.uncertainty_terms(params)):
            for name, terms in entries.items():
                rows.append((i, terms))
                deltas.append(params[f"delta_{name}"])
        self.U = term_matrix(rows, _arrs.FILTERED)
        self.owner = np.array([i for i, _ in rows])
        self.weights = np.zeros((len(_arrs.ARRS), len(rows)))
        for j, (i, _) in enumerate(rows):
            self.weights[i, j] = deltas[j]
        self.noise = self._noise_bounds(params, residuals)
        self.bounds = np.zeros(len(_arrs.ARRS))
        for i, entries in enumerate(_arrs.bound_terms(params)):
            for name, gain in entries.items():
                self.bounds[i] += abs(gain) * params[BOUND_PARAMETER[name]]
                if name == "tau_h":     # unmodelled joint friction acts where the human torque does
                    self.bounds[i] += abs(gain) * params["tau_f_max"]
        self.constant = np.array([params[f"thr_const{i + 1}"] for i in range(len(_arrs.ARRS))])
        self.floor = self.noise + self.bounds

    @staticmethod
    def _noise_bounds(params: dict, residuals: Residuals) -> np.ndarray:
        eps = sensor_bounds(params)
        flt = residuals.filter
        if flt.order != 3:
            raise ValueError(f"residual filter of order {flt.order}: the noise gains are written for 3")
        out = np.zeros(len(_arrs.ARRS))
        for i, terms in enumerate(_arrs.residual_terms(params)):
            for c, name in enumerate(CHANNELS):
                coefs = np.zeros(flt.order)
                for ch, order, coef in terms:
                    if ch == c:
                        coefs[order] += coef
                if not coefs.any() or eps[name] == 0.0:
                    continue
                if _arrs.FILTERED[i]:
                    gain = l1_gain(flt.order, flt.wc, flt.period, HOLDS[c] == "foh",
                                   float(coefs[0]), float(coefs[1]), float(coefs[2]))
                else:
                    gain = abs(coefs[0])
                out[i] += gain * eps[name]
        return out

    def adaptive(self, V: np.ndarray) -> np.ndarray:
        return self.weights @ np.abs(self.U @ V) + self.floor
