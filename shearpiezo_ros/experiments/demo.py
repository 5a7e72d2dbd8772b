"""The whole story in one run (``shearpiezo demo``, what ``make demo`` runs).

At each damping level of mode 1 (the rig's zeta1 = 0.11 and the paper's lowered 0.01, set
on sim_node): identify the plant on the graph (actuator chirp), tune PPF on the identified
FRFs (:mod:`tuner`, against the hand setting g, zeta_f = 0.3, f_f = f1), and run the time
response (base sine at f1, PPF switched on at the event; the settling after the sine
stops) with both settings. Everything runs on the composed lockstep graph; each run
leaves its bag. :func:`table` is the short table the demo prints.
"""
import dataclasses

from shearpiezo_ros.experiments import (drivers, identify, model_only, plots, summary,
                                        time_response, tuner, voltage_bound)

ZETAS = (model_only.RIG_ZETA1, model_only.LOW_ZETA1)
SETTINGS = ('paper', 'tuned')  # the hand setting, and the tuner's
SETTING_LABELS = {'paper': 'hand', 'tuned': 'tuned'}


@dataclasses.dataclass(frozen=True)
class Plan:
    """What the demo runs (lengths chosen so that ``make demo`` fits 5 minutes on 2 cores).

    Attributes
    ----------
    sample_rate_hz : float
        The graph's sample rate: identification sweeps to 0.4 x it (800 Hz at 2 kHz).
    identify_period_s : float
        Chirp period [s] (frequency resolution 1 / period); ``identify_periods`` of them
        (the first dropped), then a base chirp and its decay (2 periods).
    identify_amplitude_v : float
        Actuator chirp amplitude [V].
    amplitude_m_per_s2 : float
        Base sine amplitude of the time response (default: the tuner's stated disturbance
        level, where the tuned setting's command stays under the 200 V limit).
    event_s, duration_s : float
        PPF switch-on / sine stop time and run length [s] (the paper's 6 s of 12 s).
    hand_gain : float
        g of the hand setting (zeta_f = 0.3, f_f = f1; the paper's g = 0.3).
    loop : bool or str
        Where the runs go: ``drivers.on_loop``'s values (False: the composed graph).
    """

    sample_rate_hz: float = 2000.0
    identify_period_s: float = 4.0
    identify_periods: int = 3
    identify_amplitude_v: float = 190.0
    amplitude_m_per_s2: float = tuner.Constraints.disturbance_m_per_s2
    event_s: float = 6.0
    duration_s: float = 12.0
    hand_gain: float = identify.PAPER_GAIN
    loop: object = False  # drivers.on_loop's values


def _identify(plan, zeta, progress, bag):
    model = model_only.load(zeta1=zeta)
    plant, est, f_stop, note, wall = drivers.identify_run(
        plan.sample_rate_hz, zeta, plan.identify_amplitude_v, plan.identify_period_s,
        plan.identify_periods, progress, bag, plan.loop)
    ident = identify.figures(plant.frequencies_hz, plant.h12, plant.h22,
                             model_only.corner_hz(model))
    return model, plant, est, f_stop, note, ident, wall


def _time_responses(plan, zeta, settings, progress, bags):
    """{setting: (switch run, settle_on run)} and the shared settle_off run."""
    args = (plan.sample_rate_hz, zeta)
    timing = (plan.amplitude_m_per_s2, plan.event_s, plan.duration_s)
    off = drivers.time_response_run('settle_off', *args, settings['paper'], *timing,
                                    progress.run(), bags('settle_off'), plan.loop)
    runs = {key: tuple(drivers.time_response_run(kind, *args, params, *timing,
                                                 progress.run(), bags(f'{kind}_{key}'),
                                                 plan.loop)
                       for kind in ('switch', 'settle_on'))
            for key, params in settings.items()}
    return runs, off


def _measured(switch, off, on, plan):
    fig = time_response.figures(switch, off, on, plan.event_s, plan.duration_s,
                                drivers.VOLTAGE_LIMIT_V)
    if fig['saturated_fraction'] == 0:
        fig['linear_limit_m_per_s2'] = time_response.linear_limit_amplitude(
            plan.amplitude_m_per_s2, fig['peak_command_v'], drivers.VOLTAGE_LIMIT_V)
    return fig


