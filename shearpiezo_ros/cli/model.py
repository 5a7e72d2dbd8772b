"""``shearpiezo model <sub>``: the beam FE model (thin shell over sim_node.model).

Subcommands: modes, shear-strain, emcc, frf, reduce, calibrate. Common options: --config
(default: the calibrated config; calibrate defaults to the printed beam.yaml), --json (JSON on
stdout, SI units), --plot DIR (PNGs).
"""
import argparse
import json
import pathlib
import sys

from shearpiezo_ros.paths import config_path

CALIBRATED = 'beam_calibrated.yaml'
PRINTED = 'beam.yaml'


def register(subparsers):
    """Add the ``model`` command and its subcommands to the top-level subparsers."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--config', type=pathlib.Path, default=None,
                        help=f'beam YAML (default: {CALIBRATED} from the package config dir)')
    common.add_argument('--json', action='store_true', help='print JSON (SI units) on stdout')
    common.add_argument('--plot', metavar='DIR', type=pathlib.Path, help='write PNGs to DIR')
    parser = subparsers.add_parser('model', help='sandwich-beam FE model')
    sub = parser.add_subparsers(dest='model_command', required=True)

    p = sub.add_parser('modes', parents=[common], help='natural frequencies and mode shapes')
    p.add_argument('--n-modes', type=int, default=6)
    p.set_defaults(func=_modes)
    p = sub.add_parser('shear-strain', parents=[common], help='core modal shear strain')
    p.add_argument('--n-modes', type=int, default=3)
    p.add_argument('--reference-mode', type=int, default=3)
    p.set_defaults(func=_shear_strain)
    p = sub.add_parser('emcc', parents=[common], help='coupling K_i^2 against actuator position')
    p.add_argument('--n-modes', type=int, default=3)
    p.add_argument('--positions', type=int, default=40)
    p.add_argument('--workers', type=int, default=2)
    p.set_defaults(func=_emcc)
    p = sub.add_parser('frf', parents=[common], help='MIMO FRF, full and reduced')
    p.add_argument('--fmin', type=float, default=1.0, help='Hz')
    p.add_argument('--fmax', type=float, default=1000.0, help='Hz')
    p.add_argument('--points', type=int, default=400)
    p.add_argument('--n-modes', type=int, default=None, help='modes of the reduced model')
    p.set_defaults(func=_frf)
    p = sub.add_parser('reduce', parents=[common], help='write the reduced model (.npz)')
    p.add_argument('--n-modes', type=int, default=None)
    p.add_argument('--output', type=pathlib.Path, default=None,
                   help='default: beam_model.npz next to the config')
    p.set_defaults(func=_reduce)
    p = sub.add_parser('calibrate', parents=[common], help='fit parameters to modal data')
    p.add_argument('--fit', action='append', metavar='KEY:LO:HI',
                   help='parameter to fit with bounds (default core.foam.shear_modulus_pa:1e4:1e8)')
    p.add_argument('--target', action='append', metavar='MODE=HZ',
                   help='target frequency (default 1=29.5)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='adopt a value before fitting (recorded as adopted, not fitted)')
    p.add_argument('--zeta', type=str, default=None,
                   help='comma-separated modal damping ratios for the calibrated config')
    p.add_argument('--output', type=pathlib.Path, default=None,
                   help=f'default: {CALIBRATED} next to the config')
    p.set_defaults(func=_calibrate)


def _load(args, default=CALIBRATED):
    from sim_node.model import config
    return config.load(args.config or config_path(default))


def _emit(args, data, text):
    from sim_node.model import report
    if args.json:
        json.dump(report.to_json(data), sys.stdout)
        sys.stdout.write('\n')
    else:
        print(text)


def _run(func):
    """Turn ValueError/FileNotFoundError into a message on stderr and exit code 2."""
    def wrapped(args):
        try:
            return func(args)
        except (ValueError, FileNotFoundError) as exc:
            print(f'shearpiezo model: error: {exc}', file=sys.stderr)
            return 2
    wrapped.__doc__ = func.__doc__
    return wrapped


def _fmt(values, unit=''):
    return ', '.join(f'{v:.4g}{unit}' for v in values)


@_run
def _modes(args):
    from sim_node.model import plots, report
    rep = report.modes_report(_load(args), args.n_modes)
    if args.plot:
        plots.mode_shapes(rep, args.plot)
    _emit(args, rep, f"frequencies: {_fmt(rep['frequencies_hz'], ' Hz')}")
    return 0


@_run
def _shear_strain(args):
    from sim_node.model import plots, report
    rep = report.shear_strain_report(_load(args), args.n_modes, args.reference_mode)
    if args.plot:
        plots.shear_strain(rep, args.plot)
    text = '\n'.join(f'mode {m}: max |S| at x = {x * 1e3:.1f} mm'
                     for m, x in rep['x_max_m'].items())
    _emit(args, rep, text)
    return 0


@_run
def _emcc(args):
    from sim_node.model import plots, report
    rep = report.emcc_report(_load(args), args.n_modes, args.positions, args.workers)
    if args.plot:
        plots.emcc(rep, args.plot)
    text = '\n'.join(f"mode {m}: max K^2 = {max(rep['k2'][m]):.3g} at x = {x * 1e3:.1f} mm; "
                     f"configured K^2 = {rep['configured_k2'][m]:.3g}"
                     for m, x in rep['x_max_m'].items())
    _emit(args, rep, text)
    return 0


@_run
def _frf(args):
    from sim_node.model import plots, reduce, report
    n = args.n_modes or reduce.DEFAULT_N_MODES
    rep = report.frf_report(_load(args), args.fmin, args.fmax, args.points, n)
    if args.plot:
        plots.bode(rep, args.plot)
    err = rep['reduction_error']
    text = (f"H0 = {rep['h0_v_per_v']:.4g} V/V (static H22, V_s = -Q/C_f), mode 1 share "
            f"{rep['mode1_share_of_h0']:.3f}\n" + '\n'.join(
                f"{k}: reduced vs full max error {v['max_rel_to_peak']:.2e} of peak"
                for k, v in err.items()))
    _emit(args, rep, text)
    return 0


@_run
def _reduce(args):
    from sim_node.model import config, model_file, reduce, report
    cfg_file = args.config or config_path(CALIBRATED)
    cfg = config.load(cfg_file)
    rm = reduce.reduce(cfg, args.n_modes or reduce.DEFAULT_N_MODES)
    out = args.output or pathlib.Path(cfg_file).parent / 'beam_model.npz'
    model_file.save_reduced_model(out, rm)
    rep = report.reduce_report(rm, cfg, out)
    _emit(args, rep, f"wrote {out}: {rm.n_modes} modes at {_fmt(rm.frequencies_hz, ' Hz')}, "
          f"H0 = {rm.h0_v_per_v:.4g} V/V")
    return 0


def _parse_fit(spec):
    try:
        key, lo, hi = spec.split(':')
        return key, float(lo), float(hi)
    except ValueError:
        raise ValueError(f'--fit expects KEY:LO:HI, got {spec!r}') from None


def _parse_pair(spec, option, convert):
    key, sep, value = spec.partition('=')
    if not sep:
        raise ValueError(f'{option} expects KEY=VALUE, got {spec!r}')
    try:
        return convert(key), float(value)
    except ValueError:
        raise ValueError(f'{option}: bad value in {spec!r}') from None


@_run
def _calibrate(args):
    """Fit, then write the calibrated config (no plots)."""
    import yaml
    from sim_node.model import calibrate, config
    src = args.config or config_path(PRINTED)
    text = pathlib.Path(src).read_text()
    data = yaml.safe_load(text)
    adopted = dict(_parse_pair(s, '--set', str) for s in args.set)
    for key, value in adopted.items():
        calibrate.set_dotted(data, key, value)
    if args.zeta:
        zeta = [float(z) for z in args.zeta.split(',')]
        data['damping'] = {'modal_damping_ratios': zeta}
        adopted['damping.modal_damping_ratios'] = zeta
    fit = [_parse_fit(s) for s in (args.fit or ['core.foam.shear_modulus_pa:1e4:1e8'])]
    targets = dict(_parse_pair(s, '--target', int) for s in (args.target or ['1=29.5']))
    fitted, result = calibrate.calibrate(data, fit, targets, name=pathlib.Path(src).name)
    out = args.output or pathlib.Path(src).parent / CALIBRATED
    header = ('Calibrated sandwich-beam config, written by `shearpiezo model calibrate`.\n'
              f'Started from {pathlib.Path(src).name}; see the calibration block at the end for\n'
              'what was adopted, what was fitted, the targets and the residual.')
    if args.zeta:
        header += ('\nDamping: zeta_1 is the rig value (half-power bandwidth); the later\n'
                   'modal damping ratios are assumptions (no measurement), the last one\n'
                   'applying to all higher modes.')
    calibrate.write_calibrated(out, fitted, result, pathlib.Path(src).name,
                               config.loads(text).source_sha256, adopted, header)
    lines = [f"{k}: {v['initial']:.4g} -> {v['fitted']:.4g}"
             for k, v in result['parameters'].items()]
    lines.append(f"model {result['model_hz']} Hz for targets {result['targets_hz']} Hz, "
                 f"rms relative residual {result['rms_relative_residual']:.2e}; wrote {out}")
    _emit(args, dict(result, output=str(out)), '\n'.join(lines))
    return 0
