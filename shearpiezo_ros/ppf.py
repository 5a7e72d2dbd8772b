"""Positive Position Feedback (PPF) controller core (ROS-free).

The control law on the sensor-to-actuator loop of the shear-piezo beam is

    K(s) = H0^-1 g w_f^2 / (s^2 + 2 zeta_f w_f s + w_f^2),    V_a = K V_s,

applied as *positive* feedback.  ``H0`` is the low-frequency gain of the plant
``H22 = V_s / V_a`` (it may be negative), ``g`` the dimensionless control gain,
``zeta_f`` the filter damping and ``w_f = 2 pi f_f`` the filter frequency.  With
this scaling the loop gain at DC is ``L(0) = H22(0) K(0) = g``; the closed loop
is statically stable only for ``g < 1`` (return difference ``1 - g > 0``).

Discretisation
--------------
The filter is discretised with **matched poles and a moment-matched
numerator**: the poles are mapped exactly, ``z_i = exp(p_i T)``, and the three
numerator coefficients are chosen so that the discrete frequency response
``N(e^{jwT}) / A(e^{jwT})`` equals ``K(jw)`` in its Taylor series in ``jwT``
up to and including the second-order term (unity DC gain, matched slope and
curvature).  For an undamped double integrator this construction gives
exactly the symmetric Numerov numerator ``[1, 10, 1] / 12``; with damping the
numerator becomes slightly asymmetric, which removes the phase error that a
fixed ``[1, 10, 1] / 12`` numerator leaves.  The coefficients are in closed
form (see `discretise`).

Candidates were evaluated numerically against ``K(jw)`` on 4000 frequencies in
``(0, f_s / 10]``; worst-case |magnitude error| / |phase error| over the
settings (f_f, f_s, zeta_f) = (29.5 Hz, 2 kHz, 0.3), (29.5 Hz, 10 kHz, 0.3),
(29.5 Hz, 10 kHz, 0.01), (29.5 Hz, 2 kHz, 0.9) and f_f = f_s/20 with zeta_f in
{0.05, 0.3, 0.9}:

=====================================  ==========  ==========
method                                 max dB err  max deg err
=====================================  ==========  ==========
Tustin (bilinear), no prewarp          0.872       9.40
Tustin prewarped at w_f                0.585       1.18
ZOH                                    0.149       18.0
FOH (triangle hold, scipy 'foh')       0.285       0.013
impulse invariant                      0.287       1.71
matched poles + [1, 10, 1] / 12        0.0072      1.71
matched poles + moment-matched (used)  0.0058      0.068
=====================================  ==========  ==========

ZOH carries the half-sample lag (18 deg at f_s / 10), Tustin warps the
roll-off, FOH droops by the triangle-hold factor sinc^2 (0.285 dB at
f_s / 10), and the fixed ``[1, 10, 1] / 12`` numerator has a phase error
``~ zeta_f w w_f T^2 / 6`` that exceeds 1 degree for zeta_f = 0.9 at
f_f = f_s / 20.  The chosen method also stays below 0.006 dB / 0.05 deg at
f_f = f_s / 10 (zeta_f = 0.3) and 0.005 dB / 0.15 deg at zeta_f = 2
(f_f = f_s / 20).  Its numerator has a direct feedthrough term
(``b0 != 0``), like Tustin and FOH.

Realisation, retuning and saturation
------------------------------------
The filter runs in direct form I with a *physical* state: the last two sensor
samples ``v_s[k-1], v_s[k-2]`` and the last two applied outputs
``v_a[k-1], v_a[k-2]`` (after saturation)::

    v_a[k] = b0 v_s[k] + b1 v_s[k-1] + b2 v_s[k-2] - a1 v_a[k-1] - a2 v_a[k-2]

Because ``a1 ~ -2`` and ``a2 ~ 1`` while the ``b_i`` are ``O((w_f T)^2)``,
the output is dominated by the extrapolation of its own history, so changing
``g``, ``zeta_f``, ``f_f`` or ``H0`` between two samples changes the next
output only by ``O((w_f T)^2)`` (bumpless); the new dynamics act from the
next sample.  Storing the *clamped* output in the history is the anti-windup:
during saturation the filter state is back-calculated to be consistent with
the voltage actually applied, so the output leaves the limit within a couple
of samples after the input reverses.  Measured (tests, f_s = 10 kHz, paper
tuning): switching g 0.3 -> 0.5 at an output peak moves the output by 1 % of
the largest sample-to-sample step of the period before (a restart from zero
state jumps by 54 times that step); after 0.5 s at 5x the limit the output
leaves saturation on the second sample after the input reverses, an
unclamped filter with clipped output on the 57th.

`PPFController.step` and `PPFController.process_block` are bit-identical:
the recursion with saturation is inherently sequential, and any vectorised
evaluation of it (``scipy.signal.lfilter``, prefix scans) orders the floating
point operations differently, or depends on whether the compiled loop uses
fused multiply-add.  The block form therefore vectorises only the
non-recursive part ``b0 v_s[k] + b1 v_s[k-1] + b2 v_s[k-2]`` (numpy ufuncs
round each product and sum exactly like Python floats, in the same order)
and runs the two-term recursion and clamp through the same scalar function
as `PPFController.step`.  A hypothesis test checks ``np.array_equal`` of
outputs and equality of the final state for random tunings, limits (with
saturation active), block splits and a retune mid-stream.

Frequency-response conventions
------------------------------
`open_loop_margins` and `closed_loop_base_to_tip` use the continuous ``K(jw)``
(the discrete equivalent differs by < 0.006 dB / 0.15 deg up to f_s / 10).
With positive feedback the loop gain is ``L = H22 K``, the return difference
``1 - L`` and the critical point ``L = +1``; this is the usual negative-feedback
analysis of ``-L``.
"""

