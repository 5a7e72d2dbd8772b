"""Tests of the PPF controller core against python-control and analytic forms."""

import math

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from shearpiezo_ros import ppf
from shearpiezo_ros.ppf import (
    PPFController,
    PPFParameters,
    closed_loop_base_to_tip,
    continuous_tf,
    controller_frequency_response,
    discretise,
    open_loop_margins,
)

# Paper setting: filter on the fundamental (29.5 Hz), zeta_f = 0.3, g = 0.3.
F1_HZ = 29.5
RIG_FS_HZ = 10_000.0

# (f_f in Hz, f_s in Hz, zeta_f): the paper settings at both sample rates,
# the lowered damping, and f_f = f_s / 20 at light, nominal and heavy damping.
ACCURACY_SETTINGS = [
    (F1_HZ, 2_000.0, 0.3),
    (F1_HZ, 10_000.0, 0.3),
    (F1_HZ, 10_000.0, 0.01),
    (F1_HZ, 2_000.0, 0.9),
    (100.0, 2_000.0, 0.05),
    (100.0, 2_000.0, 0.3),
    (500.0, 10_000.0, 0.9),
    (200.0, 2_000.0, 0.3),
]

NAN_OR_INF = st.sampled_from([math.nan, math.inf, -math.inf])


def paper_params(**changes):
    """PPF tuning of the paper with optional field changes."""
    fields = dict(gain=0.3, damping=0.3, frequency_hz=F1_HZ, h0=1.0)
    fields.update(changes)
    return PPFParameters(**fields)


def discrete_tf(params, fs_hz):
    """The discretised filter as a python-control discrete system."""
    b, a = discretise(params, fs_hz)
    return control.tf(b, a, 1.0 / fs_hz)


def sine(frequency_hz, fs_hz, n, amplitude=1.0):
    """Samples of amplitude * sin(2 pi f t), t = k / fs."""
    return amplitude * np.sin(2 * np.pi * frequency_hz * np.arange(n) / fs_hz)


# --- continuous law and DC gain ---------------------------------------------

# Gains below 1e-6 would only exercise float underflow in python-control.
@given(gain=st.just(0.0) | st.floats(1e-6, 0.999),
       damping=st.floats(1e-3, 10.0), frequency_hz=st.floats(0.1, 1e4),
       h0=st.floats(0.01, 100.0) | st.floats(-100.0, -0.01))
def test_continuous_tf_matches_law_and_loop_dc_gain_is_g(gain, damping,
                                                         frequency_hz, h0):
    params = PPFParameters(gain, damping, frequency_hz, h0)
    k = continuous_tf(params)
    w_f = 2 * np.pi * frequency_hz
    w = w_f * np.array([0.1, 1.0, 3.0])
    s = 1j * w
    expected = gain / h0 * w_f ** 2 / (s ** 2 + 2 * damping * w_f * s + w_f ** 2)
    np.testing.assert_allclose(k(s), expected, rtol=1e-12)
    np.testing.assert_allclose(controller_frequency_response(
        params, w / (2 * np.pi)), expected, rtol=1e-12)
    assert k.dcgain() * h0 == pytest.approx(gain, rel=1e-12)


@given(gain=st.floats(0.0, 0.999), damping=st.floats(1e-3, 10.0),
       fraction=st.floats(1e-4, 0.49), h0=st.floats(-100.0, -0.01)
       | st.floats(0.01, 100.0))
def test_discrete_dc_gain_of_loop_is_g(gain, damping, fraction, h0):
    params = PPFParameters(gain, damping, fraction * RIG_FS_HZ, h0)
    b, a = discretise(params, RIG_FS_HZ)
    # The realised DC gain uses the rounded a1, a2; the residual is the
    # documented 1e-16 / (w_f T)^2 rounding.
    assert b.sum() / a.sum() * h0 == pytest.approx(gain, rel=1e-6, abs=1e-12)


def test_streaming_steady_state_gives_loop_dc_gain_g():
    params = paper_params(gain=0.3, h0=-2.5)
    controller = PPFController(params, RIG_FS_HZ, output_limit=10.0)
    v_s = 0.2
    out = controller.process_block(np.full(20_000, v_s))
    assert out[-1] * params.h0 / v_s == pytest.approx(0.3, rel=1e-9)


