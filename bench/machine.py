"""The machine a bench ran on, printed beside its figures (shared by the bench scripts)."""
import importlib.metadata
import os
import sys

# The package's stop handling for the bench scripts, from any Python: the installed package
# where there is one, else this source tree's (shearpiezo_ros.signals needs only the stdlib).
sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from shearpiezo_ros import signals  # noqa: E402


# ROS 2 on Linux: domain ids up to 101 keep every DDS port (7400 + 250 * id + ...) below the
# ephemeral range (32768-60999), where a socket of any process may already hold it.
SAFE_DOMAIN_IDS = 100


def isolate_ros():
    """DDS on loopback only, on a domain of this process's own (unless one is set): call it
    before anything loads rclpy."""
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % SAFE_DOMAIN_IDS))


def machine(rclpy_version=None):
    """CPU model, cores, Python and rclpy versions (``rclpy_version``: that of another
    venv's Python; default this one's)."""
    with open('/proc/cpuinfo') as cpuinfo:
        model = next((line.split(':', 1)[1].strip() for line in cpuinfo
                      if line.startswith('model name')), 'unknown cpu')
    return (f'{model}, {os.cpu_count()} cores, Python {sys.version.split()[0]}, '
            f'rclpy {rclpy_version or importlib.metadata.version("ros-rclpy")}')


def load_average():
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())


def run(main):
    """Exit with ``main()``'s status; a stop signal (Ctrl-C) ends the script with one line
    naming it and status 128 + N, never a KeyboardInterrupt traceback."""
    previous = signals.install()
    try:
        status = main()
    except signals.Stopped as stopped:
        print(f'{os.path.basename(sys.argv[0])}: {stopped.said}', file=sys.stderr)
        status = stopped.exit_code
    finally:
        signals.restore(previous)
    sys.exit(status)
