"""Effective coupling: the secular formulation against direct eigenvalue differences."""
import pathlib

import numpy as np
import pytest

from sim_node.model import analysis, config, emcc, fe

PRINTED = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'beam.yaml'


@pytest.fixture(scope='module')
def cfg():
    return config.replace(config.load(PRINTED), mesh={'elements_per_m': 150.0})


def test_secular_matches_direct_for_strong_coupling(cfg):
    """Artificially strong coupling (long, compliant patch with k15^2 = 0.95 and stiff glue):
    K^2 ~ 1e-2, where the direct eigenvalue difference is accurate; both must agree."""
    s55 = 100 * cfg.piezo.compliance_s55_m2_per_n
    d15 = np.sqrt(0.95 * s55 * cfg.piezo.permittivity_f_per_m)
    strong = config.replace(
        cfg, piezo={'d15_m_per_v': d15, 'compliance_s55_m2_per_n': s55, 'length_m': 0.08,
                    'actuator_centre_m': 0.055},
        foam={'shear_modulus_pa': 1e6}, stack={'actuator_glue_stiffness_factor': 1000.0})
    model = fe.build(strong)
    secular = emcc.k2(model, 'actuator', 3)
    assert secular.min() > 1e-2
    assert np.allclose(secular, emcc.k2_direct(model, 'actuator', 3), rtol=1e-6)


def test_weak_coupling_first_order(cfg):
    """For weak coupling K^2 tends to the modal formula theta_i^2 / (C_p w_oc^2)."""
    model = fe.build(cfg)
    md = analysis.modes(model)
    p = model.patches['actuator']
    th2 = (md.shapes[:, :3].T @ p.theta) ** 2
    lam = md.omega_rad_s[:3] ** 2
    first_order = th2 / p.capacitance_f / (lam + th2 / p.capacitance_f)
    assert np.allclose(emcc.k2(model, 'actuator', 3, md=md), first_order, rtol=0.05)


def test_sweep_pool_matches_serial(cfg):
    xs = emcc.default_positions(cfg, 3)
    serial = emcc.sweep(cfg, xs, 2, workers=1, progress=False)
    pooled = emcc.sweep(cfg, xs, 2, workers=2, progress=False)
    for mode in (1, 2):
        assert np.allclose(serial['k2'][mode], pooled['k2'][mode], rtol=1e-12)
    assert xs[0] - cfg.piezo.length_m / 2 >= 0 and xs[-1] + cfg.piezo.length_m / 2 <= cfg.length_m
