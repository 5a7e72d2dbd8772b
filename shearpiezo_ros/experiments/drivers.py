"""One driver per experiment: run it on the graph (or the model only), return its figures.

Each driver returns ``(figures, notes, plots)``: figures under the summary's documented keys,
lines a reader must see, and a function that writes the PNGs into a directory. The graph
runs go through :mod:`shearpiezo_ros.experiments.graph` (imported only when a graph is run,
so ``--model-only`` needs no ROS).
"""
import math
import os

import numpy as np

from shearpiezo_ros.experiments import (closed_loop, frf, identify, model_only, outputs,
                                        plots, real_time, summary, time_response, tuner,
                                        voltage_bound)
from shearpiezo_ros.experiments.frf import PlantFrf

SLEW_RATE_V_PER_S = 1e5          # the driver's default slew limit (config/sim_rig.yaml)
VOLTAGE_LIMIT_V = model_only.VOLTAGE_LIMIT_V
ADC_STEP_V = 2 * 10.0 / 2 ** 12  # sensor_acquisition's 12-bit ADC over +-10 V
INJECTION_V = 100.0              # actuator chirp added to the PPF command (gains: V_s/V_a)
# Base amplitude of the gains chirp: the linear PPF command at the largest g peaks at this
# fraction of the voltage limit (quantisation of V_s matters less the larger the signal).
BASE_COMMAND_SHARE = 0.8


def _graph():
    from shearpiezo_ros.experiments import graph
    return graph


def on_loop(opts):
    """``Run.on_loop`` of the command-line options: the graph (False), the loop as fast as
    it goes (True) or paced to the sample rate (``--real-time``)."""
    return real_time.REAL_TIME if opts.real_time else opts.loop


def _topics():
    from shearpiezo_ros import topics
    return topics


class Progress:
    """Fractions of one run mapped onto the whole experiment's ``total`` runs."""

    def __init__(self, report, total):
        self.report, self.total, self.done = report, total, 0

    def run(self):
        offset = self.done
        self.done += 1
        return lambda fraction: self.report((offset + fraction) / self.total)


def bag_path(opts, label):
    """Where a run's bag goes (an :class:`~shearpiezo_ros.experiments.outputs.BagOut`):
    ``bag_<label>`` in the experiment's output directory, compressed as its options say."""
    return outputs.BagOut(os.path.join(opts.out, f'bag_{label}'), opts.chunk_compression)


def _series(rec, spec, topic):
    return _graph().samples(rec, topic, spec.sample_rate_hz, spec.duration_s)


# -- identify ---------------------------------------------------------------------------
def identify_run(sample_rate_hz, zeta1, amplitude_v, period_s, periods, progress, bag=None,
                 on_loop=False):
    """Actuator chirp (``periods`` x ``period_s``), then a base chirp and its decay (2
    periods), in one graph run (its bag at ``bag``, if given). Returns the identified
    PlantFrf on the 1/period grid, the H12/H22 estimates, the sweep's stop frequency and
    its note, and the wall time."""
    graph, topics = _graph(), _topics()
    f_stop, note = frf.sweep_stop_hz(1000.0, sample_rate_hz)
    u = identify.actuator_chirp(sample_rate_hz, period_s, amplitude_v, f_stop, periods,
                                SLEW_RATE_V_PER_S)
    n = int(round(period_s * sample_rate_hz))
    base_start = periods * n
    spec = graph.Run(duration_s=(periods + 2) * n / sample_rate_hz,
                     sample_rate_hz=sample_rate_hz, zeta1=zeta1, excitation_v=u,
                     disturbance={'mode': 'chirp', 'sweep': 'log', 'f0_hz': 1.0,
                                  'f1_hz': f_stop, 'amplitude_m_per_s2': 1.0,
                                  'duration_s': period_s,
                                  'start_s': base_start / sample_rate_hz}, bag=bag,
                     on_loop=on_loop)
    rec = graph.run(spec, progress)
    applied, sensor, tip, base = (_series(rec, spec, t) for t in (
        topics.ACTUATOR_APPLIED, topics.SENSOR_VOLTAGE, topics.TIP_LASER,
        topics.BASE_ACCELERATION))
    est = identify.estimate(applied[:base_start], sensor[:base_start], tip[:base_start],
                            sample_rate_hz, n)
    window = slice(base_start, base_start + 2 * n)
    # The record holds 2 periods: every other bin of its DFT is the 1/period grid.
    h11 = identify.transient_frf(base[window], tip[window], sample_rate_hz).response[::2]
    h21 = identify.transient_frf(base[window], sensor[window], sample_rate_hz).response[::2]
    f = est['h12'].frequencies_hz
    plant = PlantFrf(f, h11[:f.size], est['h12'].response, h21[:f.size], est['h22'].response)
    return plant, est, f_stop, note, rec['wall_s']


