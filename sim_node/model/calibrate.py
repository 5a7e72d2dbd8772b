"""Fit chosen, bounded config parameters to measured modal frequencies.

Parameters are addressed by dotted YAML keys (``core.foam.shear_modulus_pa``). The fit runs
``scipy.optimize.least_squares`` on log(parameter) within the bounds, minimising relative
frequency errors f_i/f_i,target - 1. When there are more parameters than targets, a weak
pull towards the starting values (weight 1e-3 on log(p/p0)) makes the solution unique.
"""
import copy
import datetime
import pathlib

import numpy as np
import scipy.optimize
import yaml

from . import analysis, atomic, config, fe

REGULARISATION = 1e-3


def get_dotted(data, key):
    """Value at a dotted key of nested dicts; ValueError naming the key if absent."""
    node = data
    for part in key.split('.'):
        if not isinstance(node, dict) or part not in node:
            raise ValueError(f'unknown config key {key!r}')
        node = node[part]
    return node


def set_dotted(data, key, value):
    """Set an existing dotted key of nested dicts in place."""
    get_dotted(data, key)
    *head, last = key.split('.')
    node = data
    for part in head:
        node = node[part]
    node[last] = value


def _start_value(data, key, lo, hi, name):
    """The value of a fitted key, checked to be a real number within its bounds."""
    section, _, leaf = key.rpartition('.')
    value = get_dotted(data, key)
    if leaf not in config.KEYS.get(section, ()) or key in config.KEYS \
            or isinstance(value, (bool, int, list, dict)):
        raise ValueError(f'{name}: {key} is not a real-valued parameter to fit')
    v = float(value)   # a number or numeric string: from_dict has accepted it
    if not 0 < lo <= v <= hi < np.inf:
        raise ValueError(f'{name}: {key} = {v:g} must lie within bounds 0 < {lo:g} <= '
                         f'value <= {hi:g} < inf')
    return v


def misses(result, tolerance):
    """One line describing the targets the fit misses by more than ``tolerance`` (relative),
    or '' when it meets them all."""
    bad = [m for m, r in result['relative_residuals'].items() if not abs(r) <= tolerance]
    text = '; '.join(f"mode {m} model {result['model_hz'][m]:.6g} Hz vs target "
                     f"{result['targets_hz'][m]:.6g} Hz (relative residual "
                     f"{result['relative_residuals'][m]:.3g})" for m in bad)
    if not result['success']:
        text = '; '.join(filter(None, [text, f"the fit did not converge: {result['message']}"]))
    return text


def frequencies_hz(cfg, n_modes):
    """First n short-circuit natural frequencies (Hz) of a config, shape (n_modes,)."""
    model = fe.build(cfg)
    return analysis.modes(model, n_modes).frequencies_hz


def calibrate(data, fit, targets_hz, name='config'):
    """Fit parameters of a parsed config mapping to target frequencies.

    Parameters
    ----------
    data : dict
        Parsed YAML (not modified).
    fit : list of (str, float, float)
        (dotted key, lower bound, upper bound), bounds > 0.
    targets_hz : dict of int to float
        Target natural frequency (Hz) per 1-based mode number.
    name : str
        Used in error messages.

    Returns
    -------
    fitted : dict
        Copy of ``data`` with the fitted values.
    result : dict
        'parameters' {key: {'initial', 'fitted', 'lower', 'upper'}}, 'targets_hz',
        'model_hz', 'relative_residuals', 'rms_relative_residual', 'success', 'message'.
    """
    if not fit or not targets_hz:
        raise ValueError('calibrate needs at least one parameter and one target')
    n_available = fe.build(config.from_dict(data, name)).n_dofs   # names a bad field first
    for mode, hz in targets_hz.items():
        if not 1 <= mode <= n_available:
            raise ValueError(f'target mode {mode} must be in 1..{n_available} (the modes of '
                             'the model)')
        if not 0 < hz < np.inf:
            raise ValueError(f'target for mode {mode} must be a frequency > 0 Hz, got {hz:g}')
    p0 = [_start_value(data, key, lo, hi, name) for key, lo, hi in fit]
    modes = sorted(targets_hz)
    target = np.array([targets_hz[m] for m in modes])
    logp0 = np.log(p0)

    def with_params(logp):
        out = copy.deepcopy(data)
        for (key, _, _), v in zip(fit, np.exp(logp)):
            set_dotted(out, key, float(v))
        return out

    def residuals(logp):
        f = frequencies_hz(config.from_dict(with_params(logp), name), max(modes))
        r = f[np.array(modes) - 1] / target - 1
        if len(fit) > len(modes):
            r = np.concatenate([r, REGULARISATION * (logp - logp0)])
        return r

    bounds = (np.log([f[1] for f in fit]), np.log([f[2] for f in fit]))
    sol = scipy.optimize.least_squares(residuals, logp0, bounds=bounds, xtol=1e-10, ftol=1e-12)
    fitted = with_params(sol.x)
    model_hz = frequencies_hz(config.from_dict(fitted, name), max(modes))[np.array(modes) - 1]
    rel = model_hz / target - 1
    result = {
        'parameters': {key: {'initial': p, 'fitted': float(v), 'lower': lo, 'upper': hi}
                       for (key, lo, hi), p, v in zip(fit, p0, np.exp(sol.x))},
        'targets_hz': {int(m): float(t) for m, t in zip(modes, target)},
        'model_hz': {int(m): float(f) for m, f in zip(modes, model_hz)},
        'relative_residuals': {int(m): float(r) for m, r in zip(modes, rel)},
        'rms_relative_residual': float(np.sqrt(np.mean(rel**2))),
        'success': bool(sol.success), 'message': str(sol.message)}
    return fitted, result


def write_calibrated(path, fitted, result, source_name, source_sha256, adopted, header=''):
    """Write the calibrated config atomically, with a ``calibration`` record.

    Parameters
    ----------
    path : path-like
    fitted : dict
        The calibrated config mapping.
    result : dict
        From :func:`calibrate`.
    source_name, source_sha256 : str
        The config the calibration started from.
    adopted : dict
        Values set (not fitted) before the fit, {dotted key: value}, recorded as such.
    header : str
        Comment lines placed at the top of the file.
    """
    doc = copy.deepcopy(fitted)
    doc['calibration'] = {
        'source_config': source_name, 'source_sha256': source_sha256,
        'date_utc': datetime.datetime.now(datetime.timezone.utc).strftime('%Y-%m-%d'),
        'adopted_not_fitted': adopted, **result}
    lines = ''.join(f'# {line}\n' if line else '#\n' for line in header.splitlines())
    text = lines + yaml.safe_dump(doc, sort_keys=False, default_flow_style=False)
    config.loads(text, name=pathlib.Path(path).name)  # never write a config we cannot read
    atomic.write_atomic(path, lambda fh: fh.write(text), binary=False)
