"""What the nodes declare, read from the node objects themselves (in this process): the
README's parameter table lists every parameter with its read-only flag, and every value
in a declared range is one the node accepts (both ends), the next double outside it not."""
import math
import re

import pytest
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter

from shearpiezo_ros.nodes.bag_player import BagPlayer
from shearpiezo_ros.nodes.bag_recorder import BagRecorder
from shearpiezo_ros.nodes.graph_nodes import CLASSES
from shearpiezo_ros.params_files import NODE_NAMES

NODE_CLASSES = {**CLASSES, 'bag_recorder': BagRecorder, 'bag_player': BagPlayer}
# A range check that depends on another parameter: the lowest rate needs a filter frequency
# below its Nyquist frequency.
TOGETHER = {('ppf_controller', 'sample_rate_hz'): {'frequency_hz': 0.1}}


@pytest.fixture(scope='module')
def context():
    context = rclpy.Context()
    rclpy.init(context=context)
    yield context
    context.try_shutdown()


@pytest.fixture
def build(context, tmp_path, repo_root):
    """build(name, **overrides): the node, built as its executable would build it."""
    built = []

    def build(name, **overrides):
        needed = {'bag_recorder': {'output': str(tmp_path / f'bag{len(built)}')},
                  'bag_player': {'bag': str(repo_root / 'test' / 'data' / 'ppf_gain_step')}}
        values = {**needed.get(name, {}), **overrides}
        node = NODE_CLASSES[name](context=context, parameter_overrides=[
            Parameter(key, value=value) for key, value in values.items()])
        built.append(node)
        return node

    yield build
    for node in built:
        node.destroy_node()


def own_parameters(node, context):
    """{name: descriptor} of what ``node`` declares beyond what every rclpy node does."""
    plain = Node('plain', context=context)
    try:
        return {name: node.describe_parameter(name) for name in node.declared_names()
                if not plain.has_parameter(name)}
    finally:
        plain.destroy_node()


def readme_table(repo_root):
    """{node: {parameter: read_only}} from the README's parameter table. A node cell names
    nodes (comma-separated), `all`, `rig nodes` (the graph's five) or is empty (the row
    above's); names after the first in a cell share its group (`disturbance.`); `(ro)`
    after a name or `(all ro)` in the cell marks read-only ones."""
    text = (repo_root / 'README.md').read_text()
    lines = text.split('### Parameters', 1)[1].splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith('|'))
    end = next(i for i, line in enumerate(lines[start:], start) if not line.startswith('|'))
    rows = [line.split('|')[1:-1] for line in lines[start + 2:end]]
    found, nodes = {}, []
    for node_cell, parameter_cell, *_ in rows:
        named = node_cell.strip()
        if named:
            nodes = (list(NODE_CLASSES) if named == 'all' else list(NODE_NAMES)
                     if named == 'rig nodes' else [n.strip() for n in named.split(',')])
        names = re.findall(r'`([^`]+)`( \(ro\))?', parameter_cell)
        group = names[0][0].rpartition('.')[0] if names else ''
        for index, (name, ro) in enumerate(names):
            full = f'{group}.{name}' if index and group and '.' not in name else name
            for node in nodes:
                found.setdefault(node, {})[full] = bool(ro) or '(all ro)' in parameter_cell
    return found


def test_the_readme_lists_every_declared_parameter_and_its_read_only_flag(
        build, context, repo_root):
    table = readme_table(repo_root)
    declared = {name: {p: d.read_only for p, d in own_parameters(build(name), context).items()}
                for name in NODE_CLASSES}
    assert set(table) == set(declared)
    for name in NODE_CLASSES:
        assert table[name] == declared[name], name


def ranges(node, context):
    """{parameter: (from, to, next outside below, next outside above)} of ``node``."""
    found = {}
    for name, descriptor in own_parameters(node, context).items():
        for r in descriptor.floating_point_range:
            found[name] = (r.from_value, r.to_value, math.nextafter(r.from_value, -math.inf),
                           math.nextafter(r.to_value, math.inf))
        for r in descriptor.integer_range:
            found[name] = (r.from_value, r.to_value, r.from_value - 1, r.to_value + 1)
    return found


@pytest.mark.parametrize('name', list(NODE_CLASSES))
def test_both_ends_of_every_declared_range_are_accepted_and_nothing_beyond(
        build, context, name):
    for parameter, (low, high, below, above) in ranges(build(name), context).items():
        together = TOGETHER.get((name, parameter), {})
        for inside in (low, high):
            build(name, **together, **{parameter: inside})
        for outside in (below, above):
            with pytest.raises(ValueError, match=f"'{parameter}' = {outside!r}: the allowed "
                                                 'range is '):
                build(name, **together, **{parameter: outside})
