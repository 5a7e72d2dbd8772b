"""Where the package's data lives, and which files count as installed data."""
import pytest

from shearpiezo_ros import paths


def test_empty_name_is_a_clear_error():
    with pytest.raises(FileNotFoundError, match='^config file name is empty$'):
        paths.config_path('')


def test_missing_name_lists_where_it_looked():
    with pytest.raises(FileNotFoundError, match="config file 'nope.npz' not found; looked in"):
        paths.config_path('nope.npz')


def test_installed_config_is_package_data(tmp_path):
    installed = paths.config_path('beam_model.npz')
    assert paths.is_package_config(installed)
    assert paths.is_package_config(installed.parent / 'not_yet_written.npz')
    assert not paths.is_package_config(tmp_path / 'beam_model.npz')
