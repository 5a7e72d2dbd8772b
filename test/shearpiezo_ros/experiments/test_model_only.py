"""experiments.model_only: the fast path's figures agree with the model and with each other."""
import functools

import numpy as np
import pytest

from shearpiezo_ros.experiments import closed_loop, model_only as mo
from shearpiezo_ros.experiments.frf import interpolate


@functools.cache
def _model(zeta1):
    return mo.load(zeta1=zeta1)


@pytest.mark.parametrize('zeta1', [0.11, 0.01])
def test_identification_of_the_model_recovers_its_f1_zeta_and_h0(zeta1):
    m = _model(zeta1)
    ident = mo.identify(mo.plant_frf(m), mo.corner_hz(m))
    assert ident['f1_hz'] == pytest.approx(m.frequencies_hz[0], rel=1e-3)
    assert ident['zeta1'] == pytest.approx(zeta1, rel=1e-2)
    assert ident['h0_v_per_v'] == pytest.approx(m.h0_v_per_v, rel=5e-3)
    assert ident['mode1_share_of_h0'] == pytest.approx(m.mode1_share_of_h0, rel=0.05)
    assert ident['proposed'].damping == 0.3 and ident['proposed'].gain == 0.3


def test_gains_table_more_gain_more_reduction_and_more_low_frequency_rise():
    rows = mo.gains_table(_model(0.11))
    assert [r['gain'] for r in rows] == list(mo.DEFAULT_GAINS)
    red = [r['peak_reduction_db'] for r in rows]
    rise = [r['lf_gain_change_db_15hz'] for r in rows]
    assert red[0] == 0.0 and np.all(np.diff(red) > 0) and np.all(np.diff(rise) > 0)


@functools.cache
def _time_response(zeta1, amplitude):
    return mo.time_response_figures(_model(zeta1), amplitude=amplitude)


@pytest.mark.parametrize('zeta1', [0.11, 0.01])
def test_linear_time_response_agrees_with_the_frequency_domain(zeta1):
    m = _model(zeta1)
    out = _time_response(zeta1, 1.0)['predicted']
    plant = mo.plant_frf(m)
    f1 = m.frequencies_hz[0]
    p = mo.paper_setting(f1, m.h0_v_per_v)
    at_f1 = {name: abs(interpolate(plant.frequencies_hz, h, f1)) for name, h in (
        ('off', plant.h11), ('on', closed_loop.tip_response(p, plant)),
        ('command', closed_loop.command_per_base(p, plant)))}
    # 2 kHz sampling: the held actuator voltage lags half a sample (2.7 deg at f1).
    assert out['tip_amplitude_off_m'] == pytest.approx(at_f1['off'], rel=0.01)
    assert out['tip_amplitude_on_m'] == pytest.approx(at_f1['on'], rel=0.03)
    assert out['steady_command_v'] == pytest.approx(at_f1['command'], rel=0.03)
    assert out['settling_time_on_s'] < out['settling_time_off_s']
    assert out['saturated_fraction'] == 0.0


def test_saturation_is_reported_and_vanishes_below_the_linear_limit():
    full = _time_response(0.11, 1.0)
    assert full['predicted']['peak_command_v'] > 200.0
    assert full['saturating']['saturated_fraction'] > 0.0
    assert full['saturating']['tip_amplitude_on_m'] > full['predicted']['tip_amplitude_on_m']
    limit = full['linear_limit_m_per_s2']
    assert limit == pytest.approx(200.0 / full['predicted']['peak_command_v'])
    small = mo.time_response_figures(_model(0.11), amplitude=0.95 * limit)
    assert small['saturating']['saturated_fraction'] == 0.0
    assert small['saturating']['tip_amplitude_on_m'] == small['predicted']['tip_amplitude_on_m']
