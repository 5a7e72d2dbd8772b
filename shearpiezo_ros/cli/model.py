"""``shearpiezo model <sub>``: the beam FE model (thin shell over sim_node.model).

Subcommands: modes, shear-strain, emcc, frf, reduce, calibrate. Common options: --config
(default: the calibrated config; calibrate defaults to the printed beam.yaml), --json (JSON on
stdout, SI units); the analyses also take --plot DIR (PNGs).

Bad input of any kind is one line on stderr naming the option, field or file, and exit code 2
(1: a calibration that misses its targets); nothing is written then. ``reduce`` and ``calibrate`` write atomically and never overwrite the
package's installed config unless ``--output`` names it.
"""
import argparse
import json
import math
import os
import pathlib
import sys

from shearpiezo_ros import paths

CALIBRATED = 'beam_calibrated.yaml'
PRINTED = 'beam.yaml'
MODEL = 'beam_model.npz'
DEFAULT_N_MODES = 5   # sim_node.model.reduce.DEFAULT_N_MODES, not imported: numpy/scipy cost
MAX_POINTS = 10000    # the full FRF holds points x modes complex values
MAX_HZ = 1e6          # far above the beam model's range; keeps (2 pi f)^2 finite
FIT_MISSED = 1        # exit code of a calibration that misses its targets


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (no usage block) and exit code 2."""

    def error(self, message):
        self.exit(2, f'{self.prog}: error: {message} (see --help)\n')


def _int_at_least(lo):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < lo:
            raise argparse.ArgumentTypeError(f'must be an integer >= {lo}, got {text!r}')
        return value
    return parse


def _positive_hz(text):
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not 0 < value <= MAX_HZ:
        raise argparse.ArgumentTypeError(f'must be a frequency in (0, {MAX_HZ:g}] Hz, '
                                         f'got {text!r}')
    return value


def _no_plots(hint):
    """Type of a --plot option that a subcommand refuses (it makes no plot)."""
    def refuse(text):
        raise argparse.ArgumentTypeError(f'this subcommand writes no plots; {hint}')
    return refuse


def register(subparsers):
    """Add the ``model`` command and its subcommands to the top-level subparsers."""
    parser = subparsers.add_parser('model', help='sandwich-beam FE model')
    sub = parser.add_subparsers(dest='model_command', required=True, parser_class=_Parser)
    calibrated, printed, plot = _common(CALIBRATED), _common(PRINTED), _plot_option()
    modes = _int_at_least(1)

    p = sub.add_parser('modes', parents=[calibrated, plot],
                       help='natural frequencies and mode shapes')
    p.add_argument('--n-modes', type=modes, default=6,
                   help='number of modes to compute, >= 1 (default %(default)s)')
    p.set_defaults(func=_modes)
    p = sub.add_parser('shear-strain', parents=[calibrated, plot],
                       help='core modal shear strain')
    p.add_argument('--n-modes', type=modes, default=3,
                   help='number of modes whose shear strain is computed, >= 1 (default '
                        '%(default)s)')
    p.add_argument('--reference-mode', type=modes, default=3,
                   help='mode (one of 1..--n-modes) the strains are normalised to (default '
                        '%(default)s)')
    p.set_defaults(func=_shear_strain)
    p = sub.add_parser('emcc', parents=[calibrated, plot],
                       help='coupling K_i^2 against actuator position')
    p.add_argument('--n-modes', type=modes, default=3,
                   help='number of modes whose K_i^2 is computed, >= 1 (default %(default)s)')
    p.add_argument('--positions', type=_int_at_least(1), default=40,
                   help='number of actuator positions along the beam, >= 1 (default '
                        '%(default)s)')
    p.add_argument('--workers', type=_int_at_least(1), default=2,
                   help='processes that solve the positions in parallel, >= 1 (default '
                        '%(default)s)')
    p.set_defaults(func=_emcc)
    p = sub.add_parser('frf', parents=[calibrated, plot], help='MIMO FRF, full and reduced')
    p.add_argument('--fmin', type=_positive_hz, default=1.0,
                   help='lowest frequency [Hz], > 0 (default %(default)g)')
    p.add_argument('--fmax', type=_positive_hz, default=1000.0,
                   help=f'highest frequency [Hz], > --fmin, <= {MAX_HZ:g} (default '
                        '%(default)g)')
    p.add_argument('--points', type=_int_at_least(1), default=400,
                   help=f'number of frequencies, log-spaced, 1..{MAX_POINTS} (default '
                        '%(default)s)')
    p.add_argument('--n-modes', type=modes, default=DEFAULT_N_MODES,
                   help='modes of the reduced model, 1..the model\'s (default %(default)s)')
    p.set_defaults(func=_frf)
    p = sub.add_parser('reduce', parents=[calibrated], help=f'write the reduced model ({MODEL})')
    p.add_argument('--n-modes', type=modes, default=DEFAULT_N_MODES,
                   help='modes the reduced model keeps, 1..the model\'s (default '
                        '%(default)s)')
    p.add_argument('--output', type=pathlib.Path, default=None,
                   help=f'default: {MODEL} next to the config, unless that is the installed '
                   'one (then --output must name it)')
    p.add_argument('--plot', type=_no_plots('`model frf --plot DIR` plots the reduced model'),
                   metavar='DIR', help='refused: reduce writes no plots (`model frf --plot '
                                       'DIR` plots the reduced model)')
    p.set_defaults(func=_reduce)
    p = sub.add_parser('calibrate', parents=[printed], help='fit parameters to modal data')
    p.add_argument('--fit', action='append', metavar='KEY:LO:HI',
                   help='parameter to fit with bounds '
                   '(default core.foam.shear_modulus_pa:1e4:1e8)')
    p.add_argument('--target', action='append', metavar='MODE=HZ',
                   help='target frequency (default 1=29.5)')
    p.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                   help='adopt a value before fitting (recorded as adopted, not fitted); '
                        'repeatable (default: none)')
    p.add_argument('--zeta', type=str, default=None,
                   help='comma-separated modal damping ratios [-] for the calibrated config '
                        '(default: the --config file\'s damping)')
    p.add_argument('--tolerance', type=float, default=1e-3,
                   help='largest accepted |relative residual| [-] per target (default '
                        '%(default)g)')
    p.add_argument('--force', action='store_true',
                   help='write the config even if the fit misses its targets')
    p.add_argument('--output', type=pathlib.Path, default=None,
                   help=f'default: {CALIBRATED} next to the config, unless that is the '
                   'installed one (then --output must name it)')
    p.add_argument('--plot', type=_no_plots('run `model modes --plot DIR` on its output'),
                   metavar='DIR', help='refused: calibrate writes no plots (run `model modes '
                                       '--plot DIR` on its output)')
    p.set_defaults(func=_calibrate)


def _common(default):
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument('--config', type=pathlib.Path, default=None,
                        help=f'beam YAML (default: {default} from the package config dir)')
    common.add_argument('--json', action='store_true', help='print JSON (SI units) on stdout')
    return common


def _plot_option():
    plot = argparse.ArgumentParser(add_help=False)
    plot.add_argument('--plot', metavar='DIR', type=pathlib.Path, help='write PNGs to DIR')
    return plot


def _config_file(args, default):
    return args.config or paths.config_path(default)


def _load(args, default=CALIBRATED):
    from sim_node.model import config
    return config.load(_config_file(args, default))


def _emit(args, data, text):
    from sim_node.model import report
    if args.json:   # encoded whole first: a failure (NaN) must not leave half a document
        try:
            text = json.dumps(report.to_json(data), allow_nan=False)
        except ValueError:
            raise ValueError('the result holds non-finite values (NaN or inf); no JSON '
                             'printed') from None
        print(text)
    else:
        print(text)


def _error(args, message, kind='error'):
    """Print ``message`` as one line on stderr, prefixed with the subcommand."""
    print(f"shearpiezo model {args.model_command}: {kind}: {' '.join(message.split())}",
          file=sys.stderr)


def _run(func):
    """Turn bad input (ValueError) and file errors (OSError) into one line and exit code 2."""
    def wrapped(args):
        try:
            return func(args)
        except ValueError as exc:
            _error(args, str(exc))
        except OSError as exc:   # FileNotFoundError from our loaders carries its own text
            name = f'{exc.filename}: ' if exc.filename else ''
            _error(args, f'{name}{exc.strerror}' if exc.strerror else str(exc))
        return 2
    wrapped.__doc__ = func.__doc__
    return wrapped


def _check_plot_dir(args):
    """Fail before computing if --plot DIR cannot become a writable directory."""
    if not args.plot:
        return
    existing = args.plot
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ValueError(f'--plot {args.plot}: {existing} is not a directory')
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ValueError(f'--plot {args.plot}: {existing} is not writable')


def _output_path(explicit, default):
    """The file to write: ``--output`` as given, else ``default`` unless that is installed
    package data (which only an explicit ``--output`` may replace)."""
    if explicit is None and paths.is_package_config(default):
        raise ValueError(f'refusing to overwrite the installed {default}; give --output PATH '
                         '(naming that file replaces it)')
    path = pathlib.Path(explicit or default)
    if path.is_dir():
        raise ValueError(f'--output {path}: is a directory')
    if not path.parent.is_dir():
        raise ValueError(f'--output {path}: directory {path.parent} does not exist')
    if not os.access(path.parent, os.W_OK | os.X_OK):
        raise ValueError(f'--output {path}: directory {path.parent} is not writable')
    return path


def _fmt(values, unit=''):
    return ', '.join(f'{v:.4g}{unit}' for v in values)


@_run
def _modes(args):
    _check_plot_dir(args)
    cfg = _load(args)
    from sim_node.model import plots, report  # scipy's import: after the cheap checks
    rep = report.modes_report(cfg, args.n_modes)
    if args.plot:
        plots.mode_shapes(rep, args.plot)
    _emit(args, rep, f"frequencies: {_fmt(rep['frequencies_hz'], ' Hz')}")
    return 0


@_run
def _shear_strain(args):
    if args.reference_mode > args.n_modes:
        raise ValueError(f'--reference-mode {args.reference_mode} must be one of the '
                         f'--n-modes {args.n_modes} modes (1..{args.n_modes})')
    _check_plot_dir(args)
    cfg = _load(args)
    from sim_node.model import plots, report
    rep = report.shear_strain_report(cfg, args.n_modes, args.reference_mode)
    if args.plot:
        plots.shear_strain(rep, args.plot)
    text = '\n'.join(f'mode {m}: max |S| at x = {x * 1e3:.1f} mm'
                     for m, x in rep['x_max_m'].items())
    _emit(args, rep, text)
    return 0


@_run
def _emcc(args):
    _check_plot_dir(args)
    cfg = _load(args)
    from sim_node.model import plots, report
    rep = report.emcc_report(cfg, args.n_modes, args.positions, args.workers)
    if args.plot:
        plots.emcc(rep, args.plot)
    text = '\n'.join(f"mode {m}: max K^2 = {max(rep['k2'][m]):.3g} at x = {x * 1e3:.1f} mm; "
                     f"configured K^2 = {rep['configured_k2'][m]:.3g}"
                     for m, x in rep['x_max_m'].items())
    _emit(args, rep, text)
    return 0


@_run
def _frf(args):
    if args.fmin >= args.fmax:
        raise ValueError(f'--fmin {args.fmin:g} Hz must be below --fmax {args.fmax:g} Hz')
    if args.points > MAX_POINTS:
        raise ValueError(f'--points must be at most {MAX_POINTS}, got {args.points}')
    _check_plot_dir(args)
    cfg = _load(args)
    from sim_node.model import plots, report
    rep = report.frf_report(cfg, args.fmin, args.fmax, args.points, args.n_modes)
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
    from sim_node.model import config
    cfg_file = _config_file(args, CALIBRATED)
    out = _output_path(args.output, pathlib.Path(cfg_file).parent / MODEL)
    cfg = config.load(cfg_file)
    from sim_node.model import model_file, reduce, report
    rm = reduce.reduce(cfg, args.n_modes)
    model_file.save_reduced_model(out, rm)
    rep = report.reduce_report(rm, cfg, out)
    _emit(args, rep, f"wrote {out}: {rm.n_modes} modes at {_fmt(rm.frequencies_hz, ' Hz')}, "
          f"H0 = {rm.h0_v_per_v:.4g} V/V")
    return 0


def _number(text, what):
    """float(text), finite, or a ValueError naming ``what``."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise ValueError(f'{what}: {text!r} is not a finite number')
    return value


