"""``shearpiezo``: the rig's own tools where ros2cli is missing (pip installs have none)."""
import argparse
import importlib
import os
import signal
import sys

from shearpiezo_ros import signals

# Each subcommand module has register(subparsers); imported lazily so `shearpiezo model`
# does not pay for rclpy and `shearpiezo param` does not pay for the FE model.
SUBCOMMANDS = {
    'model': 'shearpiezo_ros.cli.model',
    'graph': 'shearpiezo_ros.cli.graph',
    'param': 'shearpiezo_ros.cli.param',
    'demo': 'shearpiezo_ros.cli.demo',
    'experiment': 'shearpiezo_ros.cli.experiment',
    'bag': 'shearpiezo_ros.cli.bag',
    'rig': 'shearpiezo_ros.cli.rig',
    'view': 'shearpiezo_ros.cli.view',
}


class OneLineParser(argparse.ArgumentParser):
    """argparse, with a command-line error as one line (no usage block) and status 2,
    named after the (sub)command that refused it."""

    def parse_known_args(self, args=None, namespace=None):
        namespace, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f'unrecognized arguments: {" ".join(extras)}')
        return namespace, extras

    def error(self, message):
        shown = ''.join(c if c.isprintable() else repr(c)[1:-1] for c in message)
        self.exit(2, f'{self.prog}: error: {shown} (see {self.prog} --help)\n')


def build_parser(names):
    parser = OneLineParser(prog='shearpiezo', description=__doc__)
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for name in names:
        importlib.import_module(SUBCOMMANDS[name]).register(sub)
    return parser


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    command = argv[0] if argv and argv[0] in SUBCOMMANDS else ''
    wanted = [a for a in argv[:1] if a in SUBCOMMANDS] or list(SUBCOMMANDS)
    return run_command(lambda: build_parser(wanted), argv, f'shearpiezo {command}')


def ros_executable(prog, add_options, description, argv=None):
    """Run a ``shearpiezo`` subcommand as executable ``prog`` (``ros2 run shearpiezo_ros
    <prog>``): its options, then ROS arguments after ``--ros-args``, handed on as
    ``args.ros_args``. Returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    ours, ros_args = (argv[:argv.index('--ros-args')], argv[argv.index('--ros-args') + 1:]) \
        if '--ros-args' in argv else (argv, [])

    def parser_of():
        parser = OneLineParser(prog=prog, description=description)
        add_options(parser)
        parser.set_defaults(ros_args=ros_args)
        return parser
    return run_command(parser_of, ours, prog)


def run_command(parser_of, argv, prog):
    """Parse ``argv`` with ``parser_of()`` and run the chosen function: an error with a
    reason is one line naming ``prog`` and status 2, a stop signal one line."""
    # Discovery on this machine and the package's Fast DDS profile, unless the user chose
    # otherwise; every node a tool starts inherits them.
    signals.prepare_dds()
    previous = signals.install()  # a stop signal is one line, never a traceback
    try:
        args = parser_of().parse_args(argv)
        return args.func(args)
    except (ValueError, FileNotFoundError) as error:
        print(f'{prog}: error: {error}', file=sys.stderr)
        return 2
    except signals.Stopped as stopped:
        print(f'{prog}: {stopped.said}', file=sys.stderr)
        return stopped.exit_code
    except BrokenPipeError:
        # Whoever read stdout has gone (`| head`): stop quietly with the status of a Unix
        # tool killed by SIGPIPE; stdout to /dev/null, or the exit's flush fails again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    finally:
        signals.restore(previous)


if __name__ == '__main__':
    sys.exit(main())
