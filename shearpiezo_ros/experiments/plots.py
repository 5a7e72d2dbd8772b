"""PNG plots of the experiments (headless Agg; matplotlib imported only when plotting).

Each function takes plain arrays or figure dicts and an output directory, writes one PNG
and returns its path. The figure helpers are the model package's (one place for Agg).
"""
import numpy as np

from shearpiezo_ros.experiments import closed_loop
from sim_node.model.plots import _figure, _save


def frf_overlay(estimates, models, out_dir, name='identify_frf.png'):
    """Identified FRFs over the model's: magnitude, phase and coherence.

    Parameters
    ----------
    estimates : dict of str to FrfEstimate
        e.g. {'H12 (m/V)': ..., 'H22 (V/V)': ...}.
    models : dict of str to (frequencies_hz, complex response)
        The model's response under the same names (missing names are skipped).
    """
    plt = _figure()
    fig, axes = plt.subplots(3, len(estimates), figsize=(5 * len(estimates), 9), sharex=True,
                             squeeze=False)
    for col, (label, est) in enumerate(estimates.items()):
        keep = est.frequencies_hz > 0
        f, h = est.frequencies_hz[keep], est.response[keep]
        axes[0, col].loglog(f, np.abs(h), label='identified (H1)')
        axes[1, col].semilogx(f, np.degrees(np.angle(h)), label='identified (H1)')
        axes[2, col].semilogx(f, est.coherence[keep])
        if label in models:
            fm, hm = models[label]
            axes[0, col].loglog(fm, np.abs(hm), '--', label='model')
            axes[1, col].semilogx(fm, np.degrees(np.angle(hm)), '--', label='model')
        axes[0, col].set(title=label, ylabel='magnitude')
        axes[1, col].set(ylabel='phase (deg)')
        axes[2, col].set(ylabel='coherence', xlabel='frequency (Hz)', ylim=(0, 1.05))
        axes[0, col].legend()
    return _save(plt, fig, out_dir, name)


def closed_loop_gains(plant, settings, f1_hz, out_dir, name='gains.png'):
    """|z2/z1''| and |V_s/V_a| open and closed for each PPF setting (dict label -> params)."""
    plt = _figure()
    fig, axes = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    f = plant.frequencies_hz
    keep = (f >= 1.0) & (f <= 10 * f1_hz)
    axes[0].loglog(f[keep], np.abs(plant.h11[keep]), 'k', label='open loop')
    axes[1].loglog(f[keep], np.abs(plant.h22[keep]), 'k', label='open loop')
    for label, params in settings.items():
        axes[0].loglog(f[keep], np.abs(closed_loop.tip_response(params, plant)[keep]),
                       label=label)
        axes[1].loglog(f[keep], np.abs(closed_loop.sensor_response(params, plant)[keep]),
                       label=label)
    for ax in axes:
        ax.axvline(closed_loop.LOW_FREQUENCY_HZ, color='grey', ls=':')
        ax.legend(fontsize='small')
    axes[0].set(ylabel="|z2/z1''| (m per m/s^2)", title='Closed loop under PPF')
    axes[1].set(ylabel='|V_s/V_a| (V/V)', xlabel='frequency (Hz)')
    return _save(plt, fig, out_dir, name)


def nyquist(plant, settings, out_dir, name='nyquist.png'):
    """Nyquist plot of the positive-feedback loop H22 K, critical point +1."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(6, 6))
    for label, params in settings.items():
        loop = closed_loop.loop_gain(params, plant)
        ax.plot(loop.real, loop.imag, label=label)
        ax.plot(loop.real, -loop.imag, ':', color=ax.lines[-1].get_color())
    ax.plot([1.0], [0.0], 'rx', markersize=10, label='critical point +1')
    ax.set(xlabel='Re H22 K', ylabel='Im H22 K', title='Loop gain (positive feedback)')
    ax.axis('equal')
    ax.legend(fontsize='small')
    return _save(plt, fig, out_dir, name)


def time_response(runs, out_dir, name='time_response.png', limit_v=None):
    """Tip displacement and actuator voltage of one or more runs (dict label -> run dict
    with 'time_s', 'tip_m', 'applied_v' and optionally 'command_v')."""
    plt = _figure()
    fig, axes = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    for label, run in runs.items():
        axes[0].plot(run['time_s'], np.asarray(run['tip_m']) * 1e6, label=label, lw=0.7)
        axes[1].plot(run['time_s'], run['applied_v'], label=f'{label}: applied', lw=0.7)
        if 'command_v' in run:
            axes[1].plot(run['time_s'], run['command_v'], ':', label=f'{label}: command',
                         lw=0.7)
    if limit_v is not None:
        for sign in (1, -1):
            axes[1].axhline(sign * limit_v, color='r', ls='--', lw=0.8)
    axes[0].set(ylabel='tip z2 (um)')
    axes[1].set(ylabel='voltage (V)', xlabel='time (s)')
    for ax in axes:  # a fixed corner: matplotlib's 'best' over 10^5 points warns when slow
        ax.legend(fontsize='small', loc='upper right')
    return _save(plt, fig, out_dir, name)


def gains_table(rows, out_dir, name='gains_table.png'):
    """Peak reduction and the 15 Hz change against g (rows: dicts with 'gain' and either
    the figures, or 'predicted' and 'measured' dicts of them)."""
    plt = _figure()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    g = [r['gain'] for r in rows]
    for source in ('predicted', 'measured', None):
        got = [r.get(source, {}) if source else r for r in rows]
        if not all('peak_reduction_db' in x for x in got):
            continue
        label = source or 'predicted'
        axes[0].plot(g, [x['peak_reduction_db'] for x in got], 'o-', label=label)
        axes[1].plot(g, [x['lf_gain_change_db_15hz'] for x in got], 'o-', label=label)
        if source is None:
            break
    axes[0].set(xlabel='g', ylabel='peak reduction (dB)')
    axes[1].set(xlabel='g', ylabel='change at 15 Hz (dB)')
    for ax in axes:
        ax.legend()
    return _save(plt, fig, out_dir, name)
