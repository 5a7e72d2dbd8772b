"""PNG plots of the analyses (headless). matplotlib is imported only when a plot is made.

Each PNG is written atomically (temporary file, then rename), so a failed plot never leaves a
partial file or destroys the previous one.
"""
import pathlib

import numpy as np

from . import atomic


def _figure():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def _save(plt, fig, out_dir, name):
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / name
    fig.tight_layout()
    try:
        atomic.write_atomic(path, lambda fh: fig.savefig(fh, format='png', dpi=120))
    finally:
        plt.close(fig)
    return path


def mode_shapes(rep, out_dir):
    """Deflection of the mass-normalised modes, each scaled to max |W| = 1 (modes.png)."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.asarray(rep['x_m']) * 1e3
    for f, w in zip(rep['frequencies_hz'], np.asarray(rep['deflection_m_per_sqrt_kg'])):
        ax.plot(x, w / np.abs(w).max(), label=f'{f:.1f} Hz')
    ax.set(xlabel='x (mm)', ylabel='W / max|W|', title='Mode shapes (short circuit)')
    ax.legend()
    return _save(plt, fig, out_dir, 'modes.png')


def shear_strain(rep, out_dir):
    """Core modal shear strain normalised to the reference mode (shear_strain.png)."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.asarray(rep['x_m']) * 1e3
    for i, s in enumerate(np.asarray(rep['normalised_to_reference'])):
        ax.plot(x, s, label=f'mode {i + 1}')
    ax.set(xlabel='x (mm)', ylabel=f"S_i / max|S_{rep['reference_mode']}|",
           title='Core modal shear strain (piezos replaced by foam)')
    ax.legend()
    return _save(plt, fig, out_dir, 'shear_strain.png')


def emcc(rep, out_dir):
    """K_i^2 against the actuator centre (emcc.png)."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(7, 4))
    x = np.asarray(rep['positions_m']) * 1e3
    for mode, k2 in rep['k2'].items():
        ax.semilogy(x, k2, label=f'K_{mode}^2')
    ax.axvline(rep['actuator_centre_m'] * 1e3, color='k', ls=':', label='configured p')
    ax.set(xlabel='actuator centre (mm)', ylabel='K^2', title='Effective coupling')
    ax.legend()
    return _save(plt, fig, out_dir, 'emcc.png')


def bode(rep, out_dir):
    """Magnitude and phase of H11, H12, H21, H22, full against reduced (bode.png)."""
    plt = _figure()
    fig, axes = plt.subplots(4, 2, figsize=(10, 11), sharex=True)
    f = np.asarray(rep['frequencies_hz'])
    for row, key in enumerate(('H11', 'H12', 'H21', 'H22')):
        for name, style in (('full', '-'), ('reduced', '--')):
            h = np.asarray(rep[key][name]['re']) + 1j * np.asarray(rep[key][name]['im'])
            axes[row, 0].loglog(f, np.abs(h), style, label=name)
            axes[row, 1].semilogx(f, np.degrees(np.unwrap(np.angle(h))), style, label=name)
        axes[row, 0].set_ylabel(f'|{key}|')
        axes[row, 1].set_ylabel(f'arg {key} (deg)')
    axes[0, 0].legend()
    for ax in axes[-1]:
        ax.set_xlabel('frequency (Hz)')
    return _save(plt, fig, out_dir, 'bode.png')
