"""Chosen topics of a bag as columns: time from the first sample [s] and the values.

Stamped scalars (Vector3Stamped) give ``time_s``, ``value`` (vector.x) and ``flag``
(vector.y) per topic, timed by their stamps; Clock topics give ``time_s``.
"""
import csv
import os
import pathlib
import tempfile

import numpy as np

from shearpiezo_ros.bag import SAMPLE_CLOCK, BagError
from shearpiezo_ros.bag.reader import CLOCK_TYPE, SCALAR_TYPE

EXPORTABLE = (SCALAR_TYPE, CLOCK_TYPE)


def columns(bag, names):
    """{topic: {'time_s': ..., 'value': ..., 'flag': ...}} for ``names`` (float64 arrays)."""
    for name in names:
        info = bag.require(name)
        if info.msgtype not in EXPORTABLE:
            raise BagError(f'{bag.path}: topic {name} is {info.msgtype}; export takes '
                           f'{" or ".join(EXPORTABLE)} topics')
    stamps = {name: _stamps(bag, name) for name in names}
    t0 = _first_sample_ns(bag, stamps)
    out = {}
    for name in names:
        out[name] = {'time_s': (stamps[name][0] - t0) * 1e-9}
        if bag.topics[name].msgtype == SCALAR_TYPE:
            out[name].update(value=stamps[name][1], flag=stamps[name][2])
    return out


def _stamps(bag, name):
    if bag.topics[name].msgtype == SCALAR_TYPE:
        s = bag.scalars(name)
        return s.stamp_ns, s.value, s.flag
    return (np.array([m.clock.sec * 1_000_000_000 + m.clock.nanosec
                      for _, m in bag.messages(name)], dtype=np.int64),)


def first_sample_ns(bag, names):
    """The stamp [ns] that :func:`columns` counts time from, for topics ``names``."""
    return _first_sample_ns(bag, {name: _stamps(bag, name) for name in names})


def _first_sample_ns(bag, stamps):
    """The first sample's stamp: the scan clock's first tick, else the earliest stamp."""
    if SAMPLE_CLOCK in bag.topics and bag.topics[SAMPLE_CLOCK].msgtype == CLOCK_TYPE:
        first = _stamps(bag, SAMPLE_CLOCK)[0]
        if len(first):
            return int(first.min())
    firsts = [int(s[0].min()) for s in stamps.values() if len(s[0])]
    if not firsts:
        raise BagError(f'{bag.path}: the chosen topics have no messages')
    return min(firsts)


def write(table, output, overwrite=False):
    """Write ``table`` (from :func:`columns`) to ``output``: .npz (one array per topic and
    column, named '<topic>:<column>') or .csv (long format: topic, time_s, value, flag).
    The file appears whole or not at all; an existing one is kept unless ``overwrite``."""
    output = pathlib.Path(output)
    if output.suffix not in ('.csv', '.npz'):
        raise BagError(f'{output}: the output must end in .csv or .npz')
    if output.exists() and not overwrite:
        raise BagError(f'{output} exists already; not overwriting (--overwrite replaces it)')
    handle, tmp = tempfile.mkstemp(suffix=output.suffix, dir=output.parent or '.')
    try:
        with os.fdopen(handle, 'w' if output.suffix == '.csv' else 'wb') as f:
            if output.suffix == '.npz':
                np.savez(f, **{f'{t}:{c}': a for t, cols in table.items()
                               for c, a in cols.items()})
            else:
                _write_csv(f, table)
        os.replace(tmp, output)
    except BaseException:
        os.unlink(tmp)
        raise


def _write_csv(f, table):
    writer = csv.writer(f)
    writer.writerow(['topic', 'time_s', 'value', 'flag'])
    for topic, cols in table.items():
        value, flag = cols.get('value'), cols.get('flag')
        for i, t in enumerate(cols['time_s']):
            writer.writerow([topic, repr(float(t)),
                             '' if value is None else repr(float(value[i])),
                             '' if flag is None else repr(float(flag[i]))])
