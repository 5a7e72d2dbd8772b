"""Tests of shearpiezo_ros.signal_chain: charge amplifier, quantiser, ADC, tip laser."""
import math

import control
import numpy as np
import pytest
from hypothesis import given, strategies as st

from shearpiezo_ros.signal_chain import Adc, ChargeAmplifier, LaserSensor, Quantiser

RATE_HZ = 10_000.0
C_F = 22e-9
R_F = 2e6


def continuous_amplifier(capacitance_f=C_F, resistance_ohm=R_F):
    """V_s / Q = -R_f s / (R_f C_f s + 1), the model of RIG.md without the far pole."""
    return control.tf([-resistance_ohm, 0.0], [resistance_ohm * capacitance_f, 1.0])


def charge_signal(n, seed=1):
    """A smooth, broadband test charge [C] of about 1 nC."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE_HZ
    freqs = rng.uniform(1.0, 800.0, size=6)
    phases = rng.uniform(0, 2 * np.pi, size=6)
    return 1e-9 * (0.3 + np.sin(2 * np.pi * np.outer(t, freqs) + phases).sum(axis=1))


# ------------------------------------------------------------------ charge amplifier
def test_charge_amplifier_is_exact_for_piecewise_linear_charge():
    # python-control's continuous forced_response interpolates the input linearly between
    # samples: exactly the input model the discretisation claims to be exact for. Both
    # start at rest, which the two conventions agree on when q[0] = 0.
    q = charge_signal(4000)
    q -= q[0]
    t = np.arange(q.size) / RATE_HZ
    expected = control.forced_response(continuous_amplifier(), t, q).outputs
    got = ChargeAmplifier(RATE_HZ).process_block(q)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-9 * np.max(np.abs(expected)))


@pytest.mark.parametrize('frequency_hz', [1.0, 3.6168, 29.5, 200.0, 1000.0])
def test_charge_amplifier_frequency_response(frequency_hz):
    amplifier = ChargeAmplifier(RATE_HZ)
    omega = 2 * np.pi * frequency_hz
    settle_s = 10 * amplifier.time_constant_s
    periods = max(1, round(frequency_hz))  # about 1 s of whole periods for the fit
    n_settle = int(settle_s * RATE_HZ)
    n_fit = round(periods / frequency_hz * RATE_HZ)
    t = np.arange(n_settle + n_fit) / RATE_HZ
    q_amplitude_c = 1e-9
    v = amplifier.process_block(q_amplitude_c * np.sin(omega * t))[n_settle:]
    t_fit = t[n_settle:]
    basis = np.column_stack([np.sin(omega * t_fit), np.cos(omega * t_fit)])
    (in_phase, quadrature), *_ = np.linalg.lstsq(basis, v, rcond=None)
    measured = (in_phase + 1j * quadrature) / q_amplitude_c
    expected = complex(continuous_amplifier()(1j * omega))
    # Linear interpolation of a sine errs by at most (omega T)^2 / 8 of its amplitude; the
    # amplifier's peak gain over any input (L1 norm of its impulse response) is 2 / C_f.
    # The transient left after 10 tau is exp(-10) relative.
    bound = 2 / C_F * (omega / RATE_HZ) ** 2 / 8 + math.exp(-10) * 2 / C_F
    assert abs(measured - expected) <= bound


def test_charge_amplifier_step_response_brackets_continuous_step():
    # A sampled step is, to a piecewise-linear input model, a ramp over the sample before
    # t = 0; its response at t_k is the mean of the continuous step response over
    # [t_k, t_k + T]. The continuous response rises monotonically towards 0, so each sample
    # lies between the continuous step response at t_k and at t_k+1.
    n = 2000
    t = np.arange(n + 1) / RATE_HZ
    step = control.step_response(continuous_amplifier(), t).outputs * 1e-9
    v = ChargeAmplifier(RATE_HZ).process_block(np.full(n, 1e-9))
    assert np.all(step[:-1] <= v) and np.all(v <= step[1:])


def test_charge_amplifier_block_is_bit_identical_to_steps_and_reset_restarts():
    q = charge_signal(500, seed=7)
    amplifier = ChargeAmplifier(RATE_HZ)
    stepped = np.array([amplifier.step(x) for x in q])
    amplifier.reset()
    assert np.array_equal(amplifier.process_block(q), stepped)


def test_charge_amplifier_derived_quantities_follow_the_components():
    amplifier = ChargeAmplifier(RATE_HZ, feedback_capacitance_f=10e-9,
                                feedback_resistance_ohm=1e6)
    assert amplifier.time_constant_s == pytest.approx(1e6 * 10e-9)
    assert amplifier.corner_frequency_hz == pytest.approx(1 / (2 * np.pi * 1e6 * 10e-9))
    assert amplifier.passband_gain_v_per_c == pytest.approx(-1 / 10e-9)


@pytest.mark.parametrize('field', ['sample_rate_hz', 'feedback_capacitance_f',
                                   'feedback_resistance_ohm'])
@given(bad=st.sampled_from([0.0, -1.0, math.nan, math.inf, -math.inf, 'x', None]))
def test_charge_amplifier_rejects_bad_parameters(field, bad):
    kwargs = dict(sample_rate_hz=RATE_HZ)
    kwargs[field] = bad
    with pytest.raises(ValueError, match=field):
        ChargeAmplifier(**kwargs)


# ------------------------------------------------------------------------- quantiser
bits_st = st.integers(min_value=1, max_value=24)
full_scale_st = st.floats(min_value=1e-3, max_value=1e3)


@given(bits=bits_st, full_scale=full_scale_st, fraction=st.floats(-1.0, 1.0))
def test_quantiser_in_range_is_nearest_grid_point(bits, full_scale, fraction):
    q = Quantiser(bits, full_scale)
    x = fraction * (full_scale - q.lsb_v)  # inside the representable span
    value, clipped = q.quantise(x)
    assert not clipped
    # Half an LSB, plus the rounding of the subtraction itself (a few ulps of x).
    assert abs(value - x) <= q.lsb_v / 2 + 4 * np.spacing(abs(x) + q.lsb_v)
    code, _ = q.to_code(x)
    assert code == int(code) and q.min_code <= code <= q.max_code
    assert value == code * q.lsb_v


@given(bits=bits_st, full_scale=full_scale_st,
       x=st.floats(allow_nan=False, allow_infinity=True))
def test_quantiser_saturates_and_flags_exactly_when_out_of_range(bits, full_scale, x):
    q = Quantiser(bits, full_scale)
    value, clipped = q.quantise(x)
    lowest, highest = q.min_code * q.lsb_v, q.max_code * q.lsb_v
    assert lowest <= value <= highest
    # Exactly half an LSB beyond an end is a rounding tie; stay clear of it.
    margin = q.lsb_v / 2
    if x > highest + margin * (1 + 1e-9) or x < lowest - margin * (1 + 1e-9):
        assert clipped and value == (highest if x > 0 else lowest)
    elif lowest - margin * (1 - 1e-9) <= x <= highest + margin * (1 - 1e-9):
        assert not clipped


def test_quantiser_nan_is_passed_through_and_flagged():
    value, clipped = Quantiser(12, 10.0).quantise(math.nan)
    assert math.isnan(value) and clipped is True


def test_quantiser_code_range_and_lsb_follow_the_convention():
    q = Quantiser(16, 10.0)
    assert q.lsb_v == 20.0 / 2 ** 16
    assert (q.min_code, q.max_code) == (-2 ** 15, 2 ** 15 - 1)
    assert q.quantise(math.inf) == (q.max_code * q.lsb_v, True)
    assert q.quantise(-math.inf) == (q.min_code * q.lsb_v, True)


@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=20))
def test_quantiser_array_matches_scalars(xs):
    q = Quantiser(12, 10.0)
    values, clipped = q.quantise(np.array(xs, dtype=float))
    for x, v, c in zip(xs, values, clipped):
        v_scalar, c_scalar = q.quantise(x)
        assert c == c_scalar and (v == v_scalar or (math.isnan(v) and math.isnan(v_scalar)))


@given(bits=st.one_of(st.integers(max_value=0), st.integers(min_value=33),
                      st.just(True), st.just(12.0)))
def test_quantiser_rejects_bad_bits(bits):
    with pytest.raises(ValueError, match='bits'):
        Quantiser(bits, 10.0)


@given(full_scale=st.sampled_from([0.0, -1.0, math.nan, math.inf]))
def test_quantiser_rejects_bad_full_scale(full_scale):
    with pytest.raises(ValueError, match='full_scale_v'):
        Quantiser(12, full_scale)


def test_adc_counts_clipped_and_invalid_samples():
    adc = Adc()
    inputs = [0.0, 3.0, 12.0, -math.inf, math.nan]
    flags = [adc.sample(v)[1] for v in inputs]
    assert flags == [False, False, True, True, True]
    adc.sample(np.array([1.0, 20.0]))
    assert adc.samples == len(inputs) + 2
    assert adc.clipped_samples == sum(flags) + 1


# --------------------------------------------------------------------------- laser
@given(z=st.floats(-20e-3, 20e-3), centre=st.floats(-4e-3, 4e-3))
def test_laser_reports_out_of_range_and_quantises_in_range(z, centre):
    laser = LaserSensor(noise_rms_m=0.0, range_centre_m=centre)
    value, in_range = laser.measure(z, 0)
    assert in_range == (abs(z - centre) <= laser.measuring_range_m / 2)
    if in_range:
        assert abs(value - z) <= laser.resolution_m / 2 * (1 + 1e-9)
        steps = value / laser.resolution_m
        assert abs(steps - round(steps)) < 1e-6
    else:
        assert math.isnan(value)


def test_laser_non_finite_target_is_out_of_range():
    laser = LaserSensor()
    for z in (math.nan, math.inf, -math.inf):
        value, in_range = laser.measure(z, 3)
        assert math.isnan(value) and in_range is False


def test_laser_noise_belongs_to_the_sample_index_and_has_the_given_rms():
    z = np.zeros(20_000)
    whole, _ = LaserSensor(noise_rms_m=2e-6, seed=5).measure(z, 0)
    # a sensor that sees samples in chunks, or only from sample 9000 on, reads the same
    chunked_sensor = LaserSensor(noise_rms_m=2e-6, seed=5)
    chunked = np.concatenate([chunked_sensor.measure(z[:7], 0)[0],
                              [chunked_sensor.measure(0.0, 7)[0]],
                              chunked_sensor.measure(z[8:], 8)[0]])
    assert np.array_equal(whole, chunked)
    late, _ = LaserSensor(noise_rms_m=2e-6, seed=5).measure(z[9000:], 9000)
    assert np.array_equal(late, whole[9000:])
    other_seed, _ = LaserSensor(noise_rms_m=2e-6, seed=6).measure(z, 0)
    assert not np.array_equal(whole, other_seed)
    # Sample std of n Gaussian draws has a relative standard error of 1/sqrt(2n); allow
    # five of them plus the rounding to the 0.4 um grid (variance res^2 / 12).
    expected = math.sqrt(2e-6 ** 2 + 0.4e-6 ** 2 / 12)
    assert abs(np.std(whole) - expected) < 5 * expected / math.sqrt(2 * z.size)


@pytest.mark.parametrize('bad', [-1, 1.5, True, None])
def test_laser_sample_index_must_be_a_natural_number(bad):
    with pytest.raises(ValueError, match='sample_index'):
        LaserSensor().measure(0.0, bad)


def test_laser_offset_shifts_the_reading():
    value, in_range = LaserSensor(noise_rms_m=0.0, offset_m=10e-6).measure(1e-3, 0)
    assert in_range and value == pytest.approx(1e-3 + 10e-6, abs=0.2e-6)


@pytest.mark.parametrize('field, bad', [
    ('measuring_range_m', 0.0), ('resolution_m', -1e-6), ('noise_rms_m', -1.0),
    ('noise_rms_m', math.nan), ('seed', -1), ('seed', 1.5), ('range_centre_m', math.inf),
    ('offset_m', math.nan)])
def test_laser_rejects_bad_parameters(field, bad):
    with pytest.raises(ValueError, match=field):
        LaserSensor(**{field: bad})


# ------------------------------------------------- per-sample fast paths (plain floats)
def same_float(a, b):
    """Bit for bit: NaN equals NaN, -0.0 differs from 0.0."""
    return np.float64(a).tobytes() == np.float64(b).tobytes()


def grid_floats(lsb_v, bits):
    """Voltages on, between and half-way between codes (the rounding ties), around and
    beyond both ends of the code range."""
    fractions = st.sampled_from([0.0, 0.5, -0.5, 0.4999999999, 0.5000000001, 0.25])
    return st.builds(lambda n, f: (n + f) * lsb_v,
                     st.integers(-2 ** bits - 2, 2 ** bits + 2), fractions)


def any_volts(lsb_v, bits):
    return st.one_of(grid_floats(lsb_v, bits), st.floats(allow_nan=True, allow_infinity=True),
                     st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 1e308, -1e308]))


@given(data=st.data(), bits=st.integers(1, 32), full_scale=full_scale_st)
def test_quantise_one_is_the_general_path_bit_for_bit(data, bits, full_scale):
    q = Quantiser(bits, full_scale)
    x = data.draw(any_volts(q.lsb_v, bits))
    value, clipped = q.quantise_one(x)
    (scalar, scalar_clipped), (array, array_clipped) = q.quantise(x), q.quantise(np.array([x]))
    assert type(value) is float and type(clipped) is bool
    assert same_float(value, scalar) and same_float(value, array[0])
    assert clipped == scalar_clipped == array_clipped[0]


@given(xs=st.lists(any_volts(Quantiser(12, 10.0).lsb_v, 12), max_size=30))
def test_adc_sample_one_counts_as_the_array_path(xs):
    one, block = Adc(12, 10.0), Adc(12, 10.0)
    values = [one.sample_one(x) for x in xs]
    block_values, block_clipped = block.sample(np.array(xs, dtype=float))
    assert all(same_float(v, b) and c == bc
               for (v, c), b, bc in zip(values, block_values, block_clipped))
    assert (one.samples, one.clipped_samples) == (block.samples, block.clipped_samples)


laser_st = st.builds(LaserSensor, measuring_range_m=st.floats(1e-4, 1e-1),
                     resolution_m=st.floats(1e-9, 1e-5), noise_rms_m=st.floats(0.0, 1e-5),
                     seed=st.integers(0, 2 ** 32), range_centre_m=st.floats(-1e-2, 1e-2),
                     offset_m=st.floats(-1e-4, 1e-4))
displacement_st = st.one_of(st.floats(-0.1, 0.1), st.floats(allow_nan=True, allow_infinity=True),
                            st.sampled_from([0.0, -0.0]))


@given(laser=laser_st, zs=st.lists(displacement_st, min_size=1, max_size=10),
       first=st.integers(0, 3 * 4096))
def test_laser_measure_one_is_the_array_path_bit_for_bit(laser, zs, first):
    values, in_range = laser.measure(np.array(zs), first)
    for i, z in enumerate(zs):
        value, inside = laser.measure_one(z, first + i)
        assert type(value) is float and type(inside) is bool
        assert same_float(value, values[i]) and inside == in_range[i]


def test_laser_measure_one_takes_no_negative_sample_index():
    with pytest.raises(ValueError, match='sample_index'):
        LaserSensor().measure_one(0.0, -1)
