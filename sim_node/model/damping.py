"""Modal damping as an experiment setting: the reduced model at other damping ratios.

The reduced model is in modal form (see :mod:`sim_node.model.reduce`): with x = [eta; eta']
and N retained modes,

    A = [[0, I], [-diag(w_i^2), -diag(2 zeta_i w_i)]],

so the damping ratio of mode i is the single entry A[N+i, N+i] = -2 zeta_i w_i. Changing it
changes nothing else: B, C and the static residual D do not depend on damping (the static
gain of a mode is c_i b_i^T / w_i^2 at any zeta), so H0 and the static gains stay exact.
The simulator discretises A exactly (zero-order hold, :class:`sim_node.beam.ReducedBeam`), so
a model returned here is re-discretised exactly by building a new ReducedBeam from it.
"""
import dataclasses
import math
import numbers

import numpy as np

# Relative mismatch allowed between A and the stored frequencies / damping ratios (the
# stored values are w / 2 pi and zeta of the same floats, so a few ulps).
_MODAL_FORM_RTOL = 1e-9


def modal_damping_ratios(model):
    """Damping ratio of every mode as stored in ``model.A``, shape (N,).

    Raises
    ------
    ValueError
        If A is not in the modal form of the module docstring.
    """
    n = model.n_modes
    a = np.asarray(model.A)
    w2 = -np.diag(a[n:, :n])
    ok = (a.shape == (2 * n, 2 * n) and not np.any(a[:n, :n])
          and np.array_equal(a[:n, n:], np.eye(n))
          and np.array_equal(a[n:, :n], -np.diag(w2)) and np.all(w2 > 0)
          and np.array_equal(a[n:, n:], np.diag(np.diag(a[n:, n:]))))
    if not ok:
        raise ValueError('reduced model: A is not in modal form [[0, I], [-w^2, -2 zeta w]]; '
                         'its damping cannot be set per mode')
    w = np.sqrt(w2)
    if not np.allclose(w, 2 * np.pi * model.frequencies_hz, rtol=_MODAL_FORM_RTOL, atol=0):
        raise ValueError('reduced model: A does not match frequencies_hz')
    return -np.diag(a[n:, n:]) / (2 * w)


def _check_ratio(mode, zeta, n_modes):
    if isinstance(mode, bool) or not isinstance(mode, numbers.Integral) \
            or not 1 <= mode <= n_modes:
        raise ValueError(f'modal damping: mode {mode!r} is not one of the model\'s modes '
                         f'1..{n_modes}')
    if isinstance(zeta, bool) or not isinstance(zeta, numbers.Real) \
            or not math.isfinite(zeta) or zeta <= 0:
        raise ValueError(f'modal damping of mode {mode}: zeta must be a finite number > 0, '
                         f'got {zeta!r}')
    return int(mode), float(zeta)


def with_modal_damping(model, ratios):
    """A copy of ``model`` with the damping ratios of some modes replaced.

    Parameters
    ----------
    model : sim_node.model.model_file.ReducedModel
        Reduced model in modal form.
    ratios : mapping of int to float
        1-based mode number -> damping ratio zeta (dimensionless, > 0), e.g. ``{1: 0.01}``.
        Modes not named keep their damping.

    Returns
    -------
    ReducedModel
        Same B, C, D, static gains, H0 and frequencies; A and ``damping_ratios`` changed
        for the named modes only. A mode set to the ratio it already has keeps its A entry
        bit for bit, so ``with_modal_damping(m, {1: m.damping_ratios[0]})`` equals ``m``.

    Raises
    ------
    ValueError
        If a mode number is not in 1..N, a ratio is not a finite number > 0, or A is not
        in modal form; the message names the mode and the value.
    """
    modal_damping_ratios(model)  # refuses a model that is not in modal form
    checked = dict(_check_ratio(mode, zeta, model.n_modes) for mode, zeta in ratios.items())
    a = np.array(model.A, dtype=float)
    zetas = np.array(model.damping_ratios, dtype=float)
    n = model.n_modes
    for mode, zeta in checked.items():
        i = mode - 1
        if zeta == zetas[i]:
            continue
        a[n + i, n + i] = -2.0 * zeta * math.sqrt(-a[n + i, i])
        zetas[i] = zeta
    source = model.damping_source
    changed = {m: z for m, z in checked.items() if z != model.damping_ratios[m - 1]}
    if changed:
        source += '; set: ' + ', '.join(f'zeta_{m} = {z:g}' for m, z in sorted(changed.items()))
    return dataclasses.replace(model, A=a, damping_ratios=zetas, damping_source=source)


def overrides(zeta1=0.0, ratios=()):
    """The damping mapping of sim_node's parameters (0 means: keep the model's value).

    Parameters
    ----------
    zeta1 : float
        Damping ratio of mode 1, or 0 for the model's.
    ratios : sequence of float
        Damping ratios of modes 1, 2, ... in order; 0 entries keep the model's; ``zeta1``,
        when nonzero, wins over ``ratios[0]``.

    Returns
    -------
    dict of int to float
        For :func:`with_modal_damping`.
    """
    out = {i + 1: z for i, z in enumerate(ratios) if z != 0}
    if zeta1 != 0:
        out[1] = zeta1
    return out