def test_zero_gain_is_no_control():
    controller = PPFController(paper_params(gain=0.0), RIG_FS_HZ, 1.0)
    assert np.all(controller.process_block(sine(F1_HZ, RIG_FS_HZ, 500)) == 0)


# --- discretisation accuracy -------------------------------------------------

@pytest.mark.parametrize("f_f_hz, fs_hz, zeta", ACCURACY_SETTINGS)
def test_discrete_matches_continuous_to_fs_over_10(f_f_hz, fs_hz, zeta):
    params = paper_params(damping=zeta, frequency_hz=f_f_hz, h0=-0.7)
    f = np.linspace(fs_hz / 1e5, fs_hz / 10, 2000)
    w = 2 * np.pi * f
    h_d = discrete_tf(params, fs_hz)(np.exp(1j * w / fs_hz))
    h_c = continuous_tf(params)(1j * w)
    ratio = h_d / h_c
    assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.1
    assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 1.0


# --- time responses vs python-control -----------------------------------------

@pytest.mark.parametrize("fs_hz", [2_000.0, 10_000.0])
def test_step_and_impulse_realise_the_discrete_tf(fs_hz):
    params = paper_params(h0=-1.3)
    n = int(0.2 * fs_hz)
    t = np.arange(n) / fs_hz
    pulse = np.zeros(n)
    pulse[0] = 1.0
    for u in (np.ones(n), pulse):
        controller = PPFController(params, fs_hz, output_limit=1e9)
        _, expected = control.forced_response(discrete_tf(params, fs_hz),
                                              T=t, U=u)
        np.testing.assert_allclose(controller.process_block(u), expected,
                                   rtol=0, atol=1e-12 * np.max(np.abs(expected)))


@pytest.mark.parametrize("f_f_hz, fs_hz, zeta", ACCURACY_SETTINGS[:5])
def test_step_response_matches_continuous(f_f_hz, fs_hz, zeta):
    """Step samples u[k] = 1, k >= 0, are those of an edge at t = -T/2.

    Against the continuous step response at t = kT + T/2 the remaining
    error is the O((w_f T)^2) discretisation error; the tolerance is
    (w_f T)^2 / 10 of the static gain (measured: about 0.04).
    """
    params = paper_params(damping=zeta, frequency_hz=f_f_hz, h0=0.8)
    n = int(0.3 * fs_hz)
    half_grid = np.arange(2 * n + 1) / (2 * fs_hz)
    _, y_c = control.step_response(continuous_tf(params), T=half_grid)
    controller = PPFController(params, fs_hz, output_limit=1e9)
    y_d = controller.process_block(np.ones(n))
    w_t = 2 * np.pi * f_f_hz / fs_hz
    np.testing.assert_allclose(y_d, y_c[1::2][:n], rtol=0,
                               atol=w_t ** 2 / 10 * abs(params.scale))


@pytest.mark.parametrize("f_f_hz, fs_hz, zeta", ACCURACY_SETTINGS[:5])
def test_impulse_response_matches_continuous(f_f_hz, fs_hz, zeta):
    """A unit sample / T against the continuous impulse response.

    The unit sample has width T, so the error is first order in w_f T; the
    tolerance is (w_f T) / 2 of the peak response (measured: <= 0.21).
    """
    params = paper_params(damping=zeta, frequency_hz=f_f_hz, h0=0.8)
    n = int(0.3 * fs_hz)
    t = np.arange(n) / fs_hz
    _, h_c = control.impulse_response(continuous_tf(params), T=t)
    pulse = np.zeros(n)
    pulse[0] = 1.0
    controller = PPFController(params, fs_hz, output_limit=1e9)
    h_d = controller.process_block(pulse) * fs_hz
    w_t = 2 * np.pi * f_f_hz / fs_hz
    np.testing.assert_allclose(h_d, h_c, rtol=0,
                               atol=w_t / 2 * np.max(np.abs(h_c)))


# --- block == streaming, bit for bit -----------------------------------------

params_strategy = st.builds(
    PPFParameters,
    gain=st.floats(0.0, 0.999),
    damping=st.floats(1e-3, 5.0),
    frequency_hz=st.floats(1.0, 2_000.0),
    h0=st.floats(0.01, 50.0) | st.floats(-50.0, -0.01),
)


