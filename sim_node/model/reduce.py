"""Modal reduction with a static-residual feedthrough.

The full model's response is the sum over all FE modes. The reduced model keeps the first N
modes as states and adds, as feedthrough D, the exact static response of the modes left out:
D = G_full(0) - sum_{i<=N} c_i b_i^T / w_i^2 (static correction, "residual flexibility").
This keeps the static gains, in particular H0, exact, which matters here because most of the
static actuator -> sensor gain is quasi-static coupling through higher modes.
"""
import numpy as np

from . import analysis, fe, model_file

# Calibrated beam: modes 1-5 lie below 1 kHz (f5 ~ 950 Hz); the residual covers the rest.
DEFAULT_N_MODES = 5
OUTPUT_NAMES = ('tip_displacement', 'sensor_charge')
UNITS = dict(zip(analysis.INPUT_NAMES + OUTPUT_NAMES, analysis.INPUT_UNITS + ('m', 'C')))


def plant(cfg):
    """Full modal plant of the configured beam (actuator and sensor present)."""
    return analysis.modal_plant(fe.build(cfg), cfg.damping)


def reduce(cfg, n_modes=DEFAULT_N_MODES, full=None):
    """Reduce the configured beam to ``n_modes`` modes plus static residual.

    Parameters
    ----------
    cfg : config.BeamConfig
    n_modes : int
    full : analysis.ModalPlant, optional
        Precomputed :func:`plant` of ``cfg``.

    Returns
    -------
    model_file.ReducedModel
    """
    full = plant(cfg) if full is None else full
    analysis.check_n_modes(n_modes, len(full.omega_rad_s))
    w, z = full.omega_rad_s[:n_modes], full.damping_ratios[:n_modes]
    a = model_file.modal_a(w, z)
    b = np.vstack([np.zeros((n_modes, 2)), full.b_modal[:n_modes]])
    c = np.hstack([full.c_modal[:, :n_modes], np.zeros((2, n_modes))])
    d = full.residual(n_modes)
    ca = cfg.charge_amplifier
    return model_file.ReducedModel(
        A=a, B=b, C=c, D=d, D_static=d.copy(), static_gain=full.static.copy(),
        frequencies_hz=w / (2 * np.pi), damping_ratios=z.copy(),
        input_names=analysis.INPUT_NAMES, output_names=OUTPUT_NAMES, units=dict(UNITS),
        h0_v_per_v=float(analysis.h0_v_per_v(full, ca)),
        mode1_share_of_h0=float(analysis.mode1_share_of_h0(full)),
        charge_amplifier_feedback_capacitance_f=ca.feedback_capacitance_f,
        charge_amplifier_feedback_resistance_ohm=ca.feedback_resistance_ohm,
        source_config=cfg.source_text, source_sha256=cfg.source_sha256,
        damping_source=cfg.damping.kind)


def reduced_frf(rm, freqs_hz, ca):
    """[z2; V_s] response of a reduced model with the charge amplifier applied, (f, 2, 2)."""
    g = rm.frequency_response(freqs_hz)
    g[:, 1, :] *= analysis.charge_amplifier(2j * np.pi * np.asarray(freqs_hz), ca)[:, None]
    return g


def reduction_error(cfg, rm, fmax_hz=1000.0, n_points=2000, full=None):
    """Error of the reduced model against the full one on 1..fmax_hz (log grid).

    Returns
    -------
    dict
        For 'H11', 'H12', 'H21', 'H22': 'max_rel_to_peak' = max |H_r - H_f| / max |H_f| and
        'max_rel_pointwise' = max |H_r - H_f| / |H_f|.
    """
    full = plant(cfg) if full is None else full
    f = np.geomspace(1.0, fmax_hz, n_points)
    hf = analysis.frf(full, f, cfg.charge_amplifier)
    hr = reduced_frf(rm, f, cfg.charge_amplifier)
    err = np.abs(hr - hf)
    out = {}
    for i in range(2):
        for j in range(2):
            ref = np.abs(hf[:, i, j])
            out[f'H{i + 1}{j + 1}'] = {'max_rel_to_peak': float(err[:, i, j].max() / ref.max()),
                                       'max_rel_pointwise': float((err[:, i, j] / ref).max())}
    return out
