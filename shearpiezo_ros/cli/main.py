"""``shearpiezo``: the rig's own tools where ros2cli is missing (pip installs have none)."""
import argparse
import importlib
import sys

# Each subcommand module has register(subparsers); imported lazily so `shearpiezo model`
# does not pay for rclpy and `shearpiezo param` does not pay for the FE model.
SUBCOMMANDS = {
    'model': 'shearpiezo_ros.cli.model',
    'graph': 'shearpiezo_ros.cli.graph',
    'param': 'shearpiezo_ros.cli.param',
    'demo': 'shearpiezo_ros.cli.demo',
    'bag': 'shearpiezo_ros.cli.bag',
}


def build_parser(names):
    parser = argparse.ArgumentParser(prog='shearpiezo', description=__doc__)
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for name in names:
        importlib.import_module(SUBCOMMANDS[name]).register(sub)
    return parser


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    wanted = [a for a in argv[:1] if a in SUBCOMMANDS] or list(SUBCOMMANDS)
    args = build_parser(wanted).parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as error:
        print(f'shearpiezo {args.command}: error: {error}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
