"""Reduced finite-element model of the sandwich beam (no ROS dependency).

Modules: ``config`` (YAML), ``layout`` (core segments), ``fe`` (elements and assembly),
``analysis`` (modes, shear strain, FRF), ``emcc`` (coupling), ``reduce`` (modal reduction),
``model_file`` (the .npz), ``calibrate``, ``report`` (JSON-ready results), ``plots``.
"""


def headline(config_path):
    """Headline figures of the model built from a YAML config.

    Parameters
    ----------
    config_path : path-like

    Returns
    -------
    dict
        'f_hz' [f1, f2, f3], 'zeta' [zeta_1..3], 'h0_v_per_v' (static H22 with the pass-band
        charge-amplifier gain -1/C_f), 'mode1_share_of_h0', 'source' (file name); plain
        Python floats and lists.
    """
    # Here, not at the top: sim_node imports sim_node.model.damping on every start, and
    # the FE stack (report -> emcc -> scipy.optimize) would add about half a second to it.
    from . import config, report
    return report.to_json(report.headline(config.load(config_path)))
