"""One actuator update per sample, whatever order scan ticks and commands arrive in.

The driver answers sample k (stamped t_k) by ticking its safety core exactly once:
* when the controller's command stamped t_k arrives: apply it, tick, answer t_k (its scan
  tick may still be on its way: the command proves the sample exists);
* when the scan tick of t_{k+1} arrives and t_k was not answered (the controller is late or
  dead): tick without a command, answer t_k late; the safety core's watchdog counts these.
Stamps answered only ever increase, so each sample is ticked at most once and the slew
limit per tick is a slew limit per sample period. A command for an answered sample is late
and dropped.
"""


class SampleTicker:
    """Decide when to tick. Stamps are integer nanoseconds; ``tick(stamp, command_or_None)``."""

    def __init__(self, tick):
        self._tick = tick
        self._pending = None  # the ticked-in sample not answered yet
        self._answered = -1

    @property
    def last_answered(self):
        """Stamp of the last sample answered (-1 before the first)."""
        return self._answered

    def on_clock(self, stamp):
        if stamp <= self._answered or (self._pending is not None and stamp <= self._pending):
            return  # answered, already waited for, or older than the one waited for
        if self._pending is not None:
            self._answer(self._pending, None)  # the next tick came and its command did not
        self._pending = stamp

    def on_command(self, stamp, value):
        if stamp <= self._answered:
            return  # its sample was answered already
        if self._pending is not None and self._pending < stamp:
            self._answer(self._pending, None)  # that sample's command never came
        self._answer(stamp, value)

    def _answer(self, stamp, value):
        self._answered = stamp
        if self._pending is not None and self._pending <= stamp:
            self._pending = None
        self._tick(stamp, value)
