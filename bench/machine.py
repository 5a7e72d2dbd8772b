"""The machine a bench ran on, printed beside its figures (shared by the bench scripts)."""
import importlib.metadata
import os
import sys


def machine():
    """CPU model, cores, Python and rclpy versions."""
    with open('/proc/cpuinfo') as cpuinfo:
        model = next((line.split(':', 1)[1].strip() for line in cpuinfo
                      if line.startswith('model name')), 'unknown cpu')
    return (f'{model}, {os.cpu_count()} cores, Python {sys.version.split()[0]}, '
            f'rclpy {importlib.metadata.version("ros-rclpy")}')


def load_average():
    return ' '.join(f'{x:.2f}' for x in os.getloadavg())