@settings(max_examples=150, deadline=None)
@given(params=params_strategy, retuned=params_strategy,
       limit=st.floats(1e-3, 5.0),
       v_s=st.lists(st.floats(-1e3, 1e3), max_size=300),
       cuts=st.lists(st.integers(0, 300), max_size=6),
       retune_at=st.integers(0, 300))
def test_block_is_bit_identical_to_streaming(params, retuned, limit, v_s,
                                             cuts, retune_at):
    fs_hz = 5_000.0
    streaming = PPFController(params, fs_hz, limit)
    block = PPFController(params, fs_hz, limit)
    retune_at = min(retune_at, len(v_s))
    v_s = np.array(v_s, dtype=float)

    expected = []
    for k, x in enumerate(v_s):
        if k == retune_at:
            streaming.retune(retuned)
        expected.append(streaming.step(x))
    if retune_at == len(v_s):
        streaming.retune(retuned)

    bounds = sorted({0, retune_at, len(v_s), *(c for c in cuts
                                              if c <= len(v_s))})
    got = []
    for start, stop in zip(bounds[:-1], bounds[1:]):
        if start == retune_at:
            block.retune(retuned)
        got.append(block.process_block(v_s[start:stop]))
    if retune_at == len(v_s):
        block.retune(retuned)

    assert np.array_equal(np.concatenate([np.empty(0), *got]),
                          np.array(expected, dtype=float))
    assert block.state == streaming.state
    assert block.saturated == streaming.saturated
    assert block.saturation_count == streaming.saturation_count


# --- bumpless retuning -------------------------------------------------------

def _switch_jump(outputs, switch):
    """|y[switch] - y[switch-1]| and the max |diff| over the period before."""
    period = int(round(RIG_FS_HZ / F1_HZ))
    before = np.max(np.abs(np.diff(outputs[switch - period:switch])))
    return abs(outputs[switch] - outputs[switch - 1]), before


def _bumpless_run(new):
    """Retune from the paper tuning to ``new`` at an output peak.

    Returns the input, the output, the switch index, the output step across
    the switch and the largest step over the period before it.
    """
    old = paper_params()
    v_s = sine(F1_HZ, RIG_FS_HZ, 30_000)
    # Switch at the output peak of the last period before 2 s, where a gain
    # jump would be largest.
    period = int(round(RIG_FS_HZ / F1_HZ))
    probe = PPFController(old, RIG_FS_HZ, output_limit=100.0)
    first = probe.process_block(v_s[:20_000])
    switch = 20_000 - period + int(np.argmax(np.abs(first[-period:])))

    controller = PPFController(old, RIG_FS_HZ, output_limit=100.0)
    before = controller.process_block(v_s[:switch])
    controller.retune(new)
    out = np.concatenate([before, controller.process_block(v_s[switch:])])
    jump, normal = _switch_jump(out, switch)
    return v_s, out, switch, jump, normal


def _restart_jump(new, v_s, out, switch):
    """Output step when the filter restarts from zero state at the switch."""
    b_new, a_new = discretise(new, RIG_FS_HZ)
    restarted = np.concatenate([out[:switch],
                                signal.lfilter(b_new, a_new, v_s[switch:])])
    return _switch_jump(restarted, switch)[0]


def test_gain_retune_is_bumpless_while_naive_switches_jump():
    old, new = paper_params(), paper_params(gain=0.5)
    v_s, out, switch, jump, normal = _bumpless_run(new)
    assert jump <= 1.01 * normal

    # Naive 1: gain applied after a unity-DC filter, gain changed in place.
    b_old, a_old = discretise(old, RIG_FS_HZ)
    unity = signal.lfilter(b_old / old.scale, a_old, v_s)
    naive_gain = np.concatenate([old.scale * unity[:switch],
                                 new.scale * unity[switch:]])
    assert _switch_jump(naive_gain, switch)[0] > 10 * normal
    # Naive 2: restart from zero state with the new tuning.
    assert _restart_jump(new, v_s, out, switch) > 10 * normal


def test_retune_of_all_fields_is_bumpless():
    new = paper_params(gain=0.5, damping=0.5, frequency_hz=35.0, h0=1.5)
    v_s, out, switch, jump, normal = _bumpless_run(new)
    assert jump <= 1.01 * normal
    assert _restart_jump(new, v_s, out, switch) > 10 * normal


