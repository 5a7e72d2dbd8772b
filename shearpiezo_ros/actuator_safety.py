"""Safety core of the actuator driver: voltage and slew limits, watchdog, arming, e-stop.

A high-voltage amplifier (200 V/V) drives the piezo shear actuator from a DAC. This module
decides, once per control period, the voltage actually applied to the actuator. Whatever
arrives through :meth:`ActuatorSafety.command` (NaN, +-inf, 1e9, bursts, silence) and
whatever is called in between (arm, disarm, e-stop, limit changes), the applied voltage

* lies on the DAC grid: ``dac_code * lsb * amplifier_gain``, a code of the converter;
* never exceeds ``ActuatorLimits.effective_limit_v`` in magnitude (the one exception is a
  user limit lowered below the present output: the output then ramps down to the new limit
  at the slew rate instead of jumping, see :meth:`ActuatorSafety.set_limits`);
* never changes by more than ``slew_rate_v_per_s / sample_rate_hz`` between two ticks.

All three hold *after* quantisation: each tick picks, among the DAC codes that satisfy both
bounds, the one closest to the limited target. The previous output is such a code, so the
choice always exists; the bounds are checked with the same floating-point expressions a
caller would use (``abs(v) <= limit``, ``abs(v - previous) <= max_step``).

Every path to 0 V (disarm, e-stop, fault, watchdog) is a ramp at the slew rate: a voltage step on a
piezo is itself a hazard (current spike, mechanical shock), so there is no "hard zero".
"""
import dataclasses
import enum
import math
from dataclasses import dataclass

from shearpiezo_ros.signal_chain import Quantiser


class ArmState(enum.Enum):
    """Arming state of the actuator driver."""

    DISARMED = 'disarmed'  #: target 0 V, commands ignored; the initial state
    ARMED = 'armed'  #: commands accepted (within limits)
    ESTOP = 'estop'  #: latched emergency stop: target 0 V until arm() succeeds
    FAULT = 'fault'  #: latched fault (e.g. the scan clock went back): 0 V until arm()


_ARMED = ArmState.ARMED  # a module global: the per-sample checks skip the class lookup


def _check_positive(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value) or value <= 0:
        raise ValueError(f'{name} must be a finite number > 0, got {value!r}')


