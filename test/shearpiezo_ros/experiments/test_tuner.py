"""experiments.tuner: known optima, constraints, and beating the paper's setting."""
import itertools

import numpy as np
import pytest

from shearpiezo_ros.experiments import model_only as mo, tuner
from shearpiezo_ros.experiments.frf import PlantFrf
from shearpiezo_ros.ppf import PPFParameters

FN = 30.0


def _plant(zeta=0.02):
    """One mode seen by all four paths (H11 H22_mode = H12 H21), plus a quasi-static
    feedthrough carrying 70 % of H0 = -1e-5 V/V on H22, like the rig's."""
    f = np.unique(np.r_[0.0, 15.0, np.linspace(1, 120, 1200)])
    w, wn = 2 * np.pi * f, 2 * np.pi * FN
    mode = wn**2 / (wn**2 - w**2 + 2j * zeta * wn * w)
    return PlantFrf(f, 1e-4 * mode, 1e-7 * mode, -3e-3 * mode, -1e-5 * (0.3 * mode + 0.7))


def test_with_zeta_f_and_f_f_fixed_the_rise_bound_picks_the_gain():
    plant = _plant()
    # On 0 <= g <= 0.6 reduction and rise both grow with g (above, one of the two peaks
    # PPF splits the mode into nears 15 Hz and the rise falls again).
    fixed = tuner.SearchSpace(gain=(0.0, 0.6), damping=(0.3, 0.3),
                              frequency_factor=(1.0, 1.0), grid=(25, 1, 1))
    target = tuner.figures(PPFParameters(0.4, 0.3, FN, -1e-5), plant, FN)
    c = tuner.Constraints(max_lf_rise_db=target['lf_gain_change_db_15hz'],
                          disturbance_m_per_s2=1e-6, min_gain_margin_db=0.0)
    out = tuner.tune(plant, FN, -1e-5, c, fixed)
    # So the optimum sits on the rise bound, at g = 0.4.
    assert out['params'].gain == pytest.approx(0.4, abs=2e-3)
    assert out['figures']['lf_gain_change_db_15hz'] <= c.max_lf_rise_db + 1e-9


def test_the_tuned_setting_is_the_best_feasible_one_of_a_fine_search():
    plant = _plant()
    space = tuner.SearchSpace(gain=(0.0, 0.9), damping=(0.1, 1.0),
                              frequency_factor=(0.8, 1.3), grid=(8, 5, 5))
    out = tuner.tune(plant, FN, -1e-5, tuner.Constraints(disturbance_m_per_s2=1e-3), space)
    c = out['constraints']
    assert tuner.violation(out['figures'], c) == 0
    best = -np.inf
    for g, z, k in itertools.product(np.linspace(0, 0.9, 13), np.geomspace(0.1, 1.0, 7),
                                     np.linspace(0.8, 1.3, 7)):
        fig = tuner.figures(PPFParameters(g, z, k * FN, -1e-5), plant, FN)
        if tuner.violation(fig, c) == 0:
            best = max(best, fig['peak_reduction_db'])
    assert out['figures']['peak_reduction_db'] >= best - 0.05


def test_the_voltage_and_margin_bounds_are_respected():
    plant = _plant()
    space = tuner.SearchSpace(grid=(8, 5, 5))
    c = tuner.Constraints(max_lf_rise_db=10.0, disturbance_m_per_s2=1.0,
                          voltage_limit_v=200.0, min_gain_margin_db=10.0)
    fig = tuner.tune(plant, FN, -1e-5, c, space)['figures']
    assert fig['command_v_per_m_per_s2_peak'] * 1.0 <= 200.0 + 1e-9
    assert fig['gain_margin_db'] >= 10.0 - 1e-9


def test_no_feasible_setting_is_an_error_naming_the_constraints():
    with pytest.raises(ValueError, match='no setting'):
        tuner.tune(_plant(), FN, -1e-5, tuner.Constraints(max_lf_rise_db=-50.0),
                   tuner.SearchSpace(grid=(3, 2, 2)))


@pytest.mark.parametrize('zeta1', [0.11, 0.01])
def test_beats_the_paper_setting_on_the_model_at_no_more_low_frequency_rise(zeta1):
    m = mo.load(zeta1=zeta1)
    f1 = m.frequencies_hz[0]
    grid = np.unique(np.r_[0.0, 15.0, np.geomspace(0.5, 1000, 300), np.linspace(14, 60, 600)])
    plant = mo.plant_frf(m, grid)
    ident = mo.identify(plant, mo.corner_hz(m))  # from the FRFs, not the model file
    out = tuner.tune(plant, ident['f1_hz'], ident['h0_v_per_v'],
                     space=tuner.SearchSpace(grid=(10, 6, 6)))
    tuned, paper = out['figures'], out['paper_figures']
    assert tuned['peak_reduction_db'] > paper['peak_reduction_db'] + 0.5
    assert tuned['lf_gain_change_db_15hz'] <= paper['lf_gain_change_db_15hz'] + 1e-9


def test_the_hand_setting_to_beat_takes_its_gain_and_sets_the_rise_bound():
    plant = _plant()
    out = tuner.tune(plant, FN, -1e-5, tuner.Constraints(disturbance_m_per_s2=1e-6),
                     hand_gain=0.2)
    hand = out['paper_params']
    assert (hand.gain, hand.damping, hand.frequency_hz) == (0.2, 0.3, FN)
    assert out['constraints'].max_lf_rise_db == pytest.approx(
        tuner.figures(hand, plant, FN)['lf_gain_change_db_15hz'])
    assert out['figures']['peak_reduction_db'] > out['paper_figures']['peak_reduction_db']
