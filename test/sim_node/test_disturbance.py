"""Tests of sim_node.disturbance: base-acceleration generator and its validated spec."""
import math

import numpy as np
import pytest
from hypothesis import given, strategies as st

from sim_node.disturbance import BaseDisturbance, DisturbanceSpec

RATE_HZ = 10_000.0


def generator(**fields):
    return BaseDisturbance(RATE_HZ, DisturbanceSpec(**fields))


def zero_crossing_frequencies(x, rate_hz):
    """Instantaneous frequency [Hz] from the spacing of upward zero crossings, and when."""
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))
    return 1.0 / (np.diff(up) / rate_hz), up[1:] / rate_hz


def test_off_is_zero():
    assert np.array_equal(generator().block(0, 1000), np.zeros(1000))


def test_sine_has_amplitude_frequency_and_window():
    gen = generator(mode='sine', amplitude_m_per_s2=1.0, frequency_hz=29.5,
                    start_s=0.5, stop_s=6.0)
    x = gen.block(0, int(7 * RATE_HZ))
    t = np.arange(x.size) / RATE_HZ
    inside = (t >= 0.5) & (t < 6.0)
    assert np.all(x[~inside] == 0.0)
    assert x[np.argmax(inside)] == 0.0  # starts at phase 0, no step
    assert np.max(np.abs(x)) <= 1.0 and np.max(x) > 1.0 - 1e-3
    spectrum = np.abs(np.fft.rfft(x[inside]))
    peak_hz = np.fft.rfftfreq(np.count_nonzero(inside), 1 / RATE_HZ)[np.argmax(spectrum)]
    assert abs(peak_hz - 29.5) <= RATE_HZ / np.count_nonzero(inside)


@pytest.mark.parametrize('sweep', ['linear', 'log'])
def test_chirp_sweeps_from_f0_to_f1_over_its_duration_then_stops(sweep):
    f0, f1, duration = 5.0, 200.0, 2.0
    gen = generator(mode='chirp', f0_hz=f0, f1_hz=f1, duration_s=duration, sweep=sweep,
                    start_s=1.0)
    x = gen.block(0, int(4 * RATE_HZ))
    t = np.arange(x.size) / RATE_HZ
    assert np.all(x[(t < 1.0) | (t >= 1.0 + duration)] == 0.0)
    f, when = zero_crossing_frequencies(x[(t >= 1.0) & (t < 1.0 + duration)], RATE_HZ)
    if sweep == 'linear':
        expected = f0 + (f1 - f0) * when / duration
    else:
        expected = f0 * (f1 / f0) ** (when / duration)
    # One period measured between crossings is the mean frequency over it, reported at its
    # end: the error is at most the rise over one period, plus a sample of timing error.
    tolerance = np.abs(np.gradient(expected, when)) / f + 2 * f ** 2 / RATE_HZ
    assert np.all(np.abs(f - expected) <= tolerance)


def test_log_chirp_spends_equal_time_per_decade():
    x = generator(mode='chirp', f0_hz=10.0, f1_hz=1000.0, duration_s=2.0,
                  sweep='log').block(0, int(2 * RATE_HZ))
    f, when = zero_crossing_frequencies(x, RATE_HZ)
    middle = np.argmin(np.abs(when - 1.0))
    assert abs(f[middle] - 100.0) / 100.0 < 0.05  # geometric mean at half time


def test_noise_is_a_deterministic_function_of_seed_and_index():
    gen = generator(mode='noise', rms_m_per_s2=0.5, seed=42)
    whole = gen.block(0, 10_000)
    pieces = np.concatenate([gen.block(0, 3), gen.block(3, 5000), gen.block(5003, 4997)])
    assert np.array_equal(whole, pieces)
    indices = np.random.default_rng(0).permutation(10_000)[:200]
    assert all(gen.value(int(k)) == whole[k] for k in indices)
    assert np.array_equal(generator(mode='noise', rms_m_per_s2=0.5, seed=42).block(0, 10_000),
                          whole)
    assert not np.array_equal(generator(mode='noise', rms_m_per_s2=0.5, seed=43)
                              .block(0, 10_000), whole)


def test_noise_rms_and_whiteness():
    n = 100_000
    x = generator(mode='noise', rms_m_per_s2=2.0, seed=1).block(0, n)
    # Relative standard error of a sample std is 1/sqrt(2n); of a lag-1 correlation 1/sqrt(n).
    assert abs(np.std(x) - 2.0) < 5 * 2.0 / math.sqrt(2 * n)
    assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 5 / math.sqrt(n)


def test_noise_window():
    x = generator(mode='noise', start_s=0.1, stop_s=0.2).block(0, 3000)
    t = np.arange(3000) / RATE_HZ
    inside = (t >= 0.1) & (t < 0.2)
    assert np.all(x[~inside] == 0.0) and np.all(x[inside] != 0.0)


