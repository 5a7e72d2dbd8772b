"""The output directory of an experiment is all or nothing."""
import pytest

from shearpiezo_ros.experiments import outputs


def _bag(path, content='x'):
    path.mkdir()
    (path / 'metadata.yaml').write_text(content)


def test_what_was_staged_moves_in_and_replaces_an_earlier_run(tmp_path):
    _bag(tmp_path / 'bag_identify', 'old')
    (tmp_path / 'summary.json').write_text('old')
    (tmp_path / 'keep.txt').write_text('mine')
    with outputs.staged(str(tmp_path)) as staging:
        _bag(tmp_path / staging / 'bag_identify', 'new')
        (tmp_path / staging / 'summary.json').write_text('new')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag_identify', 'keep.txt',
                                                          'summary.json']
    assert (tmp_path / 'bag_identify' / 'metadata.yaml').read_text() == 'new'
    assert (tmp_path / 'summary.json').read_text() == 'new'
    assert (tmp_path / 'keep.txt').read_text() == 'mine'


def test_a_failed_experiment_leaves_the_directory_as_it_was(tmp_path):
    (tmp_path / 'summary.json').write_text('old')
    with pytest.raises(KeyboardInterrupt):
        with outputs.staged(str(tmp_path)) as staging:
            _bag(tmp_path / staging / 'bag_switch')
            (tmp_path / staging / 'summary.json').write_text('new')
            raise KeyboardInterrupt
    assert [p.name for p in tmp_path.iterdir()] == ['summary.json']
    assert (tmp_path / 'summary.json').read_text() == 'old'


def test_a_directory_that_is_not_a_bag_is_never_replaced(tmp_path):
    (tmp_path / 'bag_switch').mkdir()
    (tmp_path / 'bag_switch' / 'notes.txt').write_text('mine')
    with pytest.raises(ValueError, match='bag_switch exists and is not a bag'):
        with outputs.staged(str(tmp_path)) as staging:
            (tmp_path / staging / 'summary.json').write_text('new')
            _bag(tmp_path / staging / 'bag_switch')
    assert sorted(p.name for p in tmp_path.iterdir()) == ['bag_switch']
    assert (tmp_path / 'bag_switch' / 'notes.txt').read_text() == 'mine'