def model_figures(model):
    """The model's own f1, zeta1, H0 and mode 1's share of H0 (summary keys)."""
    return {'f1_hz': float(model.frequencies_hz[0]), 'zeta1': float(model.damping_ratios[0]),
            'h0_v_per_v': float(model.h0_v_per_v),
            'mode1_share_of_h0': float(model.mode1_share_of_h0)}


def _ident_figures(fig):
    p = fig['proposed']
    return {**{k: fig[k] for k in ('f1_hz', 'zeta1', 'f1_half_power_hz', 'zeta1_half_power',
                                   'h0_v_per_v', 'mode1_share_of_h0')},
            'proposed': {'gain': p.gain, 'filter_damping': p.damping,
                         'filter_frequency_hz': p.frequency_hz, 'h0_v_per_v': p.h0}}


def quantisation_note(h0_v_per_v, amplitude_v):
    """How many ADC steps V_s spans at the H0 plateau for an actuator chirp of
    ``amplitude_v``: few steps, and H0 carries the sensor's quantisation."""
    steps = abs(h0_v_per_v) * amplitude_v / ADC_STEP_V
    return (f'V_s at the H0 plateau is {steps:.1f} ADC steps (12 bits, +-10 V): H0 '
            'carries the quantisation of the sensor')


def run_identify(opts, report):
    model = model_only.load(zeta1=opts.zeta1)
    corner = model_only.corner_hz(model)
    model_plant = model_only.plant_frf(model)
    predicted = _ident_figures(model_only.identify(model_plant, corner))
    figures = {'predicted': predicted}
    notes = []
    if opts.model_only:
        return figures, notes, lambda out: []
    plant, est, f_stop, note, wall = identify_run(opts.sample_rate, opts.zeta1,
                                                  opts.amplitude, opts.period, opts.periods,
                                                  Progress(report, 1).run(),
                                                  bag_path(opts, 'identify'), on_loop(opts))
    notes += [note] if note else []
    measured = _ident_figures(identify.figures(plant.frequencies_hz, plant.h12, plant.h22,
                                               corner))
    coherence = est['h22'].band(2 * corner, 0.8 * measured['f1_hz']).coherence
    figures.update(measured, sweep_stop_hz=f_stop, wall_s=wall,
                   model=model_figures(model),
                   coherence_min=float(coherence.min()) if coherence.size else None)
    notes.append(quantisation_note(measured['h0_v_per_v'], opts.amplitude))

    def draw(out):
        models = {'H12 (m/V)': (model_plant.frequencies_hz, model_plant.h12),
                  'H22 (V/V)': (model_plant.frequencies_hz, model_plant.h22)}
        return [plots.frf_overlay({'H12 (m/V)': est['h12'].band(0.5, f_stop),
                                   'H22 (V/V)': est['h22'].band(0.5, f_stop)}, models, out)]
    return figures, notes, draw


# -- gains ------------------------------------------------------------------------------
def _peak_figures(f, open_tip, closed_tip, open_sensor, closed_sensor, f1):
    return {'peak_reduction_db': closed_loop.peak_reduction_db(f, open_tip, closed_tip, f1),
            'lf_gain_change_db_15hz': closed_loop.gain_change_db(f, open_tip, closed_tip),
            'sensor_peak_reduction_db': closed_loop.peak_reduction_db(f, open_sensor,
                                                                      closed_sensor, f1),
            'sensor_lf_gain_change_db_15hz': closed_loop.gain_change_db(f, open_sensor,
                                                                        closed_sensor)}