def test_retune_acts_from_next_sample_on_carried_state():
    controller = PPFController(paper_params(), RIG_FS_HZ, output_limit=100.0)
    controller.process_block(sine(F1_HZ, RIG_FS_HZ, 1234))
    before = controller.state
    new = paper_params(gain=0.5, frequency_hz=31.0)
    controller.retune(new)
    assert controller.state == before
    b, a = discretise(new, RIG_FS_HZ)
    x = 0.37
    expected = (b[0] * x + b[1] * before.v_s_1 + b[2] * before.v_s_2
                - a[1] * before.v_a_1 - a[2] * before.v_a_2)
    assert controller.step(x) == expected


def test_invalid_retune_raises_and_leaves_controller_unchanged():
    v_s = sine(F1_HZ, RIG_FS_HZ, 2000)
    controller = PPFController(paper_params(), RIG_FS_HZ, 1.0)
    twin = PPFController(paper_params(), RIG_FS_HZ, 1.0)
    controller.process_block(v_s[:1000])
    twin.process_block(v_s[:1000])
    with pytest.raises(ValueError, match="frequency_hz"):
        controller.retune(paper_params(frequency_hz=RIG_FS_HZ / 2))
    assert controller.params == twin.params
    assert controller.state == twin.state
    assert np.array_equal(controller.process_block(v_s[1000:]),
                          twin.process_block(v_s[1000:]))


# --- saturation and anti-windup ----------------------------------------------

def test_anti_windup_leaves_saturation_right_after_reversal():
    params = paper_params()
    limit = 1.0
    level = 5 * limit / params.scale  # unsaturated output would be 5 V
    n_hold = 5_000
    v_s = np.concatenate([np.full(n_hold, level), np.full(2_000, -level)])

    controller = PPFController(params, RIG_FS_HZ, limit)
    held = controller.process_block(v_s[:n_hold])
    assert held[-1] == limit and controller.saturated
    count = controller.saturation_count
    assert count > n_hold / 2
    released = controller.process_block(v_s[n_hold:])
    samples_to_leave = int(np.argmax(np.abs(released) < limit))
    assert samples_to_leave <= 3
    assert controller.saturation_count > count  # it saturates at -limit later

    # An unclamped filter with the same coefficients, only its output clipped.
    b, a = discretise(params, RIG_FS_HZ)
    clipped = np.clip(signal.lfilter(b, a, v_s), -limit, limit)[n_hold:]
    unclamped_to_leave = int(np.argmax(np.abs(clipped) < limit))
    assert unclamped_to_leave > 10 * max(samples_to_leave, 1)


def test_output_never_exceeds_limit_and_flag_clears():
    controller = PPFController(paper_params(), RIG_FS_HZ, 0.5)
    out = controller.process_block(sine(F1_HZ, RIG_FS_HZ, 5_000, 50.0))
    assert np.max(np.abs(out)) == 0.5
    assert controller.saturation_count > 0
    controller.process_block(np.zeros(3_000))
    assert not controller.saturated


# --- state, reset -------------------------------------------------------------

def test_state_reports_history_and_reset_zeroes_it():
    v_s = sine(F1_HZ, RIG_FS_HZ, 300, 20.0)
    controller = PPFController(paper_params(), RIG_FS_HZ, 0.1)
    out = controller.process_block(v_s)
    state = controller.state
    assert (state.v_s_1, state.v_s_2) == (v_s[-1], v_s[-2])
    assert (state.v_a_1, state.v_a_2) == (out[-1], out[-2])
    controller.reset()
    assert controller.state == type(state)(0.0, 0.0, 0.0, 0.0)
    assert controller.saturation_count == 0 and not controller.saturated
    fresh = PPFController(paper_params(), RIG_FS_HZ, 0.1)
    assert np.array_equal(controller.process_block(v_s),
                          fresh.process_block(v_s))


def test_coefficients_property_matches_discretise():
    params = paper_params(h0=-3.0)
    b, a = PPFController(params, RIG_FS_HZ, 1.0).coefficients
    b_ref, a_ref = discretise(params, RIG_FS_HZ)
    assert np.array_equal(b, b_ref) and np.array_equal(a, a_ref)


