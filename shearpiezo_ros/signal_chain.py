"""Measurement chain of the rig: charge amplifier, bipolar ADC/DAC quantiser, tip laser.

Every class here is a plain-Python model of one piece of hardware, in SI units, with no ROS
dependency. Default values are those of the rig described in ``RIG.md`` (cRIO-9039 with an
NI 9201 12-bit input and an NI 9264 16-bit output module, a TL074 charge amplifier with
C_f = 22 nF and R_f = 2 MOhm, a Micro-Epsilon optoNCDT 1900 laser at the tip).
"""
import itertools
import math

import numpy as np

from shearpiezo_ros.seeded_noise import SeededNoise


def _require_positive_finite(name, value):
    """Raise ValueError naming ``name`` unless ``value`` is a finite number > 0."""
    if not (isinstance(value, (int, float, np.integer, np.floating))
            and math.isfinite(value) and value > 0):
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')


def _elementwise(one, values):
    """``one(x) -> (value, flag)`` on a scalar, or element by element on an array.

    The nodes convert one sample at a time, where plain floats are several times faster
    than numpy; arrays (offline use) go through the very same per-sample arithmetic.
    """
    if np.ndim(values) == 0:
        return one(float(values))
    pairs = [one(x) for x in np.asarray(values, dtype=float).ravel().tolist()]
    shape = np.shape(values)
    return (np.array([p[0] for p in pairs], dtype=float).reshape(shape),
            np.array([p[1] for p in pairs], dtype=bool).reshape(shape))


class ChargeAmplifier:
    """Inverting charge amplifier: sensor charge q [C] in, output voltage V_s [V] out.

    Continuous model (the second pole of the op-amp stage lies far above the band of
    interest and is left out)::

        V_s / Q = -R_f s / (R_f C_f s + 1)
                = -(1 / C_f) * (1 - 1 / (tau s + 1)),   tau = R_f C_f

    i.e. the pass-band gain is -1/C_f and a first-order high-pass with its corner at
    1 / (2 pi R_f C_f) (3.6 Hz with the defaults) removes the charge that leaks through R_f.
    The second form, ``V_s = -(q - q_lp) / C_f`` with ``q_lp`` the charge low-passed with
    time constant tau, needs a single state.

    Discretisation: the charge is a continuous physical signal that is *sampled*, not held,
    so it is modelled as piecewise linear between samples (first-order hold). For such an
    input the recursion below is exact: V_s[k] equals the continuous output at t_k. A
    zero-order hold would instead treat q as a staircase, which is exact only for steps and
    adds an average half-sample lag to the low-pass path.

    Parameters
    ----------
    sample_rate_hz : float
        Sampling rate [Hz], > 0.
    feedback_capacitance_f : float, optional
        C_f [F], > 0.
    feedback_resistance_ohm : float, optional
        R_f [Ohm], > 0.

    Notes
    -----
    With h = T / tau and a = exp(-h), the exact low-pass update over one sample for q
    rising linearly from q[k-1] to q[k] is::

        q_lp[k] = a q_lp[k-1] + b1 q[k] + b0 q[k-1],   b1 = 1 - (1 - a)/h,  b0 = (1 - a)/h - a

    Storing ``z = q_lp - b1 q`` instead of q_lp and q[k-1] keeps one state::

        q_lp[k] = z[k] + b1 q[k],   z[k+1] = a z[k] + (a b1 + b0) q[k]

    The amplifier starts (and :meth:`reset` returns it) at rest: q = 0 before the first
    sample, so the first sample is reached by a ramp over one period.
    """

    def __init__(self, sample_rate_hz, feedback_capacitance_f=22e-9,
                 feedback_resistance_ohm=2e6):
        _require_positive_finite('sample_rate_hz', sample_rate_hz)
        _require_positive_finite('feedback_capacitance_f', feedback_capacitance_f)
        _require_positive_finite('feedback_resistance_ohm', feedback_resistance_ohm)
        self.sample_rate_hz = float(sample_rate_hz)
        self.feedback_capacitance_f = float(feedback_capacitance_f)
        self.feedback_resistance_ohm = float(feedback_resistance_ohm)
        h = 1.0 / (self.sample_rate_hz * self.time_constant_s)
        a = math.exp(-h)
        # (1 - a)/h via expm1 keeps full precision when h is tiny (tau >> T).
        one_minus_a_over_h = -math.expm1(-h) / h
        self._a = a
        self._b1 = 1.0 - one_minus_a_over_h
        self._bz = a * self._b1 + (one_minus_a_over_h - a)
        self._gain = -1.0 / self.feedback_capacitance_f
        self._z = 0.0

    @property
    def time_constant_s(self):
        """High-pass time constant tau = R_f C_f [s]."""
        return self.feedback_resistance_ohm * self.feedback_capacitance_f

    @property
    def corner_frequency_hz(self):
        """High-pass corner 1 / (2 pi R_f C_f) [Hz]."""
        return 1.0 / (2.0 * math.pi * self.time_constant_s)

    @property
    def passband_gain_v_per_c(self):
        """High-frequency gain -1/C_f [V/C] (negative: the amplifier inverts)."""
        return self._gain

    def step(self, charge_c):
        """Advance one sample.

        Parameters
        ----------
        charge_c : float
            Sensor charge q[k] [C].

        Returns
        -------
        float
            Output voltage V_s[k] [V].
        """
        q = float(charge_c)
        lowpassed = self._z + self._b1 * q
        self._z = self._a * self._z + self._bz * q
        return self._gain * (q - lowpassed)

    def process_block(self, charge_c):
        """Run :meth:`step` over a block; bit-identical to calling it sample by sample.

        Parameters
        ----------
        charge_c : array_like, shape (n,)
            Charge samples [C].

        Returns
        -------
        numpy.ndarray, shape (n,)
            Output voltages [V].
        """
        q = np.asarray(charge_c, dtype=float)
        if q.ndim != 1:
            raise ValueError(f'charge_c must be one-dimensional, got shape {q.shape}')
        return np.array([self.step(sample) for sample in q], dtype=float)

    def reset(self):
        """Return to rest (zero charge history)."""
        self._z = 0.0