def closed_loop_run(sample_rate_hz, zeta1, ppf, base_amplitude, period_s, inject_v, progress,
                    before_start=None, bag=None, on_loop=False):
    """Base log chirp (one period, then one of decay), then, if ``inject_v``, an actuator
    chirp added to the PPF command (one period and one of decay). Returns the transient
    FRFs z2/z1'' and V_s/r on a 4x zero-padded grid (V_s/r None without injection),
    the recording's largest |actuator command| and the wall time."""
    graph, topics = _graph(), _topics()
    n = int(round(period_s * sample_rate_hz))
    f_stop = frf.sweep_stop_hz(1000.0, sample_rate_hz)[0]
    phases = 4 if inject_v else 2
    r = np.zeros(phases * n)
    if inject_v:
        r[2 * n:3 * n] = identify.actuator_chirp(sample_rate_hz, period_s, inject_v, f_stop, 1,
                                                 SLEW_RATE_V_PER_S)
    spec = graph.Run(duration_s=phases * n / sample_rate_hz, sample_rate_hz=sample_rate_hz,
                     zeta1=zeta1, excitation_v=r, ppf=ppf, before_start=before_start,
                     disturbance={'mode': 'chirp', 'sweep': 'log', 'f0_hz': 1.0,
                                  'f1_hz': f_stop, 'amplitude_m_per_s2': base_amplitude,
                                  'duration_s': period_s}, bag=bag, on_loop=on_loop)
    rec = graph.run(spec, progress)
    base, tip, sensor, command = (_series(rec, spec, t) for t in (
        topics.BASE_ACCELERATION, topics.TIP_LASER, topics.SENSOR_VOLTAGE,
        topics.ACTUATOR_COMMAND))
    first, second = slice(0, 2 * n), slice(2 * n, 4 * n)
    tip_frf = identify.transient_frf(base[first], tip[first], sample_rate_hz, 8 * n)
    sensor_frf = (identify.transient_frf(r[second], sensor[second], sample_rate_hz, 8 * n)
                  if inject_v else None)
    return tip_frf, sensor_frf, time_response.peak_abs(command), rec['wall_s']


def _ppf(params, enabled=True):
    return {'enabled': enabled, 'gain': float(params.gain), 'damping': float(params.damping),
            'frequency_hz': float(params.frequency_hz), 'h0': float(params.h0)}


def _base_amplitude(model, settings, sample_rate_hz, period_s):
    """The base chirp amplitude [m/s^2], at most 1, that keeps the linear command of every
    PPF setting at BASE_COMMAND_SHARE of the voltage limit (the model sets only this
    excitation level, never a figure)."""
    f_stop = frf.sweep_stop_hz(1000.0, sample_rate_hz)[0]
    peak = max(model_only.chirp_command_peak(model, p, sample_rate_hz, period_s, f_stop)
               for p in settings)
    return min(1.0, BASE_COMMAND_SHARE * VOLTAGE_LIMIT_V / peak) if peak > 0 else 1.0