def _parse_fit(spec):
    parts = spec.split(':')
    if len(parts) != 3:
        raise ValueError(f'--fit expects KEY:LO:HI, got {spec!r}')
    return parts[0], _number(parts[1], f'--fit {spec}'), _number(parts[2], f'--fit {spec}')


def _parse_pair(spec, option, convert):
    key, sep, value = spec.partition('=')
    if not sep:
        raise ValueError(f'{option} expects KEY=VALUE, got {spec!r}')
    try:
        key = convert(key)
    except ValueError:
        raise ValueError(f'{option}: bad key in {spec!r}') from None
    return key, _number(value, f'{option} {spec}')


def _calibration_request(args):
    """(fit, targets, --set values, --zeta list or None) from the calibrate options."""
    sets = dict(_parse_pair(s, '--set', str) for s in args.set)
    zeta = None if args.zeta is None else [_number(z, '--zeta') for z in args.zeta.split(',')]
    fit = [_parse_fit(s) for s in (args.fit or ['core.foam.shear_modulus_pa:1e4:1e8'])]
    targets = dict(_parse_pair(s, '--target', int) for s in (args.target or ['1=29.5']))
    if not 0 <= args.tolerance < math.inf:
        raise ValueError(f'--tolerance must be a finite number >= 0, got {args.tolerance:g}')
    return fit, targets, sets, zeta