# --- input validation ---------------------------------------------------------

# The largest negative float; 0.0 and -0.0 are valid gains.
NEGATIVE = st.floats(max_value=-math.ulp(0.0))


@given(NEGATIVE | st.floats(min_value=1.0) | NAN_OR_INF)
def test_invalid_gain_rejected(gain):
    with pytest.raises(ValueError, match="gain"):
        paper_params(gain=gain)


@given(st.floats(max_value=0.0) | NAN_OR_INF)
def test_invalid_damping_rejected(damping):
    with pytest.raises(ValueError, match="damping"):
        paper_params(damping=damping)


@given(st.floats(max_value=0.0) | NAN_OR_INF)
def test_invalid_frequency_rejected(frequency_hz):
    with pytest.raises(ValueError, match="frequency_hz"):
        paper_params(frequency_hz=frequency_hz)


@given(st.floats(min_value=RIG_FS_HZ / 2, allow_infinity=False))
def test_frequency_at_or_above_nyquist_rejected(frequency_hz):
    params = paper_params(frequency_hz=frequency_hz)
    with pytest.raises(ValueError, match="frequency_hz"):
        params.validate(RIG_FS_HZ)
    with pytest.raises(ValueError, match="frequency_hz"):
        PPFController(params, RIG_FS_HZ, 1.0)


@given(st.sampled_from([0.0, -0.0]) | NAN_OR_INF)
def test_invalid_h0_rejected(h0):
    with pytest.raises(ValueError, match="h0"):
        paper_params(h0=h0)


@pytest.mark.parametrize("field", ["gain", "damping", "frequency_hz", "h0"])
@pytest.mark.parametrize("value", ["0.3", None, True])
def test_non_numeric_field_rejected(field, value):
    with pytest.raises(ValueError, match=field):
        paper_params(**{field: value})


@given(st.floats(max_value=0.0) | NAN_OR_INF)
def test_invalid_sample_rate_rejected(sample_rate_hz):
    with pytest.raises(ValueError, match="sample_rate_hz"):
        paper_params().validate(sample_rate_hz)
    with pytest.raises(ValueError, match="sample_rate_hz"):
        PPFController(paper_params(), sample_rate_hz, 1.0)


@given(st.floats(max_value=0.0) | NAN_OR_INF)
def test_invalid_output_limit_rejected(limit):
    with pytest.raises(ValueError, match="output_limit"):
        PPFController(paper_params(), RIG_FS_HZ, limit)


@given(NAN_OR_INF)
def test_non_finite_input_rejected_without_state_change(bad):
    controller = PPFController(paper_params(), RIG_FS_HZ, 1.0)
    controller.process_block([0.1, 0.2])
    before = controller.state
    with pytest.raises(ValueError, match="v_s"):
        controller.step(bad)
    with pytest.raises(ValueError, match="v_s"):
        controller.process_block([0.3, bad])
    with pytest.raises(ValueError, match="v_s"):
        controller.process_block([[0.3]])
    assert controller.state == before


# --- margins and closed loop ------------------------------------------------

# Documented plant: one mode at f1 with structural damping 0.11 plus a
# feedthrough, H22(s) = D + k w1^2 / (s^2 + 2 zeta_1 w1 s + w1^2); H0 = D + k.
W1 = 2 * np.pi * F1_HZ
MODE = control.tf([W1 ** 2], [1, 2 * 0.11 * W1, W1 ** 2])


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("gain", [0.3, 0.6])
def test_margins_match_python_control(sign, gain):
    h22_tf = sign * (0.2 + 0.8 * MODE)
    params = paper_params(gain=gain, h0=sign * 1.0)
    f = np.linspace(0.0, 1_000.0, 200_001)
    margins = open_loop_margins(params, f, h22_tf(2j * np.pi * f))

    # python-control on the negative-feedback equivalent -L (critical -1).
    gm, pm, sm, wpc, wgc, wms = control.stability_margins(
        -h22_tf * continuous_tf(params))
    assert margins["gain_margin"] == pytest.approx(gm, rel=1e-6)
    assert margins["gain_margin"] == pytest.approx(1 / gain, rel=1e-6)
    assert margins["gain_margin_db"] == pytest.approx(20 * np.log10(gm),
                                                      abs=1e-5)
    assert margins["gain_margin_frequency_hz"] == pytest.approx(
        wpc / (2 * np.pi), abs=0.01)
    assert margins["phase_margin_deg"] == pytest.approx(pm, abs=0.01)
    assert margins["phase_margin_frequency_hz"] == pytest.approx(
        wgc / (2 * np.pi), abs=0.01)
    assert margins["modulus_margin"] == pytest.approx(sm, abs=1e-6)
    assert margins["modulus_margin_frequency_hz"] == pytest.approx(
        wms / (2 * np.pi), abs=0.01)


