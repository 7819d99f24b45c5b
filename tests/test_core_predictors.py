"""The predictor family (core.predictors): equal on noise-free data, different on closed loop.

The reference is the plant itself: predictions are scored on noise-free windows of the LTI
plant driven by freely chosen inputs (core.synthetic.open_loop_windows), as a planner chooses
them, never on data of the same loop (where least squares is best by construction).
"""

from __future__ import annotations

import numpy as np
import pytest

from core.errors import ConfigError, DataError
from core.model import DataDrivenModel
from core.predictors import (
    PREDICTORS,
    HankelData,
    PredictorSpec,
    fit_predictor,
    hankel_data,
    noncausality,
)
from core.synthetic import closed_loop_benchmark, open_loop_windows, random_lti, simulate_lti

T_INI, N = 10, 20


def _rel_error(G, windows) -> float:
    phi, yf = windows
    return float(np.sqrt(np.mean((G @ phi - yf) ** 2)) / np.sqrt(np.mean(yf**2)))


def test_all_predictors_are_exact_on_noise_free_closed_loop_data():
    rec = closed_loop_benchmark(T=600, seed=3, process_noise=0.0, meas_noise=0.0)
    data = hankel_data(rec.u, rec.y, T_INI, N, rec.r)
    windows = open_loop_windows(rec.sys, T_INI, N, windows=200, input_std=rec.u.std(),
                                state_std=0.01)
    preds = {}
    for name in PREDICTORS:
        fit = fit_predictor(data, PredictorSpec(name, ridge=0.0))
        assert _rel_error(fit.G, windows) < 1e-9, name
        preds[name] = fit.G @ windows[0]
    for name, y in preds.items():
        np.testing.assert_allclose(y, preds["pinv"], rtol=0, atol=1e-11, err_msg=name)


def test_all_predictors_are_exact_on_noise_free_open_loop_mimo_data():
    """A random 5-state plant, 3 inputs, 2 outputs; the inputs are their own instruments."""
    sys = random_lti(5, 3, 2, seed=4)
    rng = np.random.default_rng(5)
    u = rng.standard_normal((500, 3))
    y = simulate_lti(sys, u, rng.standard_normal(5))
    data = hankel_data(u, y, 6, 8, u)
    phi_t = open_loop_windows(sys, 6, 8, windows=100, input_std=1.0, state_std=1.0)
    ref = fit_predictor(data, PredictorSpec("pinv", ridge=0.0)).G
    assert _rel_error(ref, phi_t) < 1e-10
    for name in PREDICTORS:
        G = fit_predictor(data, PredictorSpec(name, ridge=0.0)).G
        np.testing.assert_allclose(G @ phi_t[0], ref @ phi_t[0], rtol=0, atol=1e-9,
                                   err_msg=name)


PINV_CL_ERROR = 0.788
"""pinv's relative error on the closed-loop benchmark below (seed 0, T = 2000) [-]: least
squares on closed-loop data learns the loop's response, not the plant's."""


def test_bias_correcting_predictors_beat_pinv_on_noisy_closed_loop_data():
    """Unstable LIP pair under DCM feedback, process and measurement noise, white excitation
    (core.synthetic.closed_loop_benchmark, seed 0, T = 2000): relative error of the predicted
    CoM on freely planned inputs. Margins: iv < 0.5 x pinv, arx < 0.7 x pinv, causal < 0.95
    x pinv; gamma and spc (least squares by another route) equal pinv."""
    rec = closed_loop_benchmark(T=2000, seed=0)
    data = hankel_data(rec.u, rec.y, T_INI, N, rec.r)
    windows = open_loop_windows(rec.sys, T_INI, N, input_std=rec.u.std(),
                                state_std=rec.y.std())
    err = {name: _rel_error(fit_predictor(data, PredictorSpec(name, ridge=1e-10)).G, windows)
           for name in PREDICTORS}
    assert err["pinv"] == pytest.approx(PINV_CL_ERROR, abs=0.005)
    assert err["iv"] < 0.5 * err["pinv"], err
    assert err["arx"] < 0.7 * err["pinv"], err
    assert err["causal"] < 0.95 * err["pinv"], err
    assert err["gamma"] == pytest.approx(err["pinv"], rel=1e-4)
    assert err["spc"] == pytest.approx(err["pinv"], rel=1e-4)


def test_noncausality_ratio_exact_and_zero_for_the_causal_predictors():
    m, p, t_ini, n = 1, 1, 1, 3
    G = np.zeros((3, 2 + 3))
    G[:, 2:] = [[1.0, 2.0, 0.0], [0.0, 1.0, 2.0], [0.0, 0.0, 1.0]]  # two weights after eta_k
    assert noncausality(G, m, p, t_ini, n) == pytest.approx(np.sqrt(8.0 / 11.0), rel=1e-15)
    rec = closed_loop_benchmark(T=800, seed=1)
    data = hankel_data(rec.u, rec.y, T_INI, N, rec.r)
    for name in ("causal", "arx"):
        assert noncausality(fit_predictor(data, PredictorSpec(name)).G, 2, 2, T_INI, N) == 0.0
    assert noncausality(fit_predictor(data, PredictorSpec("pinv")).G, 2, 2, T_INI, N) > 0.1


def test_data_driven_model_fits_any_predictor_through_one_interface():
    rec = closed_loop_benchmark(T=800, seed=2)
    for name in PREDICTORS:
        model = DataDrivenModel.fit(rec.u, rec.y, T_INI, N, ridge=1e-8, predictor=name,
                                    w=rec.r)
        direct = fit_predictor(hankel_data(rec.u, rec.y, T_INI, N, rec.r),
                               PredictorSpec(name, ridge=1e-8)).G
        np.testing.assert_allclose(model.G, direct, rtol=1e-9, atol=1e-12, err_msg=name)
        assert model.method in (name, "cholesky")


def test_bad_predictor_requests_are_clear_errors():
    with pytest.raises(ConfigError, match="unknown predictor"):
        PredictorSpec("deepc")
    with pytest.raises(ConfigError, match="order"):
        PredictorSpec("spc", order=0)
    rec = closed_loop_benchmark(T=600, seed=0)
    no_w = hankel_data(rec.u, rec.y, T_INI, N)
    with pytest.raises(DataError, match="instrument signal"):
        fit_predictor(no_w, PredictorSpec("iv"))
    weak = hankel_data(rec.u, rec.y, T_INI, N, rec.r[:, :1])  # 1 of 2 inputs instrumented
    with pytest.raises(DataError, match="instruments reach only"):
        fit_predictor(weak, PredictorSpec("iv"))
    with pytest.raises(DataError, match="SPC order"):
        fit_predictor(no_w, PredictorSpec("spc", order=500))
    with pytest.raises(DataError, match="do not match"):
        HankelData(np.zeros((3, 5)), np.zeros((2, 5)), 1, 1, 1, 1)


def test_the_command_line_offers_every_predictor():
    from ddpc.cmd_fit import PREDICTORS as CLI

    assert CLI == PREDICTORS
