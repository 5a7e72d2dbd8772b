"""Where the driver, acquisition and laser nodes meet the rig: the hardware backends.

``simulation`` (the only backend shipped) exchanges topics with ``sim_node``. A backend for
the real rig implements :class:`DaqBackend` (DAC out, charge in) or :class:`LaserBackend` and
is named by the nodes' read-only ``backend`` parameter; its driver library is imported when
it is selected, and a missing library is an error that says what to install.
"""
import importlib


class DaqBackend:
    """The DAQ side of the rig (cRIO-9039 with NI 9201 in, NI 9264 out).

    A backend calls ``on_sample(stamp_ns, sensor_charge_c)`` once per control period from
    its own sample clock, and the driver calls ``write_voltage(stamp_ns, volts_at_actuator)``
    with the safe applied voltage for that sample (already limited, slewed and on the DAC
    grid; a backend divides by the amplifier gain and writes the code).

    A real backend must enable the DAQ's own output watchdog when it opens the device, set
    to drive the output to 0 V: a DAQ holds the last code written, so without it a driver
    that dies (SIGKILL, a crash, a hung interpreter) leaves the last voltage, up to 200 V,
    on the piezo for as long as the DAQ is powered, and nothing in software can help.
    With NI-DAQmx that is a watchdog timer task (DAQmxCreateWatchdogTimerTask,
    DAQmxCfgWatchdogAOExpirStates with 0 V for the actuator channel, DAQmxSetWatchdogTimeout,
    reset by each write); with the cRIO's FPGA (``nifpga``) a timer in the FPGA that writes
    code 0. Set the timeout a few sample periods above the worst write interval, and keep
    the expired state until the driver writes 0 V again, so the output never steps back
    up. ``sim_node`` models exactly this (``daq_watchdog_periods``). The driver's own
    guards (command watchdog, ``scan_timeout_s``, e-stop) act only while its process runs;
    this one does not need it to.
    """

    def write_voltage(self, stamp_ns, volts):
        raise NotImplementedError

    def close(self):
        """Leave the output at 0 V and release the device."""


class LaserBackend:
    """The tip laser: calls ``on_sample(stamp_ns, displacement_m, in_range)`` per reading."""

    def close(self):
        """Release the device."""


# backend name -> the Python module its driver needs and where that comes from
HARDWARE_LIBRARIES = {
    'nidaqmx': ('nidaqmx', 'the NI-DAQmx driver and `pip install nidaqmx`'),
    'nifpga': ('nifpga', 'NI-RIO on the cRIO and `pip install nifpga`'),
    'optoncdt': ('MEDAQLib', "Micro-Epsilon's MEDAQLib and its Python binding"),
}


def check_backend(name):
    """Raise RuntimeError with what to install unless backend ``name`` can be used here."""
    if name == 'simulation':
        return
    if name not in HARDWARE_LIBRARIES:
        known = ', '.join(['simulation', *HARDWARE_LIBRARIES])
        raise RuntimeError(f"backend '{name}' is unknown; known backends: {known}")
    module, source = HARDWARE_LIBRARIES[name]
    try:
        importlib.import_module(module)
    except ImportError as error:
        raise RuntimeError(f"backend '{name}' needs the Python module '{module}' "
                           f'({source}), which is not importable here: {error}') from None
    raise RuntimeError(f"backend '{name}': its driver library is present, but this release "
                       'ships only the simulation backend; implement DaqBackend for it')


class LoopBackend:
    """The rig as the rig loop (:mod:`shearpiezo_ros.rig.loop`) sees it: one :meth:`read`
    and one :meth:`write` per period, in that order.

    ``read()`` returns the sensors at the period's sample: an object with ``k`` (the sample
    index, counting from 0 by one per period), ``sensor_charge_c`` [C],
    ``tip_displacement_m`` [m, what the laser sees] and ``base_acceleration_m_per_s2``
    (NaN where the rig does not measure it). ``write(volts)`` holds ``volts`` at the
    actuator [V, already limited and slewed] until the next write. ``close()`` leaves 0 V
    and releases the device. ``fault`` is '' or why the backend cannot go on (the loop
    latches the driver's fault, which ramps to 0 V, and refuses ``arm`` while it lasts).
    ``watchdog_expired`` says, at the moment it is read, that the DAQ's own output watchdog
    holds 0 V: no write came for longer than its hold (its periods of the DAQ's clock,
    counted from the last write, whether or not a read came since), and none of exactly
    0 V since; the loop latches the driver's fault on it too. ``output_v`` is the voltage
    the output holds now [V]: the last write, 0 V while expired, after ``close()`` and
    before the first write.
    ``settle()`` follows each write in the loop's periods (see its docstring).
    The conformance suite (test/shearpiezo_ros/rig/
    test_backend_conformance.py) checks every backend against this.
    """

    fault = ''
    watchdog_expired = False

    def prepare(self, samples):
        """Before a real-time run of ``samples`` periods: compute now what a period would
        otherwise compute now and then (a simulated disturbance); nothing by default."""

    def read(self):
        raise NotImplementedError

    def write(self, volts):
        raise NotImplementedError

    def settle(self):
        """After a period's write, once the loop has timed it: work of the period that is
        not on the way to the write (a simulation moves its beam here); nothing by
        default. Every other call must see its effect, whether or not it came."""

    def close(self):
        raise NotImplementedError
