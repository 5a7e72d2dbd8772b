"""The experiments' JSON summaries: documented keys, SI units, written atomically.

Every figure an experiment reports is one of :data:`KEYS` (unit in the description); the
settings it ran with go under ``settings``, each one of :data:`SETTINGS`, with its unit in
its name as the figures have (:func:`settings` names the command-line options so). Figures are numbers, null (not measured), or
for tables lists of objects with the same keys. Non-finite numbers are written as strings
('inf', '-inf', 'nan') so that the file stays strict JSON.
"""
import json
import math

import numpy as np

from sim_node.model import atomic

KEYS = {
    'f1_hz': 'first natural frequency [Hz]',
    'zeta1': 'damping ratio of mode 1 [-]',
    'h0_v_per_v': 'low-frequency gain H0 of H22 = V_s/V_a [V/V]',
    'mode1_share_of_h0': 'fraction of H0 carried by mode 1 [-]',
    'peak_reduction_db': 'reduction of the z2/z1\'\' resonance peak around f1 [dB] (> 0: less)',
    'lf_gain_change_db_15hz': 'change of |z2/z1\'\'| at 15 Hz [dB] (> 0: a rise)',
    'sensor_peak_reduction_db': 'reduction of the V_s/V_a peak around f1 [dB]',
    'sensor_lf_gain_change_db_15hz': 'change of |V_s/V_a| at 15 Hz [dB]',
    'gain_margin_db': 'gain margin of the positive-feedback loop H22 K [dB]',
    'phase_margin_deg': 'phase margin of the loop H22 K [deg]',
    'modulus_margin': 'min |1 - H22 K| [-]',
    'tip_amplitude_off_m': 'steady tip amplitude without PPF [m]',
    'tip_amplitude_on_m': 'steady tip amplitude with PPF [m]',
    'settling_time_s': 'time for the tip to stay within the settling bound [s]',
    'settling_bound_m': 'settling bound on |z2| [m]',
    'peak_command_v': 'largest |PPF command| [V]',
    'steady_command_v': 'amplitude of the PPF command in steady state [V]',
    'settling_time_off_s': 'settling time without PPF [s]',
    'settling_time_on_s': 'settling time with PPF [s]',
    'saturating': 'figures with the 200 V voltage limit (these keys)',
    'peak_applied_v': 'largest |applied actuator voltage| [V]',
    'saturated_fraction': 'fraction of samples at the voltage limit [-]',
    'amplitude_reduction_db': '20 log10 of the steady tip amplitude without / with PPF [dB]',
    'voltage_bound': 'what the voltage limit allows against the base sine at f1, any '
                     'controller (these keys; experiments.voltage_bound)',
    'cancelling_voltage_v': 'amplitude of the actuator sine that cancels the steady tip '
                            'motion, base amplitude x |H11/H12| [V]',
    'voltage_limit_v': 'actuator voltage limit +-V [V]',
    'max_reduction_sine_db': 'steady tip reduction of a sine at the voltage limit in the best '
                             'phase [dB] (inf: the limit can cancel)',
    'max_reduction_db': 'best steady tip reduction of any input within the voltage limit: a '
                        'fundamental of 4/pi x the limit, a square wave\'s [dB] (inf: the '
                        'limit can cancel)',
    'linear_limit_m_per_s2': 'base amplitude up to which the PPF command stays under the '
                             'limit [m/s^2]',
    'disturbance_amplitude_m_per_s2': 'base acceleration amplitude [m/s^2]',
    'sweep_stop_hz': 'highest frequency of the identification sweep [Hz]',
    'gain': 'PPF gain g [-]',
    'filter_damping': 'PPF filter damping zeta_f [-]',
    'filter_frequency_hz': 'PPF filter frequency f_f [Hz]',
    'rows': 'a table: a list of objects with these keys',
    'predicted': 'figures predicted from the model or the identified FRFs (these keys)',
    'measured': 'figures measured on the graph (these keys)',
    'paper': 'figures of the paper\'s setting g = 0.3, zeta_f = 0.3, f_f = f1 (these keys)',
    'tuned': 'figures of the tuner\'s setting (these keys)',
    'f1_half_power_hz': 'f1 from the half-power points of H12 [Hz]',
    'zeta1_half_power': 'damping ratio of mode 1 from the half-power bandwidth of H12 [-]',
    'coherence_min': 'lowest coherence of H22 between 2 x the charge-amplifier corner and '
                     '0.8 f1 [-]',
    'proposed': 'PPF setting proposed from the identified figures (these keys)',
    'model': 'the model\'s own figures (these keys)',
    'identified': 'figures identified on the graph (these keys)',
    'applied': 'ppf_controller parameters read back after the tuned setting was applied '
               '(gain, damping, frequency_hz, h0, enabled)',
    'closed_peak_frequency_hz': 'frequency of the closed-loop z2/z1\'\' peak [Hz]',
    'command_v_per_m_per_s2_peak': 'largest |V_a/z1\'\'| around f1 [V per m/s^2]',
    'sample_rate_hz': 'the graph\'s sample rate [Hz]',
    'wall_s': 'wall-clock time of the graph runs [s]',
    'real_time': 'the loop paced to the sample rate, all runs (these keys; --real-time)',
    'samples': 'periods run in real time',
    'deadline_misses': 'periods whose write came after their deadline',
    'miss_fraction': 'deadline_misses / samples [-]',
    'watchdog_trips': 'times the DAQ\'s watchdog cut the output (a stall outlasted its '
                      'hold)',
}