@_run
def _calibrate(args):
    """Fit, then write the calibrated config (no plots)."""
    from sim_node.model import config
    src = pathlib.Path(_config_file(args, PRINTED))
    fit, targets, adopted, zeta = _calibration_request(args)
    out = _output_path(args.output, src.parent / CALIBRATED)
    text = config.read_text(src)
    source = config.loads(text, name=src.name)   # the source itself must be a valid config
    data = config.parse(text, src.name)
    from sim_node.model import calibrate  # scipy.optimize's import: after the cheap checks
    for key, value in adopted.items():
        calibrate.set_dotted(data, key, value)
    if zeta is not None:
        data['damping'] = {'modal_damping_ratios': zeta}
        adopted['damping.modal_damping_ratios'] = zeta
    fitted, result = calibrate.calibrate(data, fit, targets, name=src.name)
    missed = calibrate.misses(result, args.tolerance)
    if missed and not args.force:
        _error(args, f'fit misses its targets by more than --tolerance {args.tolerance:g}: '
               f'{missed}; nothing written (--force writes anyway)')
        return FIT_MISSED
    header = ('Calibrated sandwich-beam config, written by `shearpiezo model calibrate`.\n'
              f'Started from {src.name}; see the calibration block at the end for\n'
              'what was adopted, what was fitted, the targets and the residual.')
    if zeta is not None:
        header += ('\nDamping: zeta_1 is the rig value (half-power bandwidth); the later\n'
                   'modal damping ratios are assumptions (no measurement), the last one\n'
                   'applying to all higher modes.')
    calibrate.write_calibrated(out, fitted, result, src.name, source.source_sha256, adopted,
                               header)
    lines = [f"{k}: {v['initial']:.4g} -> {v['fitted']:.4g}"
             for k, v in result['parameters'].items()]
    lines.append(f"model {result['model_hz']} Hz for targets {result['targets_hz']} Hz, "
                 f"rms relative residual {result['rms_relative_residual']:.2e}; wrote {out}")
    if missed:
        _error(args, f'written despite missed targets (--force): {missed}', 'warning')
    _emit(args, dict(result, output=str(out)), '\n'.join(lines))
    return 0
