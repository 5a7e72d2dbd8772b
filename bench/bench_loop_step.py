"""Per-sample cost of the rig loop (printed, never asserted): ``RigLoop.step`` and each of
its parts, in us per step, beside the machine floor (an empty Python function called in a
loop of the same count, measured in the same run), and the part of the step a deadline
measures (``RigLoop.to_write``: read to write). Target: a step under 25 us, a quarter of
the 100 us period at 10 kHz.

The loop is built from the values the shipped bag logged (as test/shearpiezo_ros/rig/
test_loop.py builds it); each part is then timed alone on fresh objects, fed the inputs it
saw in the loop's own run. Best of ``--repeat`` runs (default 3). ``--samples N`` (default
20000), ``--json`` prints one JSON object instead of the table.
"""
import argparse
import json
import pathlib
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / 'test' / 'shearpiezo_ros' / 'rig'))

from shearpiezo_ros.ppf import SwitchedPPF  # noqa: E402
from shearpiezo_ros.rig import loop as rig_loop  # noqa: E402
from shearpiezo_ros.rig.cores import Acquisition, Driver, Laser  # noqa: E402
from sim_node.loop_backend import SimulationBackend  # noqa: E402
from shipped_loop import SHIPPED, SIM_ADDED_SINCE, logged_values, open_bag  # noqa: E402

TARGET_US = 25.0


def _empty(*_args):
    """The floor: a call that does nothing."""


def _best_us(runs, samples, repeat):
    """{name: best time [us per sample]} of ``repeat`` rounds of every ``runs[name]()``
    (each builds afresh); round after round, so a burst of load spoils one round only."""
    best = dict.fromkeys(runs, float('inf'))
    for _ in range(repeat):
        for name, run in runs.items():
            best[name] = min(best[name], run() / samples / 1e3)
    return best


def _timed(call, arguments):
    """Time [ns] of ``call(*a)`` for each ``a`` of ``arguments``. The results are dropped,
    as the loop drops them: kept, they would be garbage collection's work."""
    start = time.perf_counter_ns()
    for a in arguments:
        call(*a)
    return time.perf_counter_ns() - start


def _to_write_ns(loop, rows):
    """Time [ns] of a period's way to its write (RigLoop.to_write) over ``rows``, each
    period finished (after_write) untimed, as the paced loop times its deadline."""
    clock, total = time.perf_counter_ns, 0
    for row in rows:
        start = clock()
        loop.to_write()
        total += clock() - start
        loop.after_write(row)
    return total


def measure(samples, repeat):
    """{part: us per step}, the floor and the whole step, as a dict."""
    bag = open_bag(SHIPPED)
    initial, _ = logged_values(bag)
    sim = {**SIM_ADDED_SINCE, **initial['sim_node']}
    rate_hz = sim['sample_rate_hz']
    values = {name: initial[name] for name in rig_loop.RIG_NODES}
    column = rig_loop.COLUMN

    def new_loop():
        return rig_loop.RigLoop(SimulationBackend(sim, rate_hz), values)

    # One run of the loop gives every part its inputs.
    rows = rig_loop.run(new_loop(), samples)

    def inputs(*names):
        columns = [rows[:, column[name]].tolist() for name in names]
        return list(zip(*columns))

    stamps = [(int(t),) for (t,) in inputs('stamp_ns')]
    nothing = [()] * samples

    def ticker_and_safety():
        ticker = Driver(values['actuator_driver'], _empty).ticker
        on_clock, on_command = ticker.on_clock, ticker.on_command

        def both(stamp_ns, command_v):
            on_clock(stamp_ns)
            on_command(stamp_ns, command_v)
        return both

    parts = {  # name: (the call, built afresh; its arguments, one tuple per sample)
        'backend.read': (lambda: SimulationBackend(sim, rate_hz).read, nothing),
        # each write settles the one before (the beam's advance): the pair, as a period has
        'backend.write+settle': (lambda: SimulationBackend(sim, rate_hz).write,
                                 inputs('applied_v')),
        'acquisition': (lambda: Acquisition(values['sensor_acquisition']).step,
                        inputs('sensor_charge_c')),
        'laser': (lambda: Laser(values['tip_laser']).measure,
                  [(t, z) for (t,), (z,) in zip(stamps, inputs('tip_displacement_m'))]),
        'ppf': (lambda: SwitchedPPF(values['ppf_controller']).step,
                inputs('sensor_voltage_v')),
        'ticker+safety': (ticker_and_safety,
                          [(t, c) for (t,), (c,) in zip(stamps, inputs('command_v'))]),
    }
    out = np.zeros((samples, len(rig_loop.COLUMNS)))
    runs = {'step': lambda: _timed(new_loop().step, [(row,) for row in out]),
            'to_write': lambda: _to_write_ns(new_loop(), out),
            'floor': lambda: _timed(_empty, stamps)}
    for name, (build, arguments) in parts.items():
        runs[name] = lambda build=build, arguments=arguments: _timed(build(), arguments)
    best = _best_us(runs, samples, repeat)
    result = {name: best[name] for name in parts}
    return {'samples': samples, 'repeat': repeat, 'parts_us': result,
            'sum_of_parts_us': sum(result.values()), 'step_us': best['step'],
            'to_write_us': best['to_write'],
            'floor_us': best['floor'], 'target_us': TARGET_US}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--samples', type=int, default=20000)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--json', action='store_true')
    args = parser.parse_args(argv)
    if args.samples < 1 or args.repeat < 1:
        parser.error('--samples and --repeat must be >= 1')
    result = measure(args.samples, args.repeat)
    if args.json:
        print(json.dumps(result))
        return
    floor = result['floor_us']
    print(f'{"part":<20s} {"us/step":>8s} {"floors":>7s}')
    for name, us in result['parts_us'].items():
        print(f'{name:<20s} {us:8.2f} {us / floor:7.1f}')
    print(f'{"sum of parts":<20s} {result["sum_of_parts_us"]:8.2f}')
    print(f'{"RigLoop.step":<20s} {result["step_us"]:8.2f} {result["step_us"] / floor:7.1f}'
          f'   (target < {TARGET_US:g} us)')
    print(f'{"  of it to_write":<20s} {result["to_write_us"]:8.2f} '
          f'{result["to_write_us"] / floor:7.1f}   (read to write: what a deadline measures)')
    print(f'{"floor (empty call)":<20s} {floor:6.3f}   best of {result["repeat"]}, '
          f'{result["samples"]} samples')


if __name__ == '__main__':
    main()
