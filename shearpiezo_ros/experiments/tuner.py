"""PPF tuning from identified FRFs: the most peak reduction the constraints allow.

Maximise the reduction of the z2/z1'' resonance peak (:func:`closed_loop.peak_reduction_db`)
over g, zeta_f and f_f subject to

* the rise of |z2/z1''| at 15 Hz at most ``max_lf_rise_db`` (default: the rise of the
  paper's own setting g = 0.3, zeta_f = 0.3, f_f = f1 on the same plant);
* the steady PPF command at most ``voltage_limit_v`` for a base sine of
  ``disturbance_m_per_s2`` at any frequency of the peak band (max |V_a/z1''| x amplitude);
* a gain margin of the loop H22 K of at least ``min_gain_margin_db``.

Only the FRF arrays, f1 and H0 are used (identified on the graph or the rig, never the model
file). Search: a coarse grid over (g, log zeta_f, f_f / f1), then Nelder-Mead from the best
feasible point on the objective with a penalty for violated constraints; the refined point
is kept only if it is feasible and better.
"""
import dataclasses
import itertools
import math

import numpy as np
import scipy.optimize

from shearpiezo_ros import ppf
from shearpiezo_ros.experiments import closed_loop
from shearpiezo_ros.experiments.identify import PAPER_GAIN, paper_setting


@dataclasses.dataclass(frozen=True)
class Constraints:
    """Bounds the tuned setting must respect (None: the paper's setting's rise)."""

    max_lf_rise_db: float = None
    disturbance_m_per_s2: float = 0.1
    voltage_limit_v: float = 200.0
    min_gain_margin_db: float = 6.0


@dataclasses.dataclass(frozen=True)
class SearchSpace:
    """Ranges searched: g, zeta_f and f_f as a multiple of f1 (equal ends fix a variable)."""

    gain: tuple = (0.0, 0.95)
    damping: tuple = (0.05, 2.0)
    frequency_factor: tuple = (0.6, 1.6)
    grid: tuple = (20, 12, 12)


def figures(params, plant, f1_hz):
    """The figures the tuner weighs, for one setting.

    Returns
    -------
    dict
        'peak_reduction_db', 'lf_gain_change_db_15hz', 'command_v_per_m_per_s2_peak',
        'gain_margin_db'.
    """
    f = plant.frequencies_hz
    tip = closed_loop.tip_response(params, plant)
    command = closed_loop.band_peak(f, closed_loop.command_per_base(params, plant), f1_hz)[0]
    margin = ppf.open_loop_margins(params, f, plant.h22)['gain_margin_db']
    return {'peak_reduction_db': closed_loop.peak_reduction_db(f, plant.h11, tip, f1_hz),
            'lf_gain_change_db_15hz': closed_loop.gain_change_db(f, plant.h11, tip),
            'command_v_per_m_per_s2_peak': command, 'gain_margin_db': margin}


def violation(fig, constraints):
    """How far a setting's figures break the constraints (0: feasible), in mixed units
    scaled to be comparable: dB of rise, fraction of the voltage limit, dB of margin."""
    c = constraints
    volts = fig['command_v_per_m_per_s2_peak'] * c.disturbance_m_per_s2
    return (max(0.0, fig['lf_gain_change_db_15hz'] - c.max_lf_rise_db)
            + max(0.0, volts / c.voltage_limit_v - 1.0)
            + max(0.0, c.min_gain_margin_db - fig['gain_margin_db']))


def _params(x, f1_hz, h0, space):
    g = min(max(x[0], space.gain[0]), space.gain[1])
    zeta = math.exp(min(max(x[1], math.log(space.damping[0])), math.log(space.damping[1])))
    factor = min(max(x[2], space.frequency_factor[0]), space.frequency_factor[1])
    return ppf.PPFParameters(gain=g, damping=zeta, frequency_hz=factor * f1_hz, h0=h0)


def _grid(space):
    lo_hi = (space.gain, (math.log(space.damping[0]), math.log(space.damping[1])),
             space.frequency_factor)
    axes = [np.linspace(lo, hi, n if hi > lo else 1) for (lo, hi), n in zip(lo_hi, space.grid)]
    return itertools.product(*axes)


def tune(plant, f1_hz, h0, constraints=Constraints(), space=SearchSpace(),
         hand_gain=PAPER_GAIN):
    """The best feasible PPF setting on an identified plant.

    Parameters
    ----------
    plant : shearpiezo_ros.experiments.frf.PlantFrf
        Identified FRFs (a grid through 0 Hz, 15 Hz and fine around f1 reads best).
    f1_hz, h0 : float
        Identified first natural frequency [Hz] and H0 [V/V].
    constraints : Constraints
    space : SearchSpace
    hand_gain : float
        g of the hand setting to beat (zeta_f = 0.3, f_f = f1; the paper's g = 0.3).

    Returns
    -------
    dict
        'params' (PPFParameters), 'figures' (of :func:`figures`), 'paper_params' and
        'paper_figures' (the hand setting g = ``hand_gain``, zeta_f = 0.3, f_f = f1 on the
        same plant),
        'constraints' (with the rise bound filled in).

    Raises
    ------
    ValueError
        If no searched setting meets the constraints.
    """
    paper = paper_setting(f1_hz, h0, hand_gain)
    paper_fig = figures(paper, plant, f1_hz)
    if constraints.max_lf_rise_db is None:
        constraints = dataclasses.replace(constraints,
                                          max_lf_rise_db=paper_fig['lf_gain_change_db_15hz'])
    best, best_fig = None, None
    for x in _grid(space):
        p = _params(x, f1_hz, h0, space)
        fig = figures(p, plant, f1_hz)
        if violation(fig, constraints) == 0 and (
                best is None or fig['peak_reduction_db'] > best_fig['peak_reduction_db']):
            best, best_fig = p, fig
    if best is None:
        raise ValueError('tuner: no setting in the search space meets the constraints '
                         f'{dataclasses.asdict(constraints)}')

    def cost(x):
        fig = figures(_params(x, f1_hz, h0, space), plant, f1_hz)
        return -fig['peak_reduction_db'] + 100.0 * violation(fig, constraints)

    start = [best.gain, math.log(best.damping), best.frequency_hz / f1_hz]
    result = scipy.optimize.minimize(cost, start, method='Nelder-Mead',
                                     options={'xatol': 1e-4, 'fatol': 1e-4, 'maxiter': 400})
    refined = _params(result.x, f1_hz, h0, space)
    refined_fig = figures(refined, plant, f1_hz)
    if violation(refined_fig, constraints) == 0 and \
            refined_fig['peak_reduction_db'] > best_fig['peak_reduction_db']:
        best, best_fig = refined, refined_fig
    return {'params': best, 'figures': best_fig, 'paper_params': paper,
            'paper_figures': paper_fig, 'constraints': constraints}
