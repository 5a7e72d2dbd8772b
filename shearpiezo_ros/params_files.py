"""ROS parameter files (``ros__parameters``): written for a run, and checked before one.

A node-specific entry of a params file wins over ``-p name:=value`` (which rcl stores as a
``/**`` wildcard entry), so per-run overrides go into a second params file, given after the
first: for the same node, a later file wins.

rcl applies a file's entries silently and ignores the ones no node declares, so a misspelt
parameter (``gian: 0.5``) or node section (``ppf_controler:``) would leave the default in
force unnoticed, and of a parameter or section given twice it keeps the last.
:func:`sections` refuses the repeats and :func:`problems` finds the rest; the schema it
checks against comes from the node objects themselves (their declared parameters), never
from a second table.
"""
import difflib
import os
import tempfile

import yaml

from shearpiezo_ros.sample_sync import DEFAULT_SAMPLE_RATE_HZ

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
    refuse, and for a section or parameter given twice (rcl would keep the last)."""
    try:
        with open(path, encoding='utf-8') as stream:
            document = _load_refusing_duplicates(stream, path)
    except OSError as error:
        raise ValueError(f'params file {path}: {error.strerror or error}') from None
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        first_line = str(error).strip().splitlines()[0] if str(error).strip() else 'unreadable'
        raise ValueError(f'params file {path}: not YAML ({first_line})') from None
    if not isinstance(document, dict):
        raise ValueError(f'params file {path}: expected node sections with '
                         f'{KEY}, got {type(document).__name__}')
    found = list(_walk(document, '', path))
    _refuse_repeated(path, ((section.lstrip('/'), section) for section, _ in found),
                     lambda section: f'section {section!r} is given twice')
    return found


def _load_refusing_duplicates(stream, path):
    """The YAML document in ``stream``; a mapping key given twice is a ValueError naming
    the file, the node section and the key (a YAML loader, like rcl, would keep the last
    silently)."""
    loader = yaml.SafeLoader(stream)
    try:
        root = loader.get_single_node()
        if root is None:
            return None
        _refuse_duplicate_keys(root, (), path)
        return loader.construct_document(root)
    finally:
        loader.dispose()


def _refuse_duplicate_keys(node, keys, path):
    """Walk the composed YAML tree below ``node`` (reached through ``keys``)."""
    if isinstance(node, yaml.SequenceNode):
        for item in node.value:
            _refuse_duplicate_keys(item, keys, path)
    if not isinstance(node, yaml.MappingNode):
        return
    first_line = {}
    for key_node, value_node in node.value:
        key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
        line = key_node.start_mark.line + 1
        if key is not None and key in first_line:
            raise ValueError(f'params file {path}: {_twice(keys, key)} (lines '
                             f'{first_line[key]} and {line}); give it once')
        first_line.setdefault(key, line)
        _refuse_duplicate_keys(value_node, (*keys, key), path)


def _twice(keys, key):
    """What a repeated ``key`` under ``keys`` is: a parameter of a section, or a section."""
    if KEY in keys:
        at = keys.index(KEY)
        return _parameter_twice('/'.join(map(str, keys[:at])),
                                '.'.join(map(str, (*keys[at + 1:], key))))
    return f"section {'/'.join(map(str, (*keys, key)))!r} is given twice"


def _parameter_twice(section, name):
    return f'section {section!r} gives parameter {name!r} twice'


def _refuse_repeated(path, names, twice):
    """ValueError for the first of ``names`` ((name, as written) pairs) that comes twice,
    however written (a section with and without its leading /, a parameter nested and
    dotted); ``twice(written)`` says what came twice."""
    seen = {}
    for name, written in names:
        if name in seen:
            also = f' (also as {seen[name]!r})' if seen[name] != written else ''
            raise ValueError(f'params file {path}: {twice(written)}{also}; give it once')
        seen[name] = written


def _walk(mapping, prefix, path):
    for key, value in mapping.items():
        if key == KEY and prefix:
            if not isinstance(value, dict):
                raise ValueError(f'params file {path}: {prefix + "." + KEY!r} must be a '
                                 'mapping')
            params = list(_flatten(value, ''))
            _refuse_repeated(path, ((name, name) for name, _ in params),
                             lambda name: _parameter_twice(prefix, name))
            yield prefix, dict(params)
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


RATE = 'sample_rate_hz'
CLOCK_NODE = 'sim_node'  # the scan clock: every other node runs at its rate


def sample_rates(paths, nodes=NODE_NAMES):
    """``{node: sample_rate_hz}`` the params files at ``paths`` give each of ``nodes``, as
    rcl resolves them: a node's own section wins over a wildcard, a later file over an
    earlier one; the default where no file says (a value that is no number is left to
    the node to refuse)."""
    own, wildcard = {}, None
    for path in paths:
        for section, params in sections(path):
            value = params.get(RATE)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                continue
            node = node_of(section)
            if node is None:
                wildcard = float(value)
            else:
                own[node] = float(value)
    fallback = DEFAULT_SAMPLE_RATE_HZ if wildcard is None else wildcard
    return {node: own.get(node, fallback) for node in nodes}


def check_sample_rates(paths):
    """Raise ValueError, one line naming the files and the rates, when the rig's nodes
    would not all run at the scan clock's (sim_node's) sample rate."""
    rates = sample_rates(paths)
    clock_hz = rates[CLOCK_NODE]
    others = [f'{node} {rate:g} Hz' for node, rate in rates.items() if rate != clock_hz]
    if others:
        raise ValueError(f'params file {", ".join(map(str, paths))}: {RATE} disagrees: '
                         f'{", ".join(others)}, but the scan clock ({CLOCK_NODE}) runs at '
                         f'{clock_hz:g} Hz; give every node the same rate')