SETTINGS = {
    'model_only': 'figures from the reduced model only, no graph run',
    'zeta1': 'damping ratio of mode 1 set on sim_node [-] (null: the model file\'s)',
    'sample_rate_hz': 'the graph\'s sample rate [Hz]',
    'period_s': 'chirp period [s]',
    'periods': 'number of actuator chirp periods (the first dropped)',
    'amplitude_v': 'actuator chirp amplitude [V]',
    'amplitude_m_per_s2': 'base sine amplitude [m/s^2]',
    'gains': 'PPF gains g [-]',
    'gain': 'PPF gain g [-]',
    'switch_at_s': 'PPF switch-on and sine stop time [s]',
    'duration_s': 'length of each graph run [s]',
    'identify_period_s': 'identification chirp period [s]',
    'identify_periods': 'number of identification chirp periods',
    'identify_amplitude_v': 'identification chirp amplitude [V]',
    'event_s': 'PPF switch-on and sine stop time [s]',
    'hand_gain': 'PPF gain g of the hand setting [-]',
    'loop': 'run on the rig loop (the graph\'s samples bit for bit) instead of the graph '
            '(the demo: \'real time\' where it was paced)',
    'real_time': 'the loop paced to the sample rate (--real-time)',
}
# Command-line option (argparse dest) -> setting, where the option's name has no unit.
_OPTION_SETTINGS = {'sample_rate': 'sample_rate_hz', 'period': 'period_s',
                    'switch_at': 'switch_at_s', 'duration': 'duration_s'}
# --amplitude is volts on the actuator or a base acceleration, by experiment.
_AMPLITUDE_SETTINGS = {'identify': 'amplitude_v', 'tune': 'amplitude_v',
                       'time-response': 'amplitude_m_per_s2'}


def settings(experiment, options):
    """The ``settings`` of a summary from the command-line options ``{dest: value}`` of
    ``experiment``: the same values, under names that carry their units."""
    names = {**_OPTION_SETTINGS, 'amplitude': _AMPLITUDE_SETTINGS.get(experiment, 'amplitude')}
    return {names.get(option, option): value for option, value in options.items()}


def _clean(value):
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


# Values of these keys are free-form (parameter names of a node), not figures.
_FREE_FORM = ('applied',)


def documented(figures):
    """The entries of ``figures`` whose keys are in :data:`KEYS`."""
    return {k: v for k, v in figures.items() if k in KEYS}


def _check_figures(figures, where):
    for key, value in figures.items():
        if key not in KEYS:
            raise ValueError(f'{where}: undocumented summary key {key!r}')
        if isinstance(value, list):
            for row in value:
                _check_figures(row, f'{where}.{key}')
        elif isinstance(value, dict) and key not in _FREE_FORM:
            _check_figures(value, f'{where}.{key}')


def make(experiment, settings, figures, notes=()):
    """A summary as a JSON-ready dict.

    Parameters
    ----------
    experiment : str
        'identify', 'gains', 'time-response', 'tune'.
    settings : dict
        What the experiment ran with: keys of :data:`SETTINGS` only.
    figures : dict
        Keys of :data:`KEYS` only, at every level (a dict value holds KEYS, a list value
        rows of KEYS).
    notes : sequence of str
        Lines a reader must see (e.g. 'the amplifier saturates').

    Raises
    ------
    ValueError
        On a figure not documented in :data:`KEYS` or a setting not in :data:`SETTINGS`.
    """
    _check_figures(figures, experiment)
    unknown = sorted(set(settings) - set(SETTINGS))
    if unknown:
        raise ValueError(f'{experiment}: undocumented setting {unknown[0]!r}')
    return _clean({'experiment': experiment, 'settings': settings, **figures,
                   'notes': list(notes)})


def write(path, summary):
    """Write ``summary`` to ``path`` as indented JSON, atomically (all or nothing)."""
    text = json.dumps(summary, indent=2, sort_keys=True, allow_nan=False) + '\n'
    atomic.write_atomic(path, lambda fh: fh.write(text), binary=False)