@dataclass(frozen=True)
class ActuatorLimits:
    """Validated limits of the actuator path. All fields are checked on construction.

    Attributes
    ----------
    user_limit_v : float
        Operator voltage limit [V], > 0. It can only lower the effective limit. The default
        equals the DAC x amplifier ceiling so that it restricts nothing by itself; lower it
        for a first power-on.
    slew_rate_v_per_s : float
        Maximum rate of change of the applied voltage [V/s], > 0. Default 1e5 V/s: 10 V per
        sample at 10 kHz, 0 to 200 V in 2 ms. It passes a full +-200 V sine up to
        1e5 / (2 pi 200) = 80 Hz (the fundamental is 29.5 Hz) and a 15 V identification chirp
        up to 1 kHz, while the charging current of the about 12 nF piezo stays near
        C dV/dt = 1.2 mA, and it turns a wild command into a ramp rather than a step.
    watchdog_periods : int
        Control periods a command is held without a fresh one before the target falls to
        0 V, >= 1. Default 100 (10 ms at 10 kHz, a third of the 34 ms fundamental period):
        a command held longer is no longer feedback but a stale offset.
    amplifier_gain_v_per_v : float
        High-voltage amplifier gain [V/V] (Smart Material HVA 1500/500: 200).
    dac_full_scale_v : float
        DAC converter range +-dac_full_scale_v [V]; with ``dac_bits`` it sets the LSB. The
        NI 9264 is a +-10 V module.
    dac_bits : int
        DAC resolution (NI 9264: 16).
    dac_output_limit_v : float
        Largest DAC output allowed [V], <= dac_full_scale_v (the rig limits it to 1 V).
    piezo_field_limit_v_per_m : float
        Maximum field in the piezo [V/m] (640 V/mm).
    piezo_thickness_m : float
        Piezo thickness t_p [m] (0.5 mm); field limit x thickness is an absolute ceiling.
    """

    user_limit_v: float = 200.0
    slew_rate_v_per_s: float = 1e5
    watchdog_periods: int = 100
    amplifier_gain_v_per_v: float = 200.0
    dac_full_scale_v: float = 10.0
    dac_bits: int = 16
    dac_output_limit_v: float = 1.0
    piezo_field_limit_v_per_m: float = 640e3
    piezo_thickness_m: float = 0.5e-3

    def __post_init__(self):
        for name in ('user_limit_v', 'slew_rate_v_per_s', 'amplifier_gain_v_per_v',
                     'dac_full_scale_v', 'dac_output_limit_v', 'piezo_field_limit_v_per_m',
                     'piezo_thickness_m'):
            _check_positive(name, getattr(self, name))
        for name in ('watchdog_periods', 'dac_bits'):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f'{name} must be an integer >= 1, got {value!r}')
        if self.dac_output_limit_v > self.dac_full_scale_v:
            raise ValueError(
                f'dac_output_limit_v must be <= dac_full_scale_v '
                f'({self.dac_full_scale_v!r}), got {self.dac_output_limit_v!r}')

    @property
    def hardware_limit_v(self):
        """Ceiling set by the hardware [V]: min(DAC limit x gain, field limit x t_p)."""
        return min(self.dac_output_limit_v * self.amplifier_gain_v_per_v,
                   self.piezo_field_limit_v_per_m * self.piezo_thickness_m)

    @property
    def effective_limit_v(self):
        """Limit in force [V]: min(user limit, hardware ceiling)."""
        return min(self.user_limit_v, self.hardware_limit_v)


@dataclass(frozen=True)
class ActuatorStatus:
    """Snapshot of the driver for diagnostics. Voltages in V at the actuator."""

    state: ArmState
    watchdog_tripped: bool
    applied_v: float
    dac_code: int
    target_v: float
    effective_limit_v: float
    ticks: int
    rejected_commands: int  #: non-finite or non-numeric commands
    ignored_commands: int  #: valid commands received while not ARMED
    voltage_limited_samples: int  #: ticks whose target exceeded the effective limit
    slew_limited_samples: int  #: ticks whose (limited) target was beyond one slew step
    watchdog_trips: int
    emergency_stops: int
    faults: int
    fault_reason: str  #: why the fault in force was latched ('' unless state is FAULT)
    last_fault_reason: str  #: why the last fault was latched, kept after re-arming ('' if none)


# Operator settings that may change while running; the hardware description may not.
_RUNTIME_FIELDS = ('user_limit_v', 'slew_rate_v_per_s', 'watchdog_periods')


def min_slew_rate_v_per_s(limits, sample_rate_hz):
    """The lowest slew rate [V/s] the safety core takes with ``limits`` at
    ``sample_rate_hz`` [Hz]: two DAC codes per period (one code a period would round
    every step to the same code)."""
    code_step_v = (Quantiser(limits.dac_bits, limits.dac_full_scale_v).lsb_v
                   * limits.amplifier_gain_v_per_v)
    return 2 * code_step_v * sample_rate_hz