def test_margins_without_crossovers():
    f = np.linspace(1.0, 100.0, 100)
    margins = open_loop_margins(paper_params(gain=0.1), f,
                                np.full(f.shape, 1.0 + 0j) * 0.01)
    assert margins["gain_margin"] == math.inf
    assert math.isnan(margins["gain_margin_frequency_hz"])
    assert margins["phase_margin_deg"] == math.inf
    assert math.isnan(margins["phase_margin_frequency_hz"])


def test_margins_reject_bad_grid():
    with pytest.raises(ValueError, match="frequencies_hz"):
        open_loop_margins(paper_params(), [2.0, 1.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="plant_h22"):
        open_loop_margins(paper_params(), [1.0, 2.0], [1.0])


def test_closed_loop_base_to_tip_matches_python_control_feedback():
    # One mode q driven by base acceleration and actuator voltage; tip
    # displacement and sensor voltage are read from q, the sensor with a
    # feedthrough d.  Inputs [z1'', V_a], outputs [z2, V_s].
    zeta_1, phi_base, phi_act, c_tip, c_sen, d = 0.11, -1.0, 0.8, 1e-3, W1 ** 2, 0.2
    plant = control.ss([[0, 1], [-W1 ** 2, -2 * zeta_1 * W1]],
                       [[0, 0], [phi_base, phi_act]],
                       [[c_tip, 0], [c_sen, 0]], [[0, 0], [0, d]])
    h0 = c_sen * phi_act / W1 ** 2 + d
    params = paper_params(gain=0.4, h0=h0)
    k = control.tf2ss(continuous_tf(params))
    # Controller as a 2x2 system: only V_s -> V_a is nonzero.
    k_full = control.ss(k.A, k.B @ [[0.0, 1.0]], [[0.0], [1.0]] @ k.C,
                        [[0.0, 0.0], [0.0, k.D[0, 0]]])
    closed = control.feedback(plant, k_full, sign=1)

    f = np.linspace(0.0, 200.0, 801)
    h = plant(2j * np.pi * f)
    got = closed_loop_base_to_tip(params, f, h[0, 0], h[0, 1], h[1, 0],
                                  h[1, 1])
    np.testing.assert_allclose(got, closed(2j * np.pi * f)[0, 0], rtol=1e-9)
    # PPF suppresses the resonance peak of the tip response.
    assert np.max(np.abs(got)) < np.max(np.abs(h[0, 0]))


def test_closed_loop_rejects_mismatched_shapes():
    with pytest.raises(ValueError, match="h21"):
        closed_loop_base_to_tip(paper_params(), [1.0, 2.0], [1, 1], [1, 1],
                                [1], [1, 1])


@given(st.floats(min_value=1e-12, max_value=1e3), st.sampled_from([-1.0, 1.0]),
       st.floats(min_value=-1e12, max_value=1e12, allow_nan=False))
def test_h0_is_allowed_exactly_with_the_design_sign_within_the_factor(magnitude, sign, h0):
    design = sign * magnitude
    low, high = ppf.h0_range(design)
    assert low <= design <= high and low * high > 0
    inside = h0 * design > 0 and magnitude / ppf.H0_RANGE_FACTOR <= abs(h0) <= (
        magnitude * ppf.H0_RANGE_FACTOR)
    if low <= h0 <= high:
        ppf.check_h0(h0, design)
        assert inside or math.isclose(abs(h0), magnitude / ppf.H0_RANGE_FACTOR) or \
            math.isclose(abs(h0), magnitude * ppf.H0_RANGE_FACTOR)
    else:
        with pytest.raises(ValueError, match=r'^h0 = .* V/V is outside'):
            ppf.check_h0(h0, design)
    ppf.check_h0(low, design)
    ppf.check_h0(high, design)