class Quantiser:
    """Bipolar converter grid shared by the ADC and the DAC models.

    Convention (two's-complement converter): ``lsb_v = 2 * full_scale_v / 2**bits`` and the
    codes run over ``[-2**(bits-1), 2**(bits-1) - 1]``, so the representable values are
    ``code * lsb_v`` from ``-full_scale_v`` to ``full_scale_v - lsb_v``. Inputs are rounded
    to the nearest code (ties to even, numpy's rounding).

    ``clipped`` is True when the returned value is not within half an LSB of the input:
    the input lay outside the code range (saturation, including +-inf) or was NaN. NaN has
    no meaningful code, so it is passed through as NaN (never turned into a plausible
    number) and flagged; callers decide what an invalid sample means.

    Parameters
    ----------
    bits : int
        Converter resolution, 1..32.
    full_scale_v : float
        Half the bipolar span [V], > 0 (10.0 for a +-10 V module).
    """

    def __init__(self, bits, full_scale_v):
        if isinstance(bits, bool) or not isinstance(bits, (int, np.integer)) \
                or not 1 <= bits <= 32:
            raise ValueError(f'bits must be an integer in 1..32, got {bits!r}')
        _require_positive_finite('full_scale_v', full_scale_v)
        self.bits = int(bits)
        self.full_scale_v = float(full_scale_v)
        self.lsb_v = 2.0 * self.full_scale_v / 2 ** self.bits
        self.min_code = -2 ** (self.bits - 1)
        self.max_code = 2 ** (self.bits - 1) - 1
        # the ends as floats: an input between them (scaled to codes) rounds to a code
        self._raw_span = (float(self.min_code), float(self.max_code))

    def to_code(self, value_v):
        """Nearest code to ``value_v``, saturated to the code range.

        Parameters
        ----------
        value_v : float or array_like
            Voltage(s) [V].

        Returns
        -------
        code : float or numpy.ndarray
            Integer-valued code(s) as floats; NaN where the input is NaN.
        clipped : bool or numpy.ndarray of bool
            True where the input was outside the code range or NaN.
        """
        return _elementwise(self._code_of, value_v)

    def _code_of(self, x):
        """(code, clipped) of one voltage, in plain floats: every case, the array path's."""
        if math.isnan(x):
            return math.nan, True
        raw = x / self.lsb_v
        if math.isinf(raw):
            return float(self.max_code if raw > 0 else self.min_code), True
        code = round(raw)  # ties to even, as numpy's rounding
        clipped = not self.min_code <= code <= self.max_code
        return float(min(max(code, self.min_code), self.max_code)), clipped

    def quantise_one(self, value_v):
        """:meth:`quantise` of one float, bit for bit, in plain floats (a node's per-sample
        path): (value [V], clipped)."""
        raw = value_v / self.lsb_v
        lowest, highest = self._raw_span
        if lowest <= raw <= highest:  # False for NaN: the general path settles the rest
            return round(raw) * self.lsb_v, False
        code, clipped = self._code_of(value_v)
        return code * self.lsb_v, clipped

    def from_code(self, code):
        """Voltage [V] of a code (integer or array of integers)."""
        if np.ndim(code) == 0:
            return float(code) * self.lsb_v
        return np.asarray(code, dtype=float) * self.lsb_v

    def quantise(self, value_v):
        """Quantise to the grid.

        Parameters
        ----------
        value_v : float or array_like
            Voltage(s) [V].

        Returns
        -------
        value : float or numpy.ndarray
            ``code * lsb_v`` [V]; NaN where the input is NaN.
        clipped : bool or numpy.ndarray of bool
            See the class docstring.
        """
        code, clipped = self.to_code(value_v)
        return self.from_code(code), clipped