class ActuatorSafety:
    """Turns actuator commands into a safe applied voltage, one tick per control period.

    Parameters
    ----------
    limits : ActuatorLimits
        Validated limits.
    sample_rate_hz : float
        Control rate [Hz], > 0: the rate at which :meth:`tick` is called.

    Raises
    ------
    ValueError
        If the slew limit allows fewer than two DAC codes of movement per period (the
        output could not be guaranteed to move, in floating point, while staying within
        the slew bound).

    Notes
    -----
    State machine:

    * Starts DISARMED with 0 V applied.
    * :meth:`arm` moves DISARMED, ESTOP or FAULT to ARMED, but only once the output is back at
      0 V (it returns False while a ramp-down is in progress, and the caller retries); it
      then ``fault_reason`` is empty again, the reason stays in ``last_fault_reason``. So
      an e-stop cannot be cleared while the actuator is still energised, and arming always
      starts from a known 0 V with target 0 V until the first fresh command.
    * :meth:`disarm` moves ARMED to DISARMED; in ESTOP or FAULT it does nothing (only
      arm() clears the latch).
    * :meth:`emergency_stop` latches ESTOP from any state.
    * :meth:`fault` latches FAULT from any state: the same ramp as an e-stop, raised by the
      driver itself (a scan clock that went back or stopped), with the reason kept.
    * Leaving ARMED sets the target to 0 V; the output ramps there at the slew rate.

    Watchdog (ARMED only): a valid command is held for ``watchdog_periods`` ticks. If no
    new valid command arrives by then, the next tick trips the watchdog: the target becomes
    0 V, ``watchdog_tripped`` is set and ``watchdog_trips`` counts the event. The next valid
    command clears the trip and is applied. Arming starts the count as if a 0 V command
    had just arrived.
    """

    def __init__(self, limits, sample_rate_hz):
        if not isinstance(limits, ActuatorLimits):
            raise ValueError(f'limits must be an ActuatorLimits, got {limits!r}')
        _check_positive('sample_rate_hz', sample_rate_hz)
        self._sample_rate_hz = float(sample_rate_hz)
        self._dac = Quantiser(limits.dac_bits, limits.dac_full_scale_v)
        # Actuator volts per DAC code.
        self._code_step_v = self._dac.lsb_v * limits.amplifier_gain_v_per_v
        self._check_slew_resolution(limits)
        self._put_in_force(limits)
        self._state = ArmState.DISARMED
        self._code = 0
        self._target_v = 0.0
        self._periods_since_command = 0
        self._watchdog_tripped = False
        self._fault_reason = ''
        self._counts = dict(ticks=0, rejected_commands=0, ignored_commands=0,
                            voltage_limited_samples=0, slew_limited_samples=0,
                            watchdog_trips=0, emergency_stops=0, faults=0)

    # ----------------------------------------------------------------- configuration
    @property
    def limits(self):
        """The :class:`ActuatorLimits` in force."""
        return self._limits

    @property
    def sample_rate_hz(self):
        """Control rate [Hz]."""
        return self._sample_rate_hz

    @property
    def max_step_v(self):
        """Largest change of the applied voltage between two ticks [V]."""
        return self._limits.slew_rate_v_per_s / self._sample_rate_hz

    @property
    def code_step_v(self):
        """Actuator voltage of one DAC code [V]."""
        return self._code_step_v

    def set_limits(self, **changes):
        """Change operator limits at runtime, bumplessly.

        Parameters
        ----------
        **changes
            Any of ``user_limit_v``, ``slew_rate_v_per_s``, ``watchdog_periods``. The
            hardware fields cannot change while running.

        Returns
        -------
        ActuatorLimits
            The new limits, now in force.

        Raises
        ------
        ValueError
            For an unknown or hardware field, or a value that fails validation; the limits
            in force are then unchanged.

        Notes
        -----
        Nothing jumps: the slew bound always applies relative to the previous output. If
        the user limit is lowered below the present output, the output ramps down at the
        slew rate and is within the new limit after at most
        ``ceil((|applied| - limit) / step) + 1`` ticks, where ``step`` is the slew step on
        the DAC grid, ``floor(max_step_v / code_step_v) * code_step_v``: a tick moves by
        whole codes within the slew bound (a ramp to 0 V likewise takes
        ``ceil(|applied| / step)`` ticks, not ``ceil(|applied| / max_step_v)``).
        """
        unknown = sorted(set(changes) - set(_RUNTIME_FIELDS))
        if unknown:
            raise ValueError(f'cannot change {unknown[0]!r} at runtime; '
                             f'allowed: {", ".join(_RUNTIME_FIELDS)}')
        new = dataclasses.replace(self._limits, **changes)
        self._check_slew_resolution(new)
        self._put_in_force(new)
        return new

    def _put_in_force(self, limits):
        """Take ``limits`` and what each tick derives from them alone: the limit [V], the
        slew step [V] and the codes within the limit (the very expressions of a tick, once
        per change instead of once per tick)."""
        self._limits = limits
        self._limit_v = limits.effective_limit_v
        self._max_step_v = self.max_step_v
        self._limit_span = self._code_span(0.0, self._limit_v, 0)

    def _check_slew_resolution(self, limits):
        lowest = min_slew_rate_v_per_s(limits, self._sample_rate_hz)
        if limits.slew_rate_v_per_s < lowest:
            raise ValueError(
                f'slew_rate_v_per_s must allow at least two DAC codes per period '
                f'(>= {lowest!r} V/s at {self._sample_rate_hz!r} Hz), got '
                f'{limits.slew_rate_v_per_s!r}')

    # ------------------------------------------------------------------ state machine
    @property
    def state(self):
        """The :class:`ArmState`."""
        return self._state

    def arm(self):
        """Arm (accept commands), if the output is at 0 V.

        Returns
        -------
        bool
            True if ARMED after the call; False if refused because the output is still
            ramping down to 0 V.
        """
        if self._state is ArmState.ARMED:
            return True
        if self._code != 0:
            return False
        self._state = ArmState.ARMED
        self._target_v = 0.0
        self._periods_since_command = 0
        self._watchdog_tripped = False
        return True

    def disarm(self):
        """Stop accepting commands and ramp to 0 V. No effect in ESTOP or FAULT (latched)."""
        if self._state is ArmState.ARMED:
            self._state = ArmState.DISARMED
            self._target_v = 0.0

    def emergency_stop(self):
        """Latch ESTOP from any state and ramp to 0 V at the slew rate."""
        self._state = ArmState.ESTOP
        self._target_v = 0.0
        self._counts['emergency_stops'] += 1

    def fault(self, reason):
        """Latch FAULT from any state and ramp to 0 V at the slew rate.

        Parameters
        ----------
        reason : str
            What went wrong, for diagnostics: :attr:`ActuatorStatus.fault_reason` while
            in FAULT, :attr:`ActuatorStatus.last_fault_reason` until the next fault.
        """
        self._state = ArmState.FAULT
        self._target_v = 0.0
        self._fault_reason = str(reason)
        self._counts['faults'] += 1

    # ---------------------------------------------------------------- control path
    def command(self, target_v):
        """Store the latest requested actuator voltage (call on message arrival).

        Parameters
        ----------
        target_v : float
            Requested voltage at the actuator [V]. Any finite value is accepted; the limits
            are applied in :meth:`tick`.

        Returns
        -------
        bool
            True if stored; False if rejected (not a finite number: counted in
            ``rejected_commands``, the target is unchanged) or ignored (not ARMED: counted
            in ``ignored_commands``).
        """
        try:
            value = float(target_v)
        except (TypeError, ValueError):
            value = math.nan
        if not math.isfinite(value):
            self._counts['rejected_commands'] += 1
            return False
        if self._state is not _ARMED:
            self._counts['ignored_commands'] += 1
            return False
        self._target_v = value
        self._periods_since_command = 0
        self._watchdog_tripped = False
        return True

    def tick(self):
        """Advance one control period and return the voltage to apply.

        Returns
        -------
        float
            Applied actuator voltage [V], on the DAC grid (see :attr:`dac_code`).
        """
        self._counts['ticks'] += 1
        if self._state is _ARMED and not self._watchdog_tripped:
            self._run_watchdog()
        code = self._code = self._next_code(self._target_v)
        return code * self._code_step_v

    def _run_watchdog(self):
        if self._periods_since_command >= self._limits.watchdog_periods:
            self._watchdog_tripped = True
            self._target_v = 0.0
            self._counts['watchdog_trips'] += 1
        else:
            self._periods_since_command += 1

    def _volts(self, code):
        return code * self._code_step_v

    def _next_code(self, goal_v):
        """DAC code for this tick: closest to the limited goal among admissible codes.

        min(max(x, lo), hi) is spelt out as conditionals: the same comparisons, so the
        same result, NaN and -0.0 included (max keeps its first argument unless the
        second is greater, min unless it is less), without two calls per clamp.
        """
        limit_v, max_step_v, step_v = self._limit_v, self._max_step_v, self._code_step_v
        previous_v = self._code * step_v
        counts = self._counts

        limited_v = -limit_v if -limit_v > goal_v else goal_v
        if limit_v < limited_v:
            limited_v = limit_v
        if limited_v != goal_v:
            counts['voltage_limited_samples'] += 1
        slew_lo_v, slew_hi_v = previous_v - max_step_v, previous_v + max_step_v
        wanted_v = slew_lo_v if slew_lo_v > limited_v else limited_v
        if slew_hi_v < wanted_v:
            wanted_v = slew_hi_v
        if wanted_v != limited_v:
            counts['slew_limited_samples'] += 1

        slew_lo, slew_hi = self._code_span(previous_v, max_step_v, self._code)
        limit_lo, limit_hi = self._limit_span
        lo = slew_lo if slew_lo > limit_lo else limit_lo
        hi = slew_hi if slew_hi < limit_hi else limit_hi
        if lo > hi:
            # Only after the user limit was lowered below the output: no code satisfies
            # both bounds yet, so move a full slew step towards the limit.
            lo = hi = slew_lo if slew_lo > limit_hi else slew_hi
        code = round(wanted_v / step_v)
        return lo if code < lo else hi if code > hi else code

    def _code_span(self, centre_v, radius_v, anchor):
        """Range [lo, hi] of DAC codes ``c`` around ``anchor`` with
        ``abs(c * code_step_v - centre_v) <= radius_v`` (which must hold at ``anchor``).

        The division gives the ends to within one code; the test itself (the very one a
        caller would apply: the slew bound around the previous output, or the limit
        around 0 V) settles them exactly.
        """
        step_v, lowest, highest = self._code_step_v, self._dac.min_code, self._dac.max_code
        lo = max(math.ceil((centre_v - radius_v) / step_v), lowest)
        lo = anchor if lo > anchor else lo
        hi = min(math.floor((centre_v + radius_v) / step_v), highest)
        hi = anchor if hi < anchor else hi
        while lo > lowest and abs((lo - 1) * step_v - centre_v) <= radius_v:
            lo -= 1
        while not abs(lo * step_v - centre_v) <= radius_v:
            lo += 1
        while hi < highest and abs((hi + 1) * step_v - centre_v) <= radius_v:
            hi += 1
        while not abs(hi * step_v - centre_v) <= radius_v:
            hi -= 1
        return lo, hi

    # ------------------------------------------------------------------- read-outs
    @property
    def dac_code(self):
        """DAC code applied at the last tick (int)."""
        return self._code

    @property
    def dac_output_v(self):
        """DAC output voltage at the last tick [V] (before the amplifier)."""
        return self._dac.from_code(self._code)

    @property
    def applied_v(self):
        """Actuator voltage applied at the last tick [V]: dac_code x LSB x gain."""
        return self._volts(self._code)

    @property
    def status(self):
        """An :class:`ActuatorStatus` snapshot."""
        return ActuatorStatus(
            state=self._state, watchdog_tripped=self._watchdog_tripped,
            applied_v=self.applied_v, dac_code=self._code, target_v=self._target_v,
            effective_limit_v=self._limits.effective_limit_v,
            fault_reason=self._fault_reason if self._state is ArmState.FAULT else '',
            last_fault_reason=self._fault_reason, **self._counts)
