"""Modal damping as a setting: the reduced model re-damped per mode, exactly."""
import dataclasses
import functools
import math
import pathlib

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sim_node.beam import ReducedBeam
from sim_node.model import damping, model_file

MODEL = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'beam_model.npz'


@functools.cache
def _model():
    return model_file.load_reduced_model(MODEL)


@pytest.fixture
def rm():
    return _model()


def _mode_term(m, i, zeta, f_hz):
    """c_i b_i^T / (w_i^2 - w^2 + 2 j zeta w_i w), shape (f, 2, 2)."""
    n = m.n_modes
    wi = 2 * np.pi * m.frequencies_hz[i]
    w = 2 * np.pi * np.asarray(f_hz)
    c, b = m.C[:, i], m.B[n + i]
    return np.outer(c, b)[None] / (wi**2 - w**2 + 2j * zeta * wi * w)[:, None, None]


def test_stored_ratios_are_read_back_from_a(rm):
    np.testing.assert_allclose(damping.modal_damping_ratios(rm), rm.damping_ratios, rtol=1e-12)


def test_only_the_mode_1_term_of_the_frf_changes(rm):
    low = damping.with_modal_damping(rm, {1: 0.01})
    f = np.geomspace(1.0, 1000.0, 500)
    change = low.frequency_response(f) - rm.frequency_response(f)
    expected = _mode_term(rm, 0, 0.01, f) - _mode_term(rm, 0, rm.damping_ratios[0], f)
    scale = np.abs(expected).max(axis=0)
    assert np.all(np.abs(change - expected) <= 1e-9 * scale)


@pytest.mark.parametrize('zeta', [0.11, 0.01, 0.002])
def test_mode_1_peak_is_its_static_gain_over_2_zeta(rm, zeta):
    low = damping.with_modal_damping(rm, {1: zeta})
    f1 = low.frequencies_hz[0]
    n = low.n_modes
    static_1 = np.outer(low.C[:, 0], low.B[n]) / (2 * np.pi * f1) ** 2
    # The mode-1 term alone at w = w1 is static_1 / (2 j zeta): the FRF minus the other
    # modes and the residual (unchanged by re-damping mode 1) is exactly that.
    rest = low.frequency_response([f1])[0] - _mode_term(low, 0, zeta, [f1])[0]
    np.testing.assert_allclose(rest, rm.frequency_response([f1])[0]
                               - _mode_term(rm, 0, rm.damping_ratios[0], [f1])[0], rtol=1e-9)
    tip_per_volt = abs(low.frequency_response([f1])[0][0, 1] - rest[0, 1])
    assert tip_per_volt == pytest.approx(abs(static_1[0, 1]) / (2 * zeta), rel=1e-9)


def test_other_modes_and_static_figures_are_untouched(rm):
    low = damping.with_modal_damping(rm, {1: 0.01})
    n = rm.n_modes
    mask = np.ones_like(rm.A, dtype=bool)
    mask[n, n] = False
    assert np.array_equal(low.A[mask], rm.A[mask])
    assert low.A[n, n] != rm.A[n, n]
    assert np.array_equal(low.damping_ratios[1:], rm.damping_ratios[1:])
    assert low.damping_ratios[0] == 0.01
    for name in ('B', 'C', 'D', 'D_static', 'static_gain', 'frequencies_hz'):
        assert np.array_equal(getattr(low, name), getattr(rm, name)), name
    assert low.h0_v_per_v == rm.h0_v_per_v
    assert 'zeta_1 = 0.01' in low.damping_source
    assert rm.damping_ratios[0] != 0.01  # the original is not changed in place


def test_several_modes_at_once(rm):
    low = damping.with_modal_damping(rm, {1: 0.01, 3: 0.05})
    np.testing.assert_allclose(damping.modal_damping_ratios(low)[[0, 2]], [0.01, 0.05],
                               rtol=1e-12)
    assert low.damping_ratios[1] == rm.damping_ratios[1]


def test_the_stored_value_gives_the_identical_model(rm):
    same = damping.with_modal_damping(rm, {i + 1: z for i, z in enumerate(rm.damping_ratios)})
    for field in dataclasses.fields(rm):
        a, b = getattr(rm, field.name), getattr(same, field.name)
        assert np.array_equal(a, b) if isinstance(a, np.ndarray) else a == b, field.name
    back = damping.with_modal_damping(damping.with_modal_damping(rm, {1: 0.01}),
                                      {1: float(rm.damping_ratios[0])})
    np.testing.assert_allclose(back.A, rm.A, rtol=1e-15, atol=0)
    assert np.array_equal(back.damping_ratios, rm.damping_ratios)


def test_the_simulator_discretises_the_new_damping_exactly(rm):
    zeta, rate = 0.01, 10000.0
    low = damping.with_modal_damping(rm, {1: zeta})
    beam = ReducedBeam(low.A, low.B, low.C, low.D, rate)
    w1 = 2 * np.pi * low.frequencies_hz[0]
    pole = complex(-zeta * w1, w1 * math.sqrt(1 - zeta**2))
    eig = np.linalg.eigvals(beam.Ad)
    assert np.min(np.abs(eig - np.exp(pole / rate))) < 1e-12


@pytest.mark.parametrize('ratios, field', [({0: 0.01}, 'mode 0'), ({6: 0.01}, 'mode 6'),
                                           ({True: 0.01}, 'mode True'),
                                           ({1: 0.0}, 'mode 1'), ({1: -0.1}, 'mode 1'),
                                           ({1: math.nan}, 'mode 1'), ({2: math.inf}, 'mode 2'),
                                           ({1: '0.1'}, 'mode 1')])
def test_bad_settings_name_the_mode(rm, ratios, field):
    with pytest.raises(ValueError, match=field):
        damping.with_modal_damping(rm, ratios)


@given(st.floats(allow_nan=True, allow_infinity=True))
def test_any_finite_positive_ratio_is_accepted_and_nothing_else(zeta):
    rm = _model()
    if math.isfinite(zeta) and zeta > 0:
        assert damping.with_modal_damping(rm, {1: zeta}).damping_ratios[0] == zeta
    else:
        with pytest.raises(ValueError, match='mode 1'):
            damping.with_modal_damping(rm, {1: zeta})


def test_a_model_not_in_modal_form_is_refused(rm):
    a = rm.A.copy()
    a[0, 1] = 1.0
    with pytest.raises(ValueError, match='modal form'):
        damping.with_modal_damping(dataclasses.replace(rm, A=a), {1: 0.01})


def test_node_parameters_map_to_ratios_with_zero_meaning_the_model():
    assert damping.overrides() == {}
    assert damping.overrides(zeta1=0.01) == {1: 0.01}
    assert damping.overrides(0.0, [0.0, 0.02, 0.0]) == {2: 0.02}
    assert damping.overrides(0.01, [0.2, 0.02]) == {1: 0.01, 2: 0.02}
