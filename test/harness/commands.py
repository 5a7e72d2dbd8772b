"""Commands run as a user types them: bash, the venv's bin/ first on PATH (what
``source .venv/bin/activate`` gives), DDS on loopback, plots to files."""
import os
import pathlib
import subprocess
import sys

BIN = pathlib.Path(sys.executable).parent


def user_environment():
    env = dict(os.environ)
    env['PATH'] = f'{BIN}{os.pathsep}{env["PATH"]}'
    env['VIRTUAL_ENV'] = str(BIN.parent)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    env['MPLBACKEND'] = 'Agg'
    return env


def run_as_typed(command, cwd, env=None, timeout=600):
    return subprocess.run(['bash', '-c', command], cwd=cwd, env=env or user_environment(),
                          capture_output=True, text=True, timeout=timeout)
