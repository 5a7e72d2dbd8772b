"""The analyses as JSON-ready dictionaries (what ``shearpiezo model <sub> --json`` prints).

Every key is in SI units, named where not obvious. Arrays become lists; mode numbers are
1-based and, as mapping keys, strings ("1", "2", ...).
"""
import numpy as np

from . import analysis, emcc, fe, reduce


def to_json(obj):
    """Recursively turn numpy arrays/scalars and int keys into JSON-serialisable values."""
    if isinstance(obj, dict):
        return {str(k): to_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_json(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_json(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def modes_report(cfg, n_modes=6):
    """Short-circuit natural frequencies and mass-normalised mode shapes.

    Returns
    -------
    dict
        'frequencies_hz' (n,), 'x_m' (nodes,), 'deflection_m_per_sqrt_kg' (n, nodes) (W of
        the mass-normalised modes, 0 at the clamp), 'damping_ratios' (n,).
    """
    model = fe.build(cfg)
    md = analysis.modes(model, n_modes)
    w = np.vstack([np.zeros((1, n_modes)), md.shapes[model.w_indices()]])
    return {'frequencies_hz': md.frequencies_hz, 'x_m': model.x_nodes_m,
            'deflection_m_per_sqrt_kg': w.T, 'damping_ratios': cfg.damping.ratios(n_modes)}


def shear_strain_report(cfg, n_modes=3, reference_mode=3):
    """Core modal shear strain without the piezos; see :func:`analysis.shear_strain`."""
    out = analysis.shear_strain(cfg, n_modes, reference_mode)
    out['x_max_m'] = {i + 1: x for i, x in enumerate(out['x_max_m'])}
    out['reference_mode'] = reference_mode
    return out


def emcc_report(cfg, n_modes=3, n_positions=40, workers=2, progress=None):
    """K_i^2 sweep over the actuator centre, plus K_i^2 of the configured layout.

    Returns
    -------
    dict
        'positions_m' (p,), 'k2' {mode: (p,)}, 'x_max_m' {mode: m}, 'configured_k2'
        {mode: K^2 of the actuator at its configured place, sensor present and shorted}.
    """
    out = emcc.sweep(cfg, emcc.default_positions(cfg, n_positions), n_modes, workers, progress)
    here = emcc.k2(fe.build(cfg), 'actuator', n_modes)
    out['configured_k2'] = {i + 1: v for i, v in enumerate(here)}
    out['actuator_centre_m'] = cfg.piezo.actuator_centre_m
    return out


def frf_report(cfg, fmin_hz=1.0, fmax_hz=1000.0, n_points=400, n_modes=reduce.DEFAULT_N_MODES):
    """Full and reduced MIMO FRF [z2; V_s] = H [z1''; V_a] and the static figures.

    Returns
    -------
    dict
        'frequencies_hz' (f,); 'H11'..'H22' each {'full': {'re','im'}, 'reduced': {...}}
        (H11 m/(m/s^2), H12 m/V, H21 V/(m/s^2), H22 V/V, charge amplifier included);
        'h0_v_per_v' (static H22 with the pass-band gain -1/C_f, the PPF normalisation);
        'mode1_share_of_h0'; 'reduction_error' (see :func:`reduce.reduction_error`).
    """
    full = reduce.plant(cfg)
    rm = reduce.reduce(cfg, n_modes, full=full)
    f = np.geomspace(fmin_hz, fmax_hz, n_points)
    hf = analysis.frf(full, f, cfg.charge_amplifier)
    hr = reduce.reduced_frf(rm, f, cfg.charge_amplifier)
    out = {'frequencies_hz': f, 'n_modes_reduced': n_modes,
           'h0_v_per_v': rm.h0_v_per_v, 'h0_definition': 'static H22 with V_s = -Q/C_f',
           'mode1_share_of_h0': rm.mode1_share_of_h0,
           'reduction_error': reduce.reduction_error(cfg, rm, fmax_hz, full=full)}
    for i in range(2):
        for j in range(2):
            out[f'H{i + 1}{j + 1}'] = {name: {'re': h[:, i, j].real, 'im': h[:, i, j].imag}
                                       for name, h in (('full', hf), ('reduced', hr))}
    return out


def reduce_report(rm, cfg, path):
    """Summary of a written reduced model."""
    return {'path': str(path), 'n_modes': rm.n_modes, 'frequencies_hz': rm.frequencies_hz,
            'damping_ratios': rm.damping_ratios, 'damping_source': rm.damping_source,
            'h0_v_per_v': rm.h0_v_per_v, 'mode1_share_of_h0': rm.mode1_share_of_h0,
            'D_static': rm.D_static, 'units': rm.units, 'source_sha256': rm.source_sha256,
            'reduction_error': reduce.reduction_error(cfg, rm)}


def headline(cfg):
    """f1-f3 (Hz), zeta_1-3, H0 (V/V) and mode 1's share of H0 of a config."""
    full = reduce.plant(cfg)
    return {'f_hz': full.omega_rad_s[:3] / (2 * np.pi), 'zeta': full.damping_ratios[:3],
            'h0_v_per_v': analysis.h0_v_per_v(full, cfg.charge_amplifier),
            'mode1_share_of_h0': analysis.mode1_share_of_h0(full),
            'source': cfg.source_name}