def run_gains(opts, report):
    zetas = [opts.zeta1] if opts.zeta1 is not None else [model_only.RIG_ZETA1,
                                                         model_only.LOW_ZETA1]
    gains = sorted(set(opts.gains) | ({0.0} if not opts.model_only else set()))
    progress = Progress(report, len(zetas) * len(gains))
    rows, notes, plants, walls = [], [], {}, []
    for zeta in zetas:
        model = model_only.load(zeta1=zeta)
        f1 = float(model.frequencies_hz[0])
        predicted = model_only.gains_table(model, opts.gains)
        plants[zeta] = model_only.plant_frf(model)
        measured = {}
        amplitude = _base_amplitude(
            model, [identify.paper_setting(f1, model.h0_v_per_v, max(max(opts.gains), 1e-3))],
            opts.sample_rate, opts.period)
        if not opts.model_only:
            curves = {}
            for g in gains:
                params = identify.paper_setting(f1, model.h0_v_per_v, g)
                curves[g] = closed_loop_run(opts.sample_rate, zeta, _ppf(params, g > 0),
                                            amplitude, opts.period, INJECTION_V,
                                            progress.run(),
                                            bag=bag_path(opts, f'zeta{zeta:g}_g{g:g}'),
                                            on_loop=on_loop(opts))
                walls.append(curves[g][3])
            steps = abs(closed_loop.band_peak(plants[zeta].frequencies_hz, plants[zeta].h22,
                                              f1)[0]) * INJECTION_V / ADC_STEP_V
            notes.append(f'zeta1 = {zeta:g}: V_s/V_a is measured with a {INJECTION_V:g} V '
                         f'chirp; V_s peaks at {steps:.1f} ADC steps, so its figures carry '
                         'the quantisation of the sensor')
            open_tip, open_sensor = curves[0.0][0], curves[0.0][1]
            f = open_tip.frequencies_hz
            for g in opts.gains:
                tip, sensor, peak_v, _ = curves[g]
                measured[g] = {**_peak_figures(f, open_tip.response, tip.response,
                                               open_sensor.response, sensor.response, f1),
                               'peak_command_v': peak_v}
                if peak_v >= VOLTAGE_LIMIT_V * (1 - 1e-9):
                    notes.append(f'zeta1 = {zeta:g}, g = {g:g}: the actuator saturates')
        for row in predicted:
            out = {'gain': row['gain'], 'zeta1': zeta,
                   'disturbance_amplitude_m_per_s2': amplitude,
                   'predicted': summary.documented(row)}
            if row['gain'] in measured:
                out['measured'] = measured[row['gain']]
            rows.append(out)
    figures = {'rows': rows}
    if walls:
        figures['wall_s'] = float(sum(walls))

    def draw(out):
        paths = []
        for zeta in zetas:
            mine = [r for r in rows if r['zeta1'] == zeta]
            f1 = float(model_only.load(zeta1=zeta).frequencies_hz[0])
            model = model_only.load(zeta1=zeta)
            settings = {f'g = {g:g}': identify.paper_setting(f1, model.h0_v_per_v, g)
                        for g in opts.gains if g > 0}
            margins = {f'g = {r["gain"]:g}: GM {r["predicted"]["gain_margin_db"]:.1f} dB, '
                       f'modulus margin {r["predicted"]["modulus_margin"]:.2f}':
                       identify.paper_setting(f1, model.h0_v_per_v, r['gain'])
                       for r in mine if r['gain'] > 0}
            paths += [plots.gains_table(mine, out, f'gains_table_zeta{zeta:g}.png'),
                      plots.closed_loop_gains(plants[zeta], settings, f1, out,
                                              f'gains_zeta{zeta:g}.png'),
                      plots.nyquist(plants[zeta], margins, out, f'nyquist_zeta{zeta:g}.png')]
        return paths
    return figures, notes, draw


# -- time response ----------------------------------------------------------------------
# The three runs of the time response (:func:`time_response.figures`): base sine at f1
# throughout with PPF switched on at the event; the sine stopping at the event with PPF off;
# and with PPF on throughout.
TIME_RESPONSE_RUNS = ('switch', 'settle_off', 'settle_on')


