"""FE builder: analytical limits, bounds, convergence, matrix properties."""
import math
import pathlib

import numpy as np
import pytest

from sim_node.model import analysis, config, fe

PRINTED = pathlib.Path(__file__).resolve().parents[3] / 'config' / 'beam.yaml'


@pytest.fixture(scope='module')
def cfg():
    return config.load(PRINTED)


def _f1(cfg, patches=()):
    return analysis.modes(fe.build(cfg, patches=patches), 1).frequencies_hz[0]


def _plain(cfg, shear_modulus_pa, core_density=0.0):
    """Foam-only core (no spacers, no patches) with the given core shear modulus."""
    spacers = config.replace(cfg.spacers, centres_m=())
    return config.replace(cfg, spacers=spacers,
                          foam={'shear_modulus_pa': shear_modulus_pa,
                                'density_kg_m3': core_density})


def _eb_f1(ei, m, length):
    return 1.8751040687**2 / (2 * math.pi) * math.sqrt(ei / (m * length**4))


def _bounds(cfg):
    f, b, L = cfg.facing, cfg.width_m, cfg.length_m
    d = cfg.core_thickness_m + f.thickness_m
    ei_f = f.youngs_modulus_pa * b * f.thickness_m**3 / 12
    m = 2 * f.density_kg_m3 * b * f.thickness_m + cfg.foam.density_kg_m3 * b * cfg.core_thickness_m
    composite = 2 * ei_f + 2 * f.youngs_modulus_pa * b * f.thickness_m * (d / 2) ** 2
    return _eb_f1(2 * ei_f, m, L), _eb_f1(composite, m, L)


def test_homogeneous_cantilever(cfg):
    """No core stiffness or mass: two unbonded facings with one W are one EB cantilever."""
    plain = _plain(cfg, 0.0)
    uncoupled, _ = _bounds(plain)
    assert _f1(plain) == pytest.approx(uncoupled, rel=1e-3)


def test_sandwich_between_bounds_and_limits(cfg):
    plain = _plain(cfg, cfg.foam.shear_modulus_pa, cfg.foam.density_kg_m3)
    lo, hi = _bounds(plain)
    assert lo < _f1(plain) < hi
    soft = [_f1(config.replace(plain, foam={'shear_modulus_pa': g})) for g in (1e4, 1e3, 1e1)]
    stiff = [_f1(config.replace(plain, foam={'shear_modulus_pa': g})) for g in (1e9, 1e11, 1e13)]
    assert np.all(np.diff(np.abs(np.array(soft) - lo)) < 0)
    assert np.all(np.diff(np.abs(np.array(stiff) - hi)) < 0)
    assert soft[-1] == pytest.approx(lo, rel=1e-3)
    assert stiff[-1] == pytest.approx(hi, rel=1e-3)


def test_mesh_convergence(cfg):
    freqs = []
    for density in (100.0, 200.0, 400.0, 800.0):
        fine = config.replace(cfg, mesh={'elements_per_m': density})
        freqs.append(analysis.modes(fe.build(fine), 3).frequencies_hz)
    change = np.abs(np.diff(freqs, axis=0)) / freqs[-1]
    assert np.all(np.diff(change, axis=0) < 0)          # each refinement changes less
    assert np.all(change[-1] < 1e-4)                    # default-density model is converged


def test_matrices_symmetric_positive(cfg):
    model = fe.build(cfg)
    for mat in (model.K, model.M):
        assert np.allclose(mat, mat.T, rtol=0, atol=1e-12 * np.abs(mat).max())
        assert np.linalg.eigvalsh(mat).min() > 0
    assert all(p.capacitance_f > 0 for p in model.patches.values())


def test_rigid_translation(cfg):
    """The inertia of a rigid base translation is the whole mass of the free length."""
    model = fe.build(cfg)
    f, p, st = cfg.facing, cfg.piezo, cfg.stack
    per_m = 2 * f.density_kg_m3 * cfg.width_m * f.thickness_m
    foam = cfg.foam.density_kg_m3 * cfg.width_m * cfg.core_thickness_m
    stack = p.width_m * (p.density_kg_m3 * p.thickness_m + sum(
        L.layers * L.density_kg_m3 * L.thickness_m for L in (st.alumina, st.glue)))
    spacer = (cfg.spacers.material.density_kg_m3 - cfg.foam.density_kg_m3) * cfg.width_m \
        * cfg.core_thickness_m * cfg.spacers.length_m * len(cfg.spacers.centres_m)
    expected = (per_m + foam) * cfg.length_m + 2 * p.length_m * (stack - foam) \
        - p.gap_m * foam + spacer
    assert model.total_mass_kg == pytest.approx(expected, rel=1e-12)
