"""The ``shearpiezo model`` subcommands through argparse (JSON on stdout, exit codes)."""
import argparse
import json
import pathlib

import pytest
import yaml

from shearpiezo_ros.cli import model as cli
from sim_node.model import headline, model_file

CONFIG_DIR = pathlib.Path(__file__).resolve().parents[3] / 'config'


def _coarse_config(tmp_path):
    data = yaml.safe_load((CONFIG_DIR / 'beam_calibrated.yaml').read_text())
    data['mesh']['elements_per_m'] = 150.0
    path = tmp_path / 'beam.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def _run(argv):
    parser = argparse.ArgumentParser('shearpiezo')
    cli.register(parser.add_subparsers(dest='command', required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_modes_json(tmp_path, capsys):
    assert _run(['model', 'modes', '--config', str(_coarse_config(tmp_path)), '--json',
                 '--n-modes', '3']) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out['frequencies_hz']) == 3 and out['frequencies_hz'][0] > 0


def test_reduce_writes_loadable_model(tmp_path, capsys):
    cfg = _coarse_config(tmp_path)
    target = tmp_path / 'out.npz'
    assert _run(['model', 'reduce', '--config', str(cfg), '--output', str(target),
                 '--json']) == 0
    out = json.loads(capsys.readouterr().out)
    assert model_file.load_reduced_model(target).h0_v_per_v == out['h0_v_per_v']


def test_frf_plot_and_json(tmp_path, capsys):
    cfg = _coarse_config(tmp_path)
    assert _run(['model', 'frf', '--config', str(cfg), '--points', '20', '--json',
                 '--plot', str(tmp_path / 'plots')]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {'h0_v_per_v', 'mode1_share_of_h0', 'H22'} <= set(out)
    assert (tmp_path / 'plots' / 'bode.png').stat().st_size > 0


def test_bad_config_exit_code(tmp_path, capsys):
    data = yaml.safe_load((CONFIG_DIR / 'beam.yaml').read_text())
    data['facing']['thickness_m'] = -1
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump(data))
    assert _run(['model', 'modes', '--config', str(path)]) == 2
    assert 'bad.yaml: facing.thickness_m must be > 0' in capsys.readouterr().err


def test_headline(tmp_path):
    out = headline(_coarse_config(tmp_path))
    assert len(out['f_hz']) == 3 and out['zeta'][0] == pytest.approx(0.11)
    json.dumps(out)
