"""Chosen stamped-scalar topics of a bag against time, one panel each, as a PNG."""
import os
import pathlib
import tempfile

from shearpiezo_ros.bag import PARAMETER_LOG, BagError, export, parameters
from shearpiezo_ros.bag.reader import SCALAR_TYPE


def plot(bag, names, output, overwrite=False):
    """Write the PNG ``output``; dashed red lines mark the samples at which recorded
    parameter changes took effect."""
    output = pathlib.Path(output)
    if output.suffix != '.png':
        raise BagError(f'{output}: the plot must be a .png file')
    if output.exists() and not overwrite:
        raise BagError(f'{output} exists already; not overwriting (--overwrite replaces it)')
    for name in names:
        bag.require(name, SCALAR_TYPE)
    table = export.columns(bag, names)
    t0 = export.first_sample_ns(bag, names)
    change_s = [(c.stamp_ns - t0) * 1e-9 for c in parameters.changes(bag) if not c.initial] \
        if PARAMETER_LOG in bag.topics else []
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt
    figure, axes = plt.subplots(len(names), 1, sharex=True, squeeze=False,
                                figsize=(8, 1.2 + 1.8 * len(names)))
    for ax, name in zip(axes[:, 0], names):
        ax.plot(table[name]['time_s'], table[name]['value'], lw=0.8)
        ax.set_ylabel(name, fontsize=8)
        ax.grid(alpha=0.3)
        for t in change_s:  # where a parameter change took effect
            ax.axvline(t, color='tab:red', lw=0.8, ls='--')
    axes[-1, 0].set_xlabel('time from the first sample [s]')
    figure.suptitle(bag.path.name, fontsize=9)
    figure.tight_layout()
    handle, tmp = tempfile.mkstemp(suffix='.png', dir=output.parent or '.')
    os.close(handle)
    try:
        figure.savefig(tmp, dpi=110)
        os.replace(tmp, output)
    except BaseException:
        os.unlink(tmp)
        raise
    finally:
        plt.close(figure)