def test_configure_switches_at_runtime_and_keeps_absolute_time():
    gen = BaseDisturbance(RATE_HZ)
    assert gen.value(500) == 0.0
    gen.configure({'mode': 'sine', 'frequency_hz': 10.0})
    late = gen.value(500)
    assert late == generator(mode='sine', frequency_hz=10.0).block(0, 501)[500]
    assert gen.spec.mode == 'sine'


def test_configure_rejects_bad_spec_and_keeps_the_old_one():
    gen = BaseDisturbance(RATE_HZ, DisturbanceSpec(mode='sine'))
    with pytest.raises(ValueError, match='frequency_hz'):
        gen.configure({'mode': 'sine', 'frequency_hz': -1.0})
    with pytest.raises(ValueError, match='amplitude'):
        gen.configure({'amplitude': 1.0})  # unknown field named
    assert gen.spec == DisturbanceSpec(mode='sine')


specs = st.builds(
    DisturbanceSpec,
    mode=st.sampled_from(['off', 'sine', 'chirp', 'noise']),
    amplitude_m_per_s2=st.floats(0, 100), frequency_hz=st.floats(1e-3, 5e3),
    f0_hz=st.floats(1e-3, 5e3), f1_hz=st.floats(1e-3, 5e3), duration_s=st.floats(1e-3, 100),
    sweep=st.sampled_from(['linear', 'log']), rms_m_per_s2=st.floats(0, 100),
    seed=st.integers(0, 2 ** 32), start_s=st.floats(0, 10),
    stop_s=st.one_of(st.just(math.inf), st.floats(10.001, 100)))


@given(spec=specs, k0=st.integers(0, 10 ** 6), n=st.integers(0, 50))
def test_any_valid_spec_round_trips_and_gives_bounded_finite_values(spec, k0, n):
    assert DisturbanceSpec.from_dict(spec.to_dict()) == spec
    x = BaseDisturbance(RATE_HZ, spec).block(k0, n)
    assert x.shape == (n,) and np.all(np.isfinite(x))
    if spec.mode in ('sine', 'chirp'):
        assert np.all(np.abs(x) <= spec.amplitude_m_per_s2)


@given(field=st.sampled_from(['amplitude_m_per_s2', 'rms_m_per_s2', 'start_s']),
       bad=st.one_of(st.floats(max_value=-1e-300), st.just(math.nan), st.just(math.inf),
                     st.just('1'), st.just(None)))
def test_non_negative_fields_reject_bad_values_by_name(field, bad):
    with pytest.raises(ValueError, match=field):
        DisturbanceSpec.from_dict({field: bad})


@given(field=st.sampled_from(['frequency_hz', 'f0_hz', 'f1_hz', 'duration_s']),
       bad=st.one_of(st.floats(max_value=0.0), st.just(math.nan), st.just(math.inf),
                     st.just(True)))
def test_positive_fields_reject_bad_values_by_name(field, bad):
    with pytest.raises(ValueError, match=field):
        DisturbanceSpec.from_dict({field: bad})


@pytest.mark.parametrize('fields, name', [
    ({'mode': 'square'}, 'mode'), ({'sweep': 'cubic'}, 'sweep'), ({'seed': -1}, 'seed'),
    ({'seed': 1.0}, 'seed'), ({'start_s': 2.0, 'stop_s': 1.0}, 'stop_s'),
    ({'stop_s': math.nan}, 'stop_s')])
def test_other_fields_are_validated_by_name(fields, name):
    with pytest.raises(ValueError, match=name):
        DisturbanceSpec.from_dict(fields)


@pytest.mark.parametrize('k0, n', [(-1, 3), (0, -1), (1.5, 2)])
def test_block_rejects_bad_indices(k0, n):
    with pytest.raises(ValueError):
        BaseDisturbance(RATE_HZ).block(k0, n)


def test_rejects_bad_sample_rate():
    with pytest.raises(ValueError, match='sample_rate_hz'):
        BaseDisturbance(0.0)


def test_a_disturbance_computed_ahead_is_the_one_computed_block_by_block():
    """prepare() moves the computation out of a real-time loop's periods, not the values."""
    spec = {'mode': 'chirp', 'amplitude_m_per_s2': 2.0, 'f0_hz': 1.0, 'f1_hz': 500.0,
            'duration_s': 0.5, 'sweep': 'log', 'start_s': 0.01}
    ahead, by_blocks = BaseDisturbance(2000.0, spec), BaseDisturbance(2000.0, spec)
    ahead.prepare(0, 1500)
    assert [ahead.value(k) for k in range(2000)] == [by_blocks.value(k) for k in range(2000)]