def time_response_run(kind, sample_rate_hz, zeta1, params, amplitude, event_s, duration_s,
                      progress, bag=None, on_loop=False):
    """One run of :data:`TIME_RESPONSE_RUNS` on the graph (its bag at ``bag``, if given),
    as a dict of per-sample arrays: 'time_s', 'tip_m', 'command_v', 'applied_v', and
    'wall_s'."""
    graph, topics = _graph(), _topics()
    stop_s, enabled, switches = {'switch': (0.0, False, ((event_s, {'enabled': True}),)),
                                 'settle_off': (event_s, False, ()),
                                 'settle_on': (event_s, True, ())}[kind]
    spec = graph.Run(duration_s=duration_s, sample_rate_hz=sample_rate_hz, zeta1=zeta1,
                     disturbance={'mode': 'sine', 'amplitude_m_per_s2': amplitude,
                                  'frequency_hz': 0.0, 'stop_s': stop_s},
                     ppf=_ppf(params, enabled), switches=switches, bag=bag, on_loop=on_loop)
    rec = graph.run(spec, progress)
    n = int(math.floor(duration_s * sample_rate_hz))
    return {'time_s': np.arange(n) / sample_rate_hz,
            'tip_m': _series(rec, spec, topics.TIP_LASER),
            'command_v': _series(rec, spec, topics.ACTUATOR_COMMAND),
            'applied_v': _series(rec, spec, topics.ACTUATOR_APPLIED),
            'wall_s': rec['wall_s']}


def time_response_runs(sample_rate_hz, zeta1, params, amplitude, event_s, duration_s,
                       progress, bags=None, on_loop=False):
    """The three runs of :data:`TIME_RESPONSE_RUNS`, in that order; ``bags(kind)`` names
    each run's bag (None: scratch bags)."""
    return [time_response_run(kind, sample_rate_hz, zeta1, params, amplitude, event_s,
                              duration_s, progress.run(), bags(kind) if bags else None,
                              on_loop)
            for kind in TIME_RESPONSE_RUNS]


def run_time_response(opts, report):
    zeta = model_only.RIG_ZETA1 if opts.zeta1 is None else opts.zeta1
    model = model_only.load(zeta1=zeta)
    pred = model_only.time_response_figures(model, opts.gain, opts.amplitude,
                                            opts.sample_rate, opts.switch_at, opts.duration)
    bound = voltage_bound.bound(model, pred['f1_hz'], opts.amplitude, VOLTAGE_LIMIT_V)
    figures = {'zeta1': zeta, 'f1_hz': pred['f1_hz'],  # the settings hold gain and amplitude
               'predicted': pred['predicted'], 'saturating': pred['saturating'],
               'linear_limit_m_per_s2': pred['linear_limit_m_per_s2'], 'voltage_bound': bound}
    notes = []
    runs = None
    if not opts.model_only:
        params = identify.paper_setting(pred['f1_hz'], model.h0_v_per_v, opts.gain)
        runs = time_response_runs(opts.sample_rate, zeta, params, opts.amplitude,
                                  opts.switch_at, opts.duration, Progress(report, 3),
                                  lambda kind: bag_path(opts, kind), on_loop(opts))
        figures['measured'] = time_response.figures(*runs, opts.switch_at, opts.duration,
                                                    VOLTAGE_LIMIT_V)
        figures['wall_s'] = float(sum(r['wall_s'] for r in runs))
    seen = figures.get('measured', pred['saturating'])
    if seen['saturated_fraction'] > 0:
        notes.append(f'the actuator saturates ({seen["saturated_fraction"]:.1%} of the '
                     f'samples at {VOLTAGE_LIMIT_V:g} V): the loop is linear only up to '
                     f'{pred["linear_limit_m_per_s2"]:.3g} m/s^2')
        # The graph and the loop compute the same samples: one label for both.
        where = 'the model with the 200 V limit' if runs is None else 'on the simulated rig'
        notes.append(voltage_bound.note(bound, opts.amplitude, pred['f1_hz'],
                                        {where: seen['amplitude_reduction_db']}))
    else:
        notes.append(f'no saturation; the loop stays linear up to '
                     f'{pred["linear_limit_m_per_s2"]:.3g} m/s^2 of base amplitude')

    def draw(out):
        if runs is None:
            return []
        labels = ('PPF on at the switch', 'settling, PPF off', 'settling, PPF on')
        return [plots.time_response(dict(zip(labels, runs)), out, limit_v=VOLTAGE_LIMIT_V)]
    return figures, notes, draw