import dataclasses
import math
import numbers

import numpy as np

__all__ = [
    "PPFParameters",
    "PPFState",
    "PPFController",
    "continuous_tf",
    "discretise",
    "controller_frequency_response",
    "open_loop_margins",
    "closed_loop_base_to_tip",
    "h0_range",
    "check_h0",
]


def _finite_real(name, value):
    """Return ``value`` as a float, or raise ValueError naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _positive_finite(name, value):
    """Return ``value`` as a float > 0, or raise ValueError naming ``name``."""
    value = _finite_real(name, value)
    if value <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return value


@dataclasses.dataclass(frozen=True)
class PPFParameters:
    """Tuning of the PPF filter; the fields are validated on construction.

    Parameters
    ----------
    gain : float
        Control gain g (dimensionless), 0 <= g < 1; g = 0 means no control,
        g >= 1 makes the closed loop statically unstable (1 - g <= 0).
    damping : float
        Filter damping ratio zeta_f (dimensionless), > 0.
    frequency_hz : float
        Filter frequency f_f = w_f / (2 pi) in Hz, > 0 (and below the Nyquist
        frequency of the sample rate, see `validate`).
    h0 : float
        Low-frequency gain H0 of the plant H22 = V_s / V_a in V/V, nonzero
        (may be negative).

    Raises
    ------
    ValueError
        If a field is not a finite real number or is out of range; the
        message names the field and the value.
    """

    gain: float
    damping: float
    frequency_hz: float
    h0: float

    def __post_init__(self):
        gain = _finite_real("gain", self.gain)
        if not 0.0 <= gain < 1.0:
            raise ValueError(
                f"gain must satisfy 0 <= gain < 1 (1 - gain is the static "
                f"return difference), got {gain!r}")
        damping = _positive_finite("damping", self.damping)
        frequency_hz = _positive_finite("frequency_hz", self.frequency_hz)
        h0 = _finite_real("h0", self.h0)
        if h0 == 0.0:
            raise ValueError(f"h0 must be nonzero, got {h0!r}")
        # Store plain floats so that equality and arithmetic do not depend on
        # the caller's numeric type (int, numpy scalar).
        for name, value in (("gain", gain), ("damping", damping),
                            ("frequency_hz", frequency_hz), ("h0", h0)):
            object.__setattr__(self, name, value)

    def validate(self, sample_rate_hz):
        """Check the parameters against a sample rate.

        Parameters
        ----------
        sample_rate_hz : float
            Sample rate f_s in Hz, finite and > 0.

        Returns
        -------
        float
            ``sample_rate_hz`` as a float.

        Raises
        ------
        ValueError
            If ``sample_rate_hz`` is invalid or ``frequency_hz`` is not below
            the Nyquist frequency ``sample_rate_hz / 2``.
        """
        sample_rate_hz = _positive_finite("sample_rate_hz", sample_rate_hz)
        nyquist_hz = sample_rate_hz / 2.0
        if self.frequency_hz >= nyquist_hz:
            raise ValueError(
                f"frequency_hz must be below the Nyquist frequency "
                f"{nyquist_hz!r} Hz, got {self.frequency_hz!r}")
        return sample_rate_hz

    @property
    def scale(self):
        """float: Static controller gain K(0) = g / H0 in V/V."""
        return self.gain / self.h0


def continuous_tf(params):
    """Continuous-time PPF filter K(s).

    Parameters
    ----------
    params : PPFParameters
        Filter tuning.

    Returns
    -------
    control.TransferFunction
        K(s) = (g / H0) w_f^2 / (s^2 + 2 zeta_f w_f s + w_f^2), s in rad/s.
    """
    import control  # here: importing python-control takes ~1.2 s, and only this needs it
    w_f = 2.0 * math.pi * params.frequency_hz
    return control.tf([params.scale * w_f ** 2],
                      [1.0, 2.0 * params.damping * w_f, w_f ** 2])


def _one_minus_damped_cos(damping, omega_t):
    """1 - cos(omega_t sqrt(1 - zeta^2)) without cancellation.

    Uses 1 - cos x = 2 sin^2(x / 2), continued as -2 sinh^2(x / 2) for
    zeta > 1 (real poles).
    """
    if damping < 1.0:
        return 2.0 * math.sin(omega_t * math.sqrt(1.0 - damping ** 2) / 2.0) ** 2
    return -2.0 * math.sinh(omega_t * math.sqrt(damping ** 2 - 1.0) / 2.0) ** 2


def discretise(params, sample_rate_hz):
    """Discrete PPF filter coefficients (matched poles, moment-matched zeros).

    With ``W = w_f T`` the poles ``exp(p_i T)`` give
    ``a1 = -2 exp(-zeta W) cos(W sqrt(1 - zeta^2))`` and
    ``a2 = exp(-2 zeta W)``.  Writing ``q = jwT``, the numerator must
    approximate ``G(q) = W^2 A(e^q) / (q^2 + 2 zeta W q + W^2)``, where
    ``A(e^q) = e^{2q} + a1 e^q + a2 = A0 + A1 q + A2 q^2 + ...`` with
    ``A0 = 1 + a1 + a2``, ``A1 = 2 + a1``, ``A2 = 2 + a1 / 2``.  Dividing the
    series gives ``G0 = A0``, ``G1 = A1 - 2 zeta G0 / W`` and
    ``G2 = A2 - (2 zeta W G1 + G0) / W^2``.  Matching
    ``b0 e^{2q} + b1 e^q + b2`` to ``G0 + G1 q + G2 q^2`` gives
    ``b0 = G2 - G1 / 2``, ``b1 = 2 (G1 - G2)``, ``b2 = G0 - b0 - b1``.

    Parameters
    ----------
    params : PPFParameters
        Filter tuning.
    sample_rate_hz : float
        Sample rate f_s in Hz.

    Returns
    -------
    b : numpy.ndarray, shape (3,)
        Numerator [b0, b1, b2] in powers of z^-1, including the gain g / H0.
    a : numpy.ndarray, shape (3,)
        Denominator [1, a1, a2] in powers of z^-1.

    Raises
    ------
    ValueError
        If the sample rate is invalid or f_f is not below Nyquist.

    Notes
    -----
    ``A0`` and ``A1`` are formed from ``1 - exp`` and ``1 - cos`` without
    cancellation; the series division still cancels terms of order one to
    leave coefficients of order W^2, so their relative rounding error is
    about 1e-16 / W^2 (about 3e-10 for f_f = 1 Hz at 10 kHz).
    """
    sample_rate_hz = params.validate(sample_rate_hz)
    w_t = 2.0 * math.pi * params.frequency_hz / sample_rate_hz
    zeta = params.damping
    decay = math.exp(-zeta * w_t)
    one_minus_decay = -math.expm1(-zeta * w_t)
    one_minus_cos = _one_minus_damped_cos(zeta, w_t)
    a1 = -2.0 * decay * (1.0 - one_minus_cos)
    a2 = decay ** 2
    # A0 = 1 + a1 + a2 and A1 = 2 + a1 are O(W^2) and O(W); forming them from
    # 1 - exp and 1 - cos keeps their relative accuracy, which the division
    # by W^2 below would otherwise destroy for low f_f / f_s.
    g0 = one_minus_decay ** 2 + 2.0 * decay * one_minus_cos
    a_1 = 2.0 * (one_minus_decay + decay * one_minus_cos)
    g1 = a_1 - 2.0 * zeta * g0 / w_t
    g2 = (1.0 + a_1 / 2.0) - (2.0 * zeta * w_t * g1 + g0) / w_t ** 2
    b0 = g2 - g1 / 2.0
    b1 = 2.0 * (g1 - g2)
    # Closing the sum on g0 = A0 makes the DC gain sum(b) / sum(a) exactly
    # one (to rounding) before the gain is applied.
    b2 = g0 - b0 - b1
    b = params.scale * np.array([b0, b1, b2])
    return b, np.array([1.0, a1, a2])


@dataclasses.dataclass(frozen=True)
class PPFState:
    """Physical filter state (direct form I history).

    Parameters
    ----------
    v_s_1, v_s_2 : float
        Sensor voltage at the previous and second previous sample, V.
    v_a_1, v_a_2 : float
        Applied (saturated) controller output at the previous and second
        previous sample, V.
    """

    v_s_1: float
    v_s_2: float
    v_a_1: float
    v_a_2: float


def _recurse(fir, v_a_1, v_a_2, a1, a2, limit):
    """One output sample from the FIR part and the output history.

    Shared by `PPFController.step` and `PPFController.process_block` so
    that both evaluate the recursion with the same float operations.

    Returns
    -------
    tuple of (float, bool)
        Clamped output in V and whether it was clamped.
    """
    v_a = fir - a1 * v_a_1 - a2 * v_a_2
    if v_a > limit:
        return limit, True
    if v_a < -limit:
        return -limit, True
    return v_a, False


class PPFController:
    """Streaming discrete PPF controller with output saturation.

    Parameters
    ----------
    params : PPFParameters
        Filter tuning.
    sample_rate_hz : float
        Sample rate f_s in Hz; f_f must be below f_s / 2.
    output_limit : float
        Symmetric output limit in V, finite and > 0; the output is clamped
        to [-output_limit, output_limit] with anti-windup.

    Raises
    ------
    ValueError
        If any argument is invalid.
    """

    def __init__(self, params, sample_rate_hz, output_limit):
        self._sample_rate_hz = params.validate(sample_rate_hz)
        self._limit = _positive_finite("output_limit", output_limit)
        self._set_params(params)
        self.reset()

    def _set_params(self, params):
        """Install coefficients; validation must already have passed."""
        b, a = discretise(params, self._sample_rate_hz)
        self._params = params
        self._b0, self._b1, self._b2 = (float(x) for x in b)
        self._a1, self._a2 = float(a[1]), float(a[2])

    def reset(self):
        """Zero the filter state and the saturation diagnostics."""
        self._v_s_1 = self._v_s_2 = 0.0
        self._v_a_1 = self._v_a_2 = 0.0
        self._saturated = False
        self._saturation_count = 0

    def retune(self, params):
        """Change the tuning bumplessly, keeping the physical state.

        The new coefficients act from the next sample; the output history is
        kept, so the output does not jump.

        Parameters
        ----------
        params : PPFParameters
            New tuning.

        Raises
        ------
        ValueError
            If ``params`` is invalid for the sample rate; the controller is
            then left unchanged.
        """
        params.validate(self._sample_rate_hz)
        self._set_params(params)

    def step(self, v_s):
        """Process one sensor sample.

        Parameters
        ----------
        v_s : float
            Sensor voltage V_s[k] in V, finite.

        Returns
        -------
        float
            Actuator command V_a[k] in V, within +/- `output_limit`.

        Raises
        ------
        ValueError
            If ``v_s`` is not a finite real number (state unchanged).
        """
        v_s = _finite_real("v_s", v_s)
        fir = self._b0 * v_s + self._b1 * self._v_s_1 + self._b2 * self._v_s_2
        v_a, clamped = _recurse(fir, self._v_a_1, self._v_a_2,
                                self._a1, self._a2, self._limit)
        self._v_s_2, self._v_s_1 = self._v_s_1, v_s
        self._v_a_2, self._v_a_1 = self._v_a_1, v_a
        self._saturated = clamped
        self._saturation_count += clamped
        return v_a

    def process_block(self, v_s):
        """Process a block of sensor samples; bit-identical to `step`.

        Parameters
        ----------
        v_s : array_like, shape (n,)
            Sensor voltages in V, finite; n may be 0.

        Returns
        -------
        numpy.ndarray, shape (n,)
            Actuator commands in V, equal bit for bit to calling `step` on
            each sample in turn; the controller ends in the same state.

        Raises
        ------
        ValueError
            If ``v_s`` is not one-dimensional or holds non-finite values
            (state unchanged).
        """
        v_s = np.asarray(v_s, dtype=float)
        if v_s.ndim != 1:
            raise ValueError(f"v_s must be one-dimensional, got shape "
                             f"{v_s.shape}")
        if not np.all(np.isfinite(v_s)):
            bad = v_s[~np.isfinite(v_s)][0]
            raise ValueError(f"v_s must be finite, got {bad!r}")
        if v_s.size == 0:
            return np.empty(0)
        history = np.concatenate(([self._v_s_2, self._v_s_1], v_s))
        # Same operation order as in step(): (b0 u0 + b1 u1) + b2 u2.
        fir = (self._b0 * history[2:] + self._b1 * history[1:-1]
               + self._b2 * history[:-2])
        out = np.empty(v_s.size)
        v_a_1, v_a_2 = self._v_a_1, self._v_a_2
        a1, a2, limit = self._a1, self._a2, self._limit
        count = 0
        clamped = False
        for k, fir_k in enumerate(fir.tolist()):
            v_a, clamped = _recurse(fir_k, v_a_1, v_a_2, a1, a2, limit)
            count += clamped
            out[k] = v_a
            v_a_2, v_a_1 = v_a_1, v_a
        self._v_s_2, self._v_s_1 = float(history[-2]), float(history[-1])
        self._v_a_2, self._v_a_1 = v_a_2, v_a_1
        self._saturated = clamped
        self._saturation_count += count
        return out

    @property
    def state(self):
        """PPFState: Current physical filter state."""
        return PPFState(self._v_s_1, self._v_s_2, self._v_a_1, self._v_a_2)

    @property
    def params(self):
        """PPFParameters: Current tuning."""
        return self._params

    @property
    def sample_rate_hz(self):
        """float: Sample rate in Hz."""
        return self._sample_rate_hz

    @property
    def output_limit(self):
        """float: Symmetric output limit in V."""
        return self._limit

    @property
    def coefficients(self):
        """tuple of numpy.ndarray: Current (b, a), each shape (3,)."""
        return (np.array([self._b0, self._b1, self._b2]),
                np.array([1.0, self._a1, self._a2]))

    @property
    def saturated(self):
        """bool: Whether the most recent output sample was clamped."""
        return self._saturated

    @property
    def saturation_count(self):
        """int: Number of clamped output samples since the last reset."""
        return self._saturation_count


def _frequency_grid(frequencies_hz):
    """Validate a frequency grid in Hz: 1-D, finite, >= 0, increasing."""
    f = np.asarray(frequencies_hz, dtype=float)
    if f.ndim != 1 or f.size < 2:
        raise ValueError(f"frequencies_hz must be 1-D with at least 2 "
                         f"points, got shape {f.shape}")
    if not np.all(np.isfinite(f)) or f[0] < 0.0:
        raise ValueError("frequencies_hz must be finite and >= 0, got "
                         f"range [{f.min()!r}, {f.max()!r}]")
    if not np.all(np.diff(f) > 0.0):
        raise ValueError("frequencies_hz must be strictly increasing")
    return f


def _response(name, values, shape):
    """Validate a complex frequency-response array of the given shape."""
    h = np.asarray(values, dtype=complex)
    if h.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {h.shape}")
    if not np.all(np.isfinite(h)):
        raise ValueError(f"{name} must be finite")
    return h


def controller_frequency_response(params, frequencies_hz):
    """Continuous K(j 2 pi f).

    Parameters
    ----------
    params : PPFParameters
        Filter tuning.
    frequencies_hz : array_like, shape (n,)
        Frequencies in Hz.

    Returns
    -------
    numpy.ndarray of complex, shape (n,)
        K at those frequencies, V/V.
    """
    w = 2.0 * math.pi * np.asarray(frequencies_hz, dtype=float)
    w_f = 2.0 * math.pi * params.frequency_hz
    s = 1j * w
    return params.scale * w_f ** 2 / (s ** 2 + 2.0 * params.damping * w_f * s
                                      + w_f ** 2)


def _crossing_positions(values):
    """Fractional grid indices where a sampled real function is zero.

    Exact zeros count at their index; sign changes are located by linear
    interpolation between the two neighbouring samples.
    """
    exact = np.flatnonzero(values == 0.0).astype(float)
    i = np.flatnonzero(values[:-1] * values[1:] < 0.0)
    between = i + values[i] / (values[i] - values[i + 1])
    return np.union1d(exact, between)


def open_loop_margins(params, frequencies_hz, plant_h22):
    """Stability margins of the positive-feedback loop L = H22 K.

    Conventions: the critical point is L = +1 (return difference 1 - L),
    i.e. the usual margins of the negative-feedback loop -L.  A phase
    crossover is where L crosses the positive real axis (Im L = 0,
    Re L > 0); the gain margin there is 1 / L (a ratio; > 1 means the gain
    can grow by that factor).  For PPF the crossover at DC gives 1 / g when
    the grid includes 0 Hz.  A gain crossover is where |L| = 1; the phase
    margin there is arg L wrapped to [-180, 180) degrees.  As in
    python-control, the reported gain margin is the one closest to 1 on a
    log scale and the phase margin the one smallest in magnitude.
    Crossovers are located by linear interpolation between grid points
    (of L for the gain margin, of |L| and unwrapped phase for the phase
    margin); the modulus margin min |1 - L| is taken on the grid.

    Parameters
    ----------
    params : PPFParameters
        Filter tuning.
    frequencies_hz : array_like, shape (n,)
        Strictly increasing frequencies in Hz, >= 0, n >= 2.
    plant_h22 : array_like of complex, shape (n,)
        Plant H22 = V_s / V_a at those frequencies, V/V.

    Returns
    -------
    dict
        ``gain_margin`` (ratio; inf if no phase crossover),
        ``gain_margin_db``, ``gain_margin_frequency_hz`` (nan if none),
        ``phase_margin_deg`` (inf if no gain crossover),
        ``phase_margin_frequency_hz`` (nan if none), ``modulus_margin``
        (min |1 - L|) and ``modulus_margin_frequency_hz``.

    Raises
    ------
    ValueError
        If the grid or the plant response is invalid.
    """
    f = _frequency_grid(frequencies_hz)
    h22 = _response("plant_h22", plant_h22, f.shape)
    loop = h22 * controller_frequency_response(params, f)
    index = np.arange(f.size, dtype=float)
    result = {}

    pos = _crossing_positions(loop.imag)
    re_cross = np.interp(pos, index, loop.real)
    pos, re_cross = pos[re_cross > 0.0], re_cross[re_cross > 0.0]
    if pos.size:
        gm = 1.0 / re_cross
        pick = np.argmin(np.abs(np.log(gm)))
        result["gain_margin"] = float(gm[pick])
        result["gain_margin_frequency_hz"] = float(np.interp(pos[pick],
                                                             index, f))
    else:
        result["gain_margin"] = math.inf
        result["gain_margin_frequency_hz"] = math.nan
    result["gain_margin_db"] = 20.0 * math.log10(result["gain_margin"])

    pos = _crossing_positions(np.abs(loop) - 1.0)
    if pos.size:
        phase_deg = np.interp(pos, index, np.degrees(np.unwrap(np.angle(loop))))
        pm = np.remainder(phase_deg + 180.0, 360.0) - 180.0
        pick = np.argmin(np.abs(pm))
        result["phase_margin_deg"] = float(pm[pick])
        result["phase_margin_frequency_hz"] = float(np.interp(pos[pick],
                                                              index, f))
    else:
        result["phase_margin_deg"] = math.inf
        result["phase_margin_frequency_hz"] = math.nan

    distance = np.abs(1.0 - loop)
    pick = int(np.argmin(distance))
    result["modulus_margin"] = float(distance[pick])
    result["modulus_margin_frequency_hz"] = float(f[pick])
    return result


def closed_loop_base_to_tip(params, frequencies_hz, h11, h12, h21, h22):
    """Closed-loop base-acceleration-to-tip response under PPF.

    Evaluates z2 / z1'' = H11 + H12 K (1 - H22 K)^-1 H21 (positive feedback
    V_a = K V_s) pointwise on frequency-response arrays.

    Parameters
    ----------
    params : PPFParameters
        Filter tuning.
    frequencies_hz : array_like, shape (n,)
        Frequencies in Hz, finite and >= 0.
    h11 : array_like of complex, shape (n,)
        Base acceleration to tip displacement z2 / z1'', m / (m/s^2).
    h12 : array_like of complex, shape (n,)
        Actuator voltage to tip displacement z2 / V_a, m/V.
    h21 : array_like of complex, shape (n,)
        Base acceleration to sensor voltage V_s / z1'', V / (m/s^2).
    h22 : array_like of complex, shape (n,)
        Actuator to sensor voltage V_s / V_a, V/V.

    Returns
    -------
    numpy.ndarray of complex, shape (n,)
        Closed-loop z2 / z1'' in m / (m/s^2).

    Raises
    ------
    ValueError
        If an array is invalid or 1 - H22 K is zero at some frequency.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f < 0.0):
        raise ValueError("frequencies_hz must be 1-D, finite and >= 0")
    h11, h12, h21, h22 = (_response(name, h, f.shape) for name, h in
                          (("h11", h11), ("h12", h12), ("h21", h21),
                           ("h22", h22)))
    k = controller_frequency_response(params, f)
    return_difference = 1.0 - h22 * k
    if np.any(return_difference == 0.0):
        raise ValueError("1 - H22 K is zero at some frequency; the closed "
                         "loop is singular there")
    return h11 + h12 * k * h21 / return_difference