class Adc:
    """Analog input channel: a :class:`Quantiser` that counts clipped samples.

    Defaults model the NI 9201 (12 bit, +-10 V). The counters are diagnostics for the
    acquisition node: a clipped sample means the charge amplifier output left the input
    range (or was NaN) and the reading is not trustworthy.

    Parameters
    ----------
    bits : int, optional
        Resolution.
    full_scale_v : float, optional
        Input range +-full_scale_v [V].
    """

    def __init__(self, bits=12, full_scale_v=10.0):
        self.quantiser = Quantiser(bits, full_scale_v)
        self.samples = 0
        self.clipped_samples = 0

    def sample(self, value_v):
        """Convert one voltage or an array of voltages; see :meth:`Quantiser.quantise`."""
        value, clipped = self.quantiser.quantise(value_v)
        if isinstance(clipped, bool):
            self._count(clipped)
        else:
            self.samples += clipped.size
            self.clipped_samples += int(np.count_nonzero(clipped))
        return value, clipped

    def sample_one(self, value_v):
        """:meth:`sample` of one float, in plain floats (the node's per-sample path)."""
        value, clipped = self.quantiser.quantise_one(value_v)
        self._count(clipped)
        return value, clipped

    def _count(self, clipped):
        self.samples += 1
        self.clipped_samples += clipped


