"""Timings of the beam model (printed, never asserted): build + modes + reduction of the
default (calibrated) model, target < 2 s; EMCC sweep over 40 positions on 2 cores, < 20 s.
``--quick`` (or BENCH_QUICK=1): 4 positions, a smoke run; the targets are then scaled."""
import os
import pathlib
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sim_node.model import config, emcc, reduce  # noqa: E402


def _timed(label, func, target_s):
    t0 = time.perf_counter()
    out = func()
    dt = time.perf_counter() - t0
    print(f'{label:<46s} {dt:7.3f} s  (target < {target_s:g} s, {dt / target_s:.0%} of it)')
    return out


def main():
    path = ROOT / 'config' / 'beam_calibrated.yaml'
    cfg = config.load(path)
    quick = '--quick' in sys.argv[1:] or bool(os.environ.get('BENCH_QUICK'))
    n = 4 if quick else 40
    _timed('build + modes + reduce (calibrated, default)', lambda: reduce.reduce(cfg), 2.0)
    _timed(f'EMCC sweep, {n} positions, 2 workers', lambda: emcc.sweep(
        cfg, emcc.default_positions(cfg, n), 3, workers=2, progress=False), 20.0 * n / 40)
    _timed(f'EMCC sweep, {n} positions, 1 process', lambda: emcc.sweep(
        cfg, emcc.default_positions(cfg, n), 3, workers=1, progress=False), 20.0 * n / 40)


if __name__ == '__main__':
    main()
