"""Experiments on the rig loop in real time: the deadline misses of every paced run inside
a :func:`tally` block, for the summary's ``real_time`` figures and its note.

An experiment runs several loop runs (tune: identification, then the verification chirps);
each paced run adds its samples and misses to every open tally, so the command that started
the experiment reports them all without threading the counts through each driver.
"""
import contextlib

from shearpiezo_ros.sample_sync import MAX_MISS_FRACTION

REAL_TIME = 'real time'  # Run.on_loop (and --real-time): the loop paced to its sample rate
_OPEN = []  # the tallies of the blocks running now, innermost last


class Tally:
    """Samples paced and deadlines missed so far."""

    def __init__(self, sample_rate_hz):
        self.sample_rate_hz = sample_rate_hz
        self.samples = self.deadline_misses = self.watchdog_trips = 0

    def figures(self):
        """The summary's ``real_time`` figures."""
        return {'samples': self.samples, 'deadline_misses': self.deadline_misses,
                'miss_fraction': self.deadline_misses / max(self.samples, 1),
                'watchdog_trips': self.watchdog_trips}

    def note(self):
        """One line; above MAX_MISS_FRACTION it says the runs were not real time."""
        fraction = self.deadline_misses / max(self.samples, 1)
        line = (f'real time at {self.sample_rate_hz:g} Hz: {self.deadline_misses} of '
                f'{self.samples} deadlines missed ({fraction:.3%})')
        if self.watchdog_trips:
            line += (f'; the DAQ\'s watchdog cut the output {self.watchdog_trips} times (a '
                     f'stall outlasted its hold): these are not the figures of the unbroken '
                     f'loop')
        if fraction > MAX_MISS_FRACTION:
            line = f'NOT REAL TIME: {line}, over {MAX_MISS_FRACTION:.0%}'
        return line


@contextlib.contextmanager
def tally(sample_rate_hz):
    """Count the paced loop runs of the block; yields its :class:`Tally`."""
    counts = Tally(sample_rate_hz)
    _OPEN.append(counts)
    try:
        yield counts
    finally:
        _OPEN.remove(counts)


def add(samples, deadline_misses, watchdog_trips):
    """A paced run's figures, into every open tally."""
    for counts in _OPEN:
        counts.samples += samples
        counts.deadline_misses += deadline_misses
        counts.watchdog_trips += watchdog_trips