def run_demo(plan, progress_for, bag_path):
    """Run the story on the graph.

    Parameters
    ----------
    plan : Plan
    progress_for : callable
        ``progress_for(label, runs)`` returns a :class:`drivers.Progress` for a stage of
        ``runs`` graph runs (the caller shows it).
    bag_path : callable
        ``bag_path(label)``: where the bag of run ``label`` goes and how it is compressed
        (a :class:`~shearpiezo_ros.experiments.outputs.BagOut`).

    Returns
    -------
    (figures, notes, draw)
        As the experiment drivers: figures under documented keys ('rows': one per damping
        level, with its 'voltage_bound'), lines a reader must see (where the actuator
        saturates, the bound beside the measured reductions), and ``draw(out_dir)``
        writing the PNGs.
    """
    rows, notes, drawn, walls = [], [], [], []
    for zeta in ZETAS:
        model, plant, est, f_stop, note, ident, wall = _identify(
            plan, zeta, progress_for(f'identify, zeta1 = {zeta:g}', 1).run(),
            bag_path(f'zeta{zeta:g}_identify'))
        walls.append(wall)
        if note and note not in notes:
            notes.append(note)
        notes.append(f'zeta1 = {zeta:g}: ' + drivers.quantisation_note(
            ident['h0_v_per_v'], plan.identify_amplitude_v))
        result = tuner.tune(plant, ident['f1_hz'], ident['h0_v_per_v'],
                            hand_gain=plan.hand_gain)
        settings = {'paper': result['paper_params'], 'tuned': result['params']}
        runs, off = _time_responses(
            plan, zeta, settings,
            progress_for(f'time response, zeta1 = {zeta:g}', 1 + 2 * len(SETTINGS)),
            lambda label, zeta=zeta: bag_path(f'zeta{zeta:g}_{label}'))
        walls += [off['wall_s']] + [r['wall_s'] for pair in runs.values() for r in pair]
        row = {'zeta1': zeta, 'identified': {k: ident[k] for k in (
                   'f1_hz', 'zeta1', 'h0_v_per_v', 'mode1_share_of_h0')},
               'model': drivers.model_figures(model),
               'voltage_bound': voltage_bound.bound(model, float(model.frequencies_hz[0]),
                                                    plan.amplitude_m_per_s2,
                                                    drivers.VOLTAGE_LIMIT_V)}
        predicted = {'paper': result['paper_figures'], 'tuned': result['figures']}
        for key in SETTINGS:
            switch, on = runs[key]
            row[key] = {**drivers.setting_figures(settings[key]),
                        'predicted': summary.documented(predicted[key]),
                        'measured': _measured(switch, off, on, plan)}
        notes.append(_saturation_note(zeta, row, plan.amplitude_m_per_s2))
        bound_note = _bound_note(zeta, row, plan.amplitude_m_per_s2)
        notes += [bound_note] if bound_note else []
        rows.append(row)
        drawn.append((zeta, model, plant, est, f_stop, settings, runs, off))
    figures = {'rows': rows, 'sample_rate_hz': plan.sample_rate_hz,
               'sweep_stop_hz': drawn[0][4],
               'disturbance_amplitude_m_per_s2': plan.amplitude_m_per_s2,
               'wall_s': float(sum(walls))}

    def draw(out):
        return [path for item in drawn for path in _draw(out, *item)]
    return figures, notes, draw


def _saturation_note(zeta, row, amplitude):
    """One line per damping level: where the actuator saturated (the measured fraction),
    else up to which base amplitude the loop stays linear."""
    limit = drivers.VOLTAGE_LIMIT_V
    saturated = [f'{SETTING_LABELS[k]} in {row[k]["measured"]["saturated_fraction"]:.1%} '
                 f'of the samples with PPF on (peak command '
                 f'{row[k]["measured"]["peak_command_v"]:.0f} V)'
                 for k in SETTINGS if row[k]['measured']['saturated_fraction'] > 0]
    if saturated:
        return (f'zeta1 = {zeta:g}, {amplitude:g} m/s^2: the actuator saturates at '
                f'{limit:g} V, {"; ".join(saturated)}: the loop is not linear there')
    linear = ' and '.join(f'{row[k]["measured"]["linear_limit_m_per_s2"]:.2g} m/s^2 '
                          f'({SETTING_LABELS[k]})' for k in SETTINGS)
    return (f'zeta1 = {zeta:g}, {amplitude:g} m/s^2: no sample saturated; the loop stays '
            f'linear up to {linear}')


