"""Decision policies and isolation on synthetic residuals."""
import numpy as np
import pytest

from plant_model.faults import COMPONENTS
from rfdi_fmu.decision import Decision
from rfdi_fmu.settings import ParameterError, resolve

A = np.ones(4)          # adaptive thresholds
C = np.full(4, 2.0)     # constant thresholds


def decide(policy, seq, **kw):
    d = Decision(resolve(dict(policy=policy, **kw)), 4)
    return np.array([d.step(np.full(4, r), A, C).copy() for r in seq])[:, 0], d


def test_constant_policy_compares_with_constant_threshold():
    al, _ = decide(0, [1.5, 2.5, -2.5, 1.9])
    assert al.tolist() == [False, True, True, False]


def test_adaptive_policy_compares_with_adaptive_threshold():
    al, _ = decide(1, [0.5, 1.5, -1.2, 0.9])
    assert al.tolist() == [False, True, True, False]


def test_doubt_index_eq18_counts_consecutive_exceedances():
    seq = [2.0] * 99 + [0.0] + [2.0] * 100
    al, d = decide(2, seq)
    assert not al[:199].any() and al[199]         # the 100th consecutive sample, not before
    assert d.doubt[0] == 100
    _, d = decide(2, [2.0] * 5 + [0.5])
    assert d.doubt[0] == 0                          # D(T+1) = R(T) (1 + D(T)) resets


def test_cusum_accumulates_excess_over_threshold():
    al, d = decide(3, [0.9] * 1000)
    assert not al.any() and d.cusum[0] == 0.0       # inside the band: never accumulates
    al, d = decide(3, [1.5] * 10, cusum_h=4.0)
    assert np.flatnonzero(al)[0] == 7               # 8 samples x 0.5 = 4
    al, _ = decide(3, [10.0, 10.0], cusum_h=4.0)
    assert al.tolist() == [False, True]             # a large fault alarms within h / (cap - nu) = 2
    al, _ = decide(3, [10.0], cusum_h=4.0, cusum_cap=0.0)
    assert al[0]                                    # uncapped: at once
    al, _ = decide(3, [3.0, 3.0, 0.0, 0.0, 0.0, 0.0], cusum_h=5.0)
    assert not al.any()                             # a short excursion is absorbed


def test_cusum_cap_keeps_a_single_outlier_from_alarming():
    """A lone sample far above its threshold (a sensor spike) adds at most cap - nu."""
    spike = [0.5] * 20 + [1e6] + [0.5] * 20
    al, d = decide(3, spike)
    assert not al.any() and d.cusum[0] == 0.0
    al, _ = decide(3, spike, cusum_cap=0.0)
    assert al[20]                                   # uncapped, the spike alarms
    al, _ = decide(3, [0.5] * 5 + [1e6, 1e6] + [0.5] * 5)
    assert al.tolist().index(True) == 6             # two in a row do (2 x 2 = h)


def test_policy_out_of_range_is_refused():
    with pytest.raises(ParameterError):
        resolve({"policy": 4})
