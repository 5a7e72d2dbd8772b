"""One actuator update per sample, whatever order clock and commands arrive in.

The driver answers sample k (stamped t_k) by ticking its safety core exactly once:
* when the controller's command stamped t_k arrives: apply it, tick, answer t_k;
* when the clock reaches t_{k+1} and t_k was not answered (the controller is late or dead):
  tick without a command, answer t_k late; the safety core's watchdog counts these ticks.
A command that arrives before its sample's clock is kept until that clock arrives. Each
sample is answered once, so the slew limit per tick is a slew limit per sample period.
"""


class SampleTicker:
    """Decide when to tick. Stamps are integer nanoseconds; ``tick(stamp, command_or_None)``."""

    EARLY_LIMIT = 64  # commands held for samples whose clock has not arrived yet

    def __init__(self, tick):
        self._tick = tick
        self._pending = None  # the clocked sample not answered yet
        self._answered = -1
        self._early = {}

    @property
    def last_answered(self):
        """Stamp of the last sample answered (-1 before the first)."""
        return self._answered

    def on_clock(self, stamp):
        if stamp <= self._answered or stamp == self._pending:
            return
        if self._pending is not None:
            self._answer(self._pending, None)
        self._pending = stamp
        if stamp in self._early:
            self._answer(stamp, self._early.pop(stamp))

    def on_command(self, stamp, value):
        if stamp == self._pending:
            self._answer(stamp, value)
        elif stamp > max(self._answered, self._pending or -1):
            if len(self._early) >= self.EARLY_LIMIT:
                self._early.pop(min(self._early))
            self._early[stamp] = value
        # else: a late command for an answered sample; its time has passed

    def _answer(self, stamp, value):
        self._pending = None if stamp == self._pending else self._pending
        self._answered = stamp
        self._early = {s: v for s, v in self._early.items() if s > stamp}
        self._tick(stamp, value)
