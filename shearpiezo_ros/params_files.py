"""ROS parameter files (``ros__parameters``): written for a run, and checked before one.

A node-specific entry of a params file wins over ``-p name:=value`` (which rcl stores as a
``/**`` wildcard entry), so per-run overrides go into a second params file, given after the
first: for the same node, a later file wins.

rcl applies a file's entries silently and ignores the ones no node declares, so a misspelt
parameter (``gian: 0.5``) or node section (``ppf_controler:``) would leave the default in
force unnoticed. :func:`problems` finds them; the schema it checks against comes from the
node objects themselves (their declared parameters), never from a second table.
"""
import difflib
import os
import tempfile

import yaml

# The rig's nodes, in the order `graph up` starts them (sim_node last: it waits for the
# others before it steps). Each node's name is its executable's name.
NODE_NAMES = ('actuator_driver', 'ppf_controller', 'sensor_acquisition', 'tip_laser',
              'sim_node')
KEY = 'ros__parameters'


def write_overrides(overrides, directory=None):
    """Write ``{node name: {parameter: value}}`` as a params file; returns its path."""
    fd, path = tempfile.mkstemp(prefix='shearpiezo_overrides_', suffix='.yaml', dir=directory)
    with os.fdopen(fd, 'w') as stream:
        stream.write(dump(overrides))
    return path


def dump(overrides):
    """``{node name: {parameter: value}}`` as the text of a params file."""
    return yaml.safe_dump({node: {KEY: dict(params)}
                           for node, params in overrides.items() if params})


def paths_in(args):
    """The ``--params-file`` paths among the ``--ros-args`` part of a command line."""
    found, in_ros_args = [], False
    for previous, arg in zip([None, *args], args):
        if arg == '--ros-args':
            in_ros_args = True
        elif arg == '--':
            in_ros_args = False
        elif in_ros_args and previous == '--params-file':
            found.append(arg)
    return found


def sections(path):
    """``[(section, {parameter: value})]`` of the params file at ``path``: ``section`` is the
    node path (``ppf_controller``, ``/ns/sim_node``, ``/**``), nested parameter groups are
    flattened with dots as rcl does. Raises ValueError naming the file for what rcl would
    refuse."""
    try:
        with open(path, encoding='utf-8') as stream:
            document = yaml.safe_load(stream)
    except OSError as error:
        raise ValueError(f'params file {path}: {error.strerror or error}') from None
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        first_line = str(error).strip().splitlines()[0] if str(error).strip() else 'unreadable'
        raise ValueError(f'params file {path}: not YAML ({first_line})') from None
    if not isinstance(document, dict):
        raise ValueError(f'params file {path}: expected node sections with '
                         f'{KEY}, got {type(document).__name__}')
    return list(_walk(document, '', path))


def _walk(mapping, prefix, path):
    for key, value in mapping.items():
        if key == KEY and prefix:
            if not isinstance(value, dict):
                raise ValueError(f'params file {path}: {prefix + "." + KEY!r} must be a '
                                 'mapping')
            yield prefix, dict(_flatten(value, ''))
        elif isinstance(value, dict):
            yield from _walk(value, f'{prefix}/{key}' if prefix else str(key), path)
        else:
            raise ValueError(f'params file {path}: {_join(prefix, key)!r} is not a node '
                             f'section (a node name with {KEY} under it)')


def _flatten(mapping, prefix):
    for key, value in mapping.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            yield from _flatten(value, f'{name}.')
        else:
            yield name, value


def _join(prefix, key):
    return f'{prefix}/{key}' if prefix else str(key)


def node_of(section):
    """The node name a section applies to, or None for a wildcard (``/**``, ``/*``)."""
    if '*' in section:
        return None
    return section.rstrip('/').rsplit('/', 1)[-1]


def problems(paths, schema, unknown_sections=True):
    """One line per entry of the files that no node would use.

    Parameters
    ----------
    paths : iterable of str
        Params files, as given to the nodes.
    schema : dict
        ``{node name: set of declared parameter names}`` of the nodes at hand: their
        sections' entries are checked; sections of the rig's other nodes (``NODE_NAMES``)
        are accepted unchecked. Wildcard entries are checked only when the schema holds
        every node of the rig (one of them may declare what another does not).
    unknown_sections : bool
        Report sections that name no node of the rig (False: someone else did, e.g.
        ``graph up`` for the nodes it starts, so that each is said once).
    """
    known = set(NODE_NAMES) | set(schema)
    complete = known == set(schema)
    everywhere = set().union(*schema.values()) if schema else set()
    found = []
    for path in paths:
        for section, params in sections(path):
            node = node_of(section)
            if node is None:
                declared = everywhere if complete else None
            elif node not in known:
                if unknown_sections:
                    found.append(f'params file {path}: section {section!r} names no node of '
                                 f'the rig{_suggestion(node, known)}')
                continue
            else:
                declared = schema.get(node)
            for name in sorted(params) if declared is not None else ():
                if name not in declared:
                    found.append(f'params file {path}: {section!r} has no parameter '
                                 f'{name!r}{_suggestion(name, declared)}')
    return found


def _suggestion(word, choices):
    close = difflib.get_close_matches(str(word), sorted(choices), n=1)
    return f' (did you mean {close[0]!r}?)' if close else ''