# -- tune -------------------------------------------------------------------------------
def setting_figures(params):
    """A PPF setting under the summary's keys."""
    return {'gain': params.gain, 'filter_damping': params.damping,
            'filter_frequency_hz': params.frequency_hz, 'h0_v_per_v': params.h0}


def _apply_and_read_back(params, readback):
    """A before_start hook: set ``params`` on ppf_controller through its parameter
    services, then read them back into ``readback``."""
    from shearpiezo_ros.param_client import ParameterClient

    def hook(node):
        with ParameterClient('ppf_controller', node=node) as client:
            for name, value in _ppf(params).items():
                ok, reason = client.set(name, value)
                if not ok:
                    raise ValueError(f'ppf_controller refused {name} = {value}: {reason}')
            readback.update({name: client.get(name) for name in _ppf(params)})
    return hook


def run_tune(opts, report):
    zeta = model_only.RIG_ZETA1 if opts.zeta1 is None else opts.zeta1
    model = model_only.load(zeta1=zeta)
    corner = model_only.corner_hz(model)
    progress = Progress(report, 4)
    notes, walls = [], []
    if opts.model_only:
        plant = model_only.plant_frf(model)
        ident = model_only.identify(plant, corner)
    else:
        plant, _, _, note, wall = identify_run(opts.sample_rate, zeta, opts.amplitude,
                                               opts.period, opts.periods, progress.run(),
                                               bag_path(opts, 'identify'), on_loop(opts))
        walls.append(wall)
        notes += [note] if note else []
        ident = identify.figures(plant.frequencies_hz, plant.h12, plant.h22, corner)
    result = tuner.tune(plant, ident['f1_hz'], ident['h0_v_per_v'])
    tuned, paper = result['params'], result['paper_params']
    figures = {'f1_hz': ident['f1_hz'], 'zeta1': ident['zeta1'],
               'h0_v_per_v': ident['h0_v_per_v'],
               'tuned': {**setting_figures(tuned),
                         'predicted': summary.documented(result['figures'])},
               'paper': {**setting_figures(paper),
                         'predicted': summary.documented(result['paper_figures'])}}
    if not opts.model_only:
        f1 = ident['f1_hz']
        # The open loop on the same grid and base chirp as the verification runs.
        amplitude = _base_amplitude(model, [tuned, paper], opts.sample_rate, opts.period)
        figures['disturbance_amplitude_m_per_s2'] = amplitude
        open_tip, _, _, wall = closed_loop_run(opts.sample_rate, zeta, {}, amplitude,
                                               opts.period, 0.0, progress.run(),
                                               bag=bag_path(opts, 'open_loop'),
                                               on_loop=on_loop(opts))
        walls.append(wall)
        f = open_tip.frequencies_hz
        for key, params in (('tuned', tuned), ('paper', paper)):
            readback = {}
            tip, _, peak_v, wall = closed_loop_run(
                opts.sample_rate, zeta, {}, amplitude, opts.period, 0.0, progress.run(),
                before_start=_apply_and_read_back(params, readback),
                bag=bag_path(opts, key), on_loop=on_loop(opts))
            walls.append(wall)
            figures[key]['measured'] = {
                'peak_reduction_db': closed_loop.peak_reduction_db(f, open_tip.response,
                                                                   tip.response, f1),
                'lf_gain_change_db_15hz': closed_loop.gain_change_db(f, open_tip.response,
                                                                     tip.response),
                'peak_command_v': peak_v}
            if peak_v >= VOLTAGE_LIMIT_V * (1 - 1e-9):
                notes.append(f'{key}: the actuator saturates during the verification chirp')
            figures[key]['applied'] = readback
        figures['wall_s'] = float(sum(walls))

    def draw(out):
        settings = {'tuned': tuned, 'paper': paper}
        return [plots.closed_loop_gains(plant, settings, ident['f1_hz'], out, 'tune.png'),
                plots.nyquist(plant, settings, out, 'tune_nyquist.png')]
    return figures, notes, draw


DRIVERS = {'identify': run_identify, 'gains': run_gains, 'time-response': run_time_response,
           'tune': run_tune}
