"""Effective electromechanical coupling K_i^2 = (w_oc^2 - w_sc^2) / w_oc^2 of a patch.

Opening the patch's circuit (Q = 0, so V = -theta^T q / C_p) adds the rank-one stiffness
theta theta^T / C_p. In short-circuit modal coordinates (Phi^T M Phi = I, Phi^T K Phi =
diag(lam)) the open-circuit eigenvalue lam_i + delta_i solves the secular equation

    g(delta) = th_i^2/delta - sum_{j != i} th_j^2 / (lam_j - lam_i - delta) - C_p = 0,

th = Phi^T theta, which is monotonic on (0, lam_{i+1} - lam_i). Solving it for delta_i
directly gives K_i^2 = delta_i / (lam_i + delta_i) to full relative precision even when
K_i^2 ~ 1e-5, where subtracting two separately computed eigenvalues loses most digits.
To first order delta_i = th_i^2 / C_p (the classical modal formula). With all FE modes in the
sum the result is exact for the discretised model.
"""
import concurrent.futures
import contextlib
import multiprocessing
import os
import sys

import numpy as np
import scipy.optimize

from . import analysis, fe

_BLAS_THREAD_VARS = ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS')


def _secular_delta(lam, th2, cap, i):
    """Open-circuit eigenvalue shift of mode i (rad^2/s^2)."""
    if th2[i] == 0:
        return 0.0
    others = np.arange(len(lam)) != i
    dl, t2 = lam[others] - lam[i], th2[others]

    def g(delta):
        return th2[i] / delta - np.sum(t2 / (dl - delta)) - cap

    upper = dl[dl > 0].min() if np.any(dl > 0) else np.inf
    guess = th2[i] / cap
    hi = upper * (1 - 1e-12) if np.isfinite(upper) else 2 * guess
    while not np.isfinite(upper) and g(hi) > 0:
        hi *= 2
    lo = min(guess, hi) * 1e-9
    return scipy.optimize.brentq(g, lo, hi, xtol=guess * 1e-14, rtol=4 * np.finfo(float).eps)


def k2(model, patch='actuator', n_modes=3, md=None):
    """K_i^2 of modes 1..n_modes for ``patch`` open-circuited, all other patches shorted.

    Parameters
    ----------
    model : fe.FEModel
    patch : str
    n_modes : int
    md : analysis.Modes, optional
        Precomputed short-circuit modes.

    Returns
    -------
    ndarray, shape (n_modes,)
    """
    md = analysis.modes(model) if md is None else md
    p = model.patches[patch]
    lam = md.omega_rad_s ** 2
    analysis.check_n_modes(n_modes, len(lam))
    th2 = (md.shapes.T @ p.theta) ** 2
    delta = np.array([_secular_delta(lam, th2, p.capacitance_f, i) for i in range(n_modes)])
    return delta / (lam[:n_modes] + delta)


def k2_direct(model, patch='actuator', n_modes=3):
    """K_i^2 from separately computed open- and short-circuit eigenvalues (reference only:
    accurate only when K_i^2 is well above the eigenvalue round-off)."""
    p = model.patches[patch]
    sc = analysis.lowest_eigenvalues(model.K, model.M, n_modes)[0]
    k_oc = model.K + np.outer(p.theta, p.theta) / p.capacitance_f
    oc = analysis.lowest_eigenvalues(k_oc, model.M, n_modes)[0]
    return (oc - sc) / oc


def _k2_at(args):
    cfg, x, n_modes = args
    return k2(fe.build(cfg, patches=('actuator',), actuator_centre_m=x), 'actuator', n_modes)


def default_positions(cfg, n=40):
    """n actuator centres (m) from the last spacer (or the clamp) to the tip, patch inside."""
    half = cfg.piezo.length_m / 2
    start = max([c + cfg.spacers.length_m / 2 for c in cfg.spacers.centres_m], default=0.0)
    return np.linspace(start + half, cfg.length_m - half, n)


def sweep(cfg, positions_m=None, n_modes=3, workers=2, progress=None):
    """K_i^2 against the actuator centre position, the actuator alone in the foam core.

    Parameters
    ----------
    cfg : config.BeamConfig
    positions_m : array_like, shape (p,), optional
        Actuator centres (m); :func:`default_positions` by default.
    n_modes : int
    workers : int
        Processes (1: run in this process).
    progress : bool, optional
        Progress bar on stderr; by default only when stderr is a TTY.

    Returns
    -------
    dict
        'positions_m' (p,), 'k2' {mode number: (p,)}, 'x_max_m' {mode number: x of max K^2}.
    """
    xs = default_positions(cfg) if positions_m is None else np.asarray(positions_m, float)
    if xs.ndim != 1 or len(xs) < 1:
        raise ValueError(f'positions_m must be a non-empty list of positions, got {xs.shape}')
    if workers < 1:
        raise ValueError(f'workers must be >= 1, got {workers}')
    show = sys.stderr.isatty() if progress is None else progress
    jobs = [(cfg, float(x), n_modes) for x in xs]
    if workers > 1:
        with _pool(workers) as pool:
            rows = _collect(pool.map(_k2_at, jobs, chunksize=4), len(jobs), show)
    else:
        rows = _collect(map(_k2_at, jobs), len(jobs), show)
    table = np.array(rows)
    return {'positions_m': xs,
            'k2': {i + 1: table[:, i] for i in range(n_modes)},
            'x_max_m': {i + 1: float(xs[np.argmax(table[:, i])]) for i in range(n_modes)}}


@contextlib.contextmanager
def _pool(workers):
    """Spawned workers with single-threaded BLAS: multi-threaded BLAS in each of several
    processes on few cores oversubscribes them and runs many times slower. The variables are
    set while the workers start (they read them at import) and restored afterwards."""
    saved = {k: os.environ.get(k) for k in _BLAS_THREAD_VARS}
    os.environ.update(dict.fromkeys(_BLAS_THREAD_VARS, '1'))
    try:
        with concurrent.futures.ProcessPoolExecutor(
                min(workers, os.cpu_count() or 1),
                mp_context=multiprocessing.get_context('spawn')) as pool:
            yield pool
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _collect(results, total, show):
    rows = []
    for row in results:
        rows.append(row)
        if show:
            done = len(rows) * 30 // total
            sys.stderr.write(f"\remcc [{'#' * done}{'.' * (30 - done)}] {len(rows)}/{total}")
    if show:
        sys.stderr.write('\n')
    return rows
