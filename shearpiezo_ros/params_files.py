"""ROS parameter files (``ros__parameters``) written for a run.

A node-specific entry of a params file wins over ``-p name:=value`` (which rcl stores as a
``/**`` wildcard entry), so per-run overrides go into a second params file, given after the
first: for the same node, a later file wins.
"""
import os
import tempfile

import yaml


def write_overrides(overrides, directory=None):
    """Write ``{node name: {parameter: value}}`` as a params file; returns its path."""
    document = {node: {'ros__parameters': dict(params)}
                for node, params in overrides.items() if params}
    fd, path = tempfile.mkstemp(prefix='shearpiezo_overrides_', suffix='.yaml', dir=directory)
    with os.fdopen(fd, 'w') as stream:
        yaml.safe_dump(document, stream)
    return path