def _bound_note(zeta, row, amplitude):
    """Where a setting saturated: what the voltage limit allows at all (the row's
    'voltage_bound') beside each setting's measured reduction; None where none did."""
    if not any(row[k]['measured']['saturated_fraction'] > 0 for k in SETTINGS):
        return None
    return f'zeta1 = {zeta:g}: ' + voltage_bound.note(
        row['voltage_bound'], amplitude, row['model']['f1_hz'],
        {SETTING_LABELS[k]: row[k]['measured']['amplitude_reduction_db'] for k in SETTINGS})


def _draw(out, zeta, model, plant, est, f_stop, settings, runs, off):
    predicted = model_only.plant_frf(model)
    models = {'H12 (m/V)': (predicted.frequencies_hz, predicted.h12),
              'H22 (V/V)': (predicted.frequencies_hz, predicted.h22)}
    estimates = {'H12 (m/V)': est['h12'].band(0.5, f_stop),
                 'H22 (V/V)': est['h22'].band(0.5, f_stop)}
    labelled = {f'{SETTING_LABELS[k]}: g {p.gain:.3g}, zeta_f {p.damping:.3g}, '
                f'f_f {p.frequency_hz:.3g} Hz': p for k, p in settings.items()}
    paths = [plots.frf_overlay(estimates, models, out, f'identify_zeta{zeta:g}.png'),
             plots.closed_loop_gains(plant, labelled, float(model.frequencies_hz[0]), out,
                                     f'tune_zeta{zeta:g}.png')]
    for key, (switch, on) in runs.items():
        label = SETTING_LABELS[key]
        paths.append(plots.time_response(
            {f'{label}: PPF on at the switch': switch, 'settling, PPF off': off,
             f'{label}: settling, PPF on': on}, out,
            f'time_response_zeta{zeta:g}_{label}.png', limit_v=drivers.VOLTAGE_LIMIT_V))
    return paths


def _cell(value, fmt):
    return '-' if value is None else format(value, fmt)


def table(figures):
    """The demo's short table (text): one column per damping level and setting."""
    columns = [(row, key) for row in figures['rows'] for key in SETTINGS]
    lines = [('', [f'zeta1 = {row["zeta1"]:g}' if key == SETTINGS[0] else ''
                   for row, key in columns]),
             ('', [SETTING_LABELS[key] for _, key in columns])]

    def add(label, get, fmt):
        lines.append((label, [_cell(get(row, key), fmt) for row, key in columns]))
    add('identified f1 [Hz]', lambda r, k: r['identified']['f1_hz'], '.2f')
    add('identified zeta1 [-]', lambda r, k: r['identified']['zeta1'], '.4f')
    add('identified H0 [V/V]', lambda r, k: r['identified']['h0_v_per_v'], '.3e')
    add('PPF g [-]', lambda r, k: r[k]['gain'], '.3f')
    add('PPF zeta_f [-]', lambda r, k: r[k]['filter_damping'], '.3f')
    add('PPF f_f [Hz]', lambda r, k: r[k]['filter_frequency_hz'], '.2f')
    add('tip amplitude off [um]', lambda r, k: r[k]['measured']['tip_amplitude_off_m'] * 1e6,
        '.2f')
    add('tip amplitude on [um]', lambda r, k: r[k]['measured']['tip_amplitude_on_m'] * 1e6,
        '.2f')
    add('reduction, time [dB]', lambda r, k: r[k]['measured']['amplitude_reduction_db'],
        '.2f')
    add('peak reduction, FRF [dB]', lambda r, k: r[k]['predicted']['peak_reduction_db'],
        '.2f')
    add('rise at 15 Hz, FRF [dB]', lambda r, k: r[k]['predicted']['lf_gain_change_db_15hz'],
        '+.2f')
    add('settling bound [um]', lambda r, k: r[k]['measured']['settling_bound_m'] * 1e6,
        '.2f')
    add('settling off [s]', lambda r, k: r[k]['measured']['settling_time_off_s'], '.3f')
    add('settling on [s]', lambda r, k: r[k]['measured']['settling_time_on_s'], '.3f')
    add('peak command [V]', lambda r, k: r[k]['measured']['peak_command_v'], '.1f')
    add('saturated [%]', lambda r, k: 100 * r[k]['measured']['saturated_fraction'], '.1f')
    width = max(len(label) for label, _ in lines) + 2
    return '\n'.join((label.ljust(width) + ''.join(c.rjust(12) for c in cells)).rstrip()
                     for label, cells in lines)