H0_RANGE_FACTOR = 10.0  # how far h0 may be from the model's or identified H0, either way


def h0_range(design_h0, factor=H0_RANGE_FACTOR):
    """The values of h0 [V/V] that make sense for a plant whose H0 is about ``design_h0``
    (the model's or the identified value, nonzero): its sign, and a magnitude within
    ``factor`` of it. K scales with 1/h0, so the loop gain at DC is g H0 / h0: an h0 far
    off (1e9) leaves a PPF that does nothing, and one of the wrong sign feeds back
    negatively.

    Returns
    -------
    (float, float)
        The lower and upper end [V/V], both allowed.
    """
    return tuple(sorted((design_h0 / factor, design_h0 * factor)))


def check_h0(h0, design_h0, factor=H0_RANGE_FACTOR):
    """Raise ValueError naming h0 when it is outside :func:`h0_range` of ``design_h0``."""
    low, high = h0_range(design_h0, factor)
    if not low <= h0 <= high:
        raise ValueError(f"h0 = {h0!r} V/V is outside [{low:.6g}, {high:.6g}]: it must have "
                         f"the sign of the model's H0 ({design_h0:.6g} V/V) and be within a "
                         f"factor of {factor:g} of it")


class SwitchedPPF:
    """What ppf_controller does with its parameters and samples: the PPF core, built from
    the node's parameter values, retuned bumplessly, and switched on and off (off: 0 V, the
    filter restarts from rest). The node and the bag replay both run this, so a replay
    reproduces the node bit for bit.

    Parameters
    ----------
    values : dict
        ``gain``, ``damping``, ``frequency_hz``, ``h0``, ``enabled``, ``sample_rate_hz`` [Hz]
        and ``output_limit_v`` [V], as the node's parameters hold them.
    """

    def __init__(self, values):
        self.controller = None
        self.enabled = False
        self.apply(values)

    def apply(self, values):
        """Take a full set of parameter values; raises ValueError (naming the field) and
        changes nothing when they are invalid."""
        params = PPFParameters(gain=values['gain'], damping=values['damping'],
                               frequency_hz=values['frequency_hz'], h0=values['h0'])
        if self.controller is None:
            self.controller = PPFController(params, values['sample_rate_hz'],
                                            values['output_limit_v'])
        else:
            self.controller.retune(params)
        if not values['enabled']:
            self.controller.reset()
        self.enabled = values['enabled']

    def step(self, v_s):
        """The command [V] for one sample of V_s [V]."""
        return self.controller.step(v_s) if self.enabled else 0.0

    def block(self, v_s):
        """Commands [V] for consecutive samples ``v_s`` [V] (bit-identical to ``step``)."""
        if self.enabled:
            return self.controller.process_block(v_s)
        return np.zeros(len(v_s))
