"""``--loop``: an experiment on the rig loop gives the figures it gives on the graph, to the
last bit, and says where it ran (the loop computes the lockstep graph's samples; here that
is checked end to end, through the drivers, the bags and the analyses)."""
import json
import subprocess
import sys
import pathlib

import pytest

from harness.commands import user_environment

SHEARPIEZO = pathlib.Path(sys.executable).parent / 'shearpiezo'
# Short runs: the comparison needs the same runs both ways, not the paper's lengths.
RUNS = {'time-response': ['--duration', '4', '--switch-at', '2'],
        'identify': ['--period', '1'],
        'tune': ['--period', '1']}  # tune also sets its settings through the services


def summary(experiment, out, *extra):
    proc = subprocess.run([str(SHEARPIEZO), 'experiment', experiment, *RUNS[experiment],
                           '--json', '--out', str(out), *extra], capture_output=True,
                          text=True, env=user_environment(), timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout)


def without_run_facts(result):
    """The figures and notes: neither the wall time nor the setting that says where."""
    return {**{k: v for k, v in result.items() if k != 'wall_s'},
            'settings': {k: v for k, v in result['settings'].items() if k != 'loop'}}


@pytest.mark.parametrize('experiment', list(RUNS))
def test_an_experiment_on_the_loop_gives_the_graphs_figures(experiment, tmp_path):
    on_graph = summary(experiment, tmp_path / 'graph')
    on_loop = summary(experiment, tmp_path / 'loop', '--loop')
    assert on_loop['settings']['loop'] is True and on_graph['settings']['loop'] is False
    assert without_run_facts(on_loop) == without_run_facts(on_graph)
    bags = sorted(p.name for p in (tmp_path / 'loop').iterdir() if p.name.startswith('bag_'))
    assert bags == sorted(p.name for p in (tmp_path / 'graph').iterdir()
                          if p.name.startswith('bag_')) and bags