class LaserSensor:
    """Tip laser: true tip displacement z2 [m] in, the sensor's reading out.

    The reading is ``true + offset + noise`` rounded to the output resolution. Defaults are
    datasheet-like values for an optoNCDT ILD1900-10 (10 mm measuring range, about 0.4 um
    resolution); edit them to match the unit actually fitted. The measuring range is centred
    on the tip's rest position shifted by ``range_centre_m`` (where the sensor was mounted).

    A target outside the measuring range is REPORTED, never clipped: the reading is NaN and
    ``in_range`` is False, as the real sensor outputs an error value there.

    Parameters
    ----------
    measuring_range_m : float, optional
        Full measuring range [m], > 0.
    resolution_m : float, optional
        Output resolution (grid step) [m], > 0.
    noise_rms_m : float, optional
        Gaussian measurement noise, rms [m], >= 0. The default 0.4 um matches the
        resolution order of magnitude; set 0 for a noise-free sensor.
    seed : int, optional
        Seed of the noise. The noise of sample k depends only on the seed and k
        (:mod:`shearpiezo_ros.seeded_noise`), so a reading is reproducible however many
        earlier samples the sensor saw.
    range_centre_m : float, optional
        Displacement of the middle of the measuring range from the rest position [m].
    offset_m : float, optional
        Constant reading error (mounting/zeroing offset) added to every reading [m].
    """

    def __init__(self, measuring_range_m=10e-3, resolution_m=0.4e-6, noise_rms_m=0.4e-6,
                 seed=0, range_centre_m=0.0, offset_m=0.0):
        _require_positive_finite('measuring_range_m', measuring_range_m)
        _require_positive_finite('resolution_m', resolution_m)
        if not (math.isfinite(noise_rms_m) and noise_rms_m >= 0):
            raise ValueError(f'noise_rms_m must be finite and >= 0, got {noise_rms_m!r}')
        for name, value in (('range_centre_m', range_centre_m), ('offset_m', offset_m)):
            if not math.isfinite(value):
                raise ValueError(f'{name} must be finite, got {value!r}')
        self.measuring_range_m = float(measuring_range_m)
        self.resolution_m = float(resolution_m)
        self.noise_rms_m = float(noise_rms_m)
        self.range_centre_m = float(range_centre_m)
        self.offset_m = float(offset_m)
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ValueError(f'seed must be an integer >= 0, got {seed!r}')
        self.seed = int(seed)
        self._noise = SeededNoise(seed)
        self._half_range_m = self.measuring_range_m / 2

    def measure(self, displacement_m, sample_index):
        """Measure one displacement, or an array of consecutive samples.

        Parameters
        ----------
        displacement_m : float or array_like
            True tip displacement from rest [m].
        sample_index : int
            Index k >= 0 of the (first) sample: it selects the noise value.

        Returns
        -------
        value_m : float or numpy.ndarray
            Reading [m]; NaN where out of range.
        in_range : bool or numpy.ndarray of bool
            False where the target is outside the measuring range (or not finite).
        """
        if isinstance(sample_index, bool) or not isinstance(sample_index, (int, np.integer)) \
                or sample_index < 0:
            raise _sample_index_error(sample_index)
        k = itertools.count(int(sample_index))  # consecutive samples from sample_index
        return _elementwise(lambda z: self.measure_one(z, next(k)), displacement_m)

    def prepare(self, samples):
        """Draw the noise of samples ``0 .. samples - 1`` ahead (see
        :meth:`shearpiezo_ros.seeded_noise.SeededNoise.prepare`)."""
        self._noise.prepare(samples)

    def measure_one(self, displacement_m, sample_index):
        """:meth:`measure` of one displacement [m] at sample ``sample_index`` (an int), in
        plain floats (a node's per-sample path): (reading [m], in_range)."""
        if sample_index < 0:
            raise _sample_index_error(sample_index)
        z = displacement_m
        if not abs(z - self.range_centre_m) <= self._half_range_m:  # NaN too
            return math.nan, False
        noise = self.noise_rms_m * self._noise.at(sample_index)
        return round((z + self.offset_m + noise) / self.resolution_m) * self.resolution_m, True


def _sample_index_error(sample_index):
    return ValueError(f'sample_index must be an integer >= 0, got {sample_index!r}')
