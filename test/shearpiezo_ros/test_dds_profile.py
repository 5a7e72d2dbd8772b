"""The package's Fast DDS profile: used only where the user has none, for the installed
Fast DDS release, and the same settings in both releases' XML."""
import os
import xml.etree.ElementTree as ElementTree

import pytest
from hypothesis import given, strategies as st

from shearpiezo_ros import dds_profile, paths

VARIABLES = ('FASTDDS_DEFAULT_PROFILES_FILE', 'FASTRTPS_DEFAULT_PROFILES_FILE')


@pytest.fixture
def release(monkeypatch):
    """Pretend that ``name`` is the installed Fast DDS package."""
    def install(name):
        monkeypatch.setattr(paths, 'package_share', lambda p: '/x' if p == name else None)
    return install


@pytest.mark.parametrize('name, variable, profile', [
    ('fastdds', 'FASTDDS_DEFAULT_PROFILES_FILE', 'fastdds_profiles_v3.xml'),
    ('fastrtps', 'FASTRTPS_DEFAULT_PROFILES_FILE', 'fastdds_profiles_v2.xml')])
def test_the_installed_releases_variable_points_at_its_profile(name, variable, profile,
                                                                release, tmp_path):
    release(name)
    environ = {}
    assert dds_profile.use_package_profile(environ, tmp_path) == variable
    assert environ == {variable: str(paths.config_path(profile))}


def test_this_installs_fast_dds_is_found():
    assert dds_profile.installed_release() is not None


@given(chosen=st.dictionaries(st.sampled_from(VARIABLES + ('RMW_IMPLEMENTATION',)),
                              st.text(min_size=1), min_size=1))
def test_a_users_choice_is_left_as_it_is(chosen):
    if set(chosen) == {'RMW_IMPLEMENTATION'} and chosen['RMW_IMPLEMENTATION'] == \
            dds_profile.FAST_DDS_RMW:
        return  # choosing Fast DDS itself chooses no profile
    environ = dict(chosen)
    assert dds_profile.use_package_profile(environ) is None
    assert environ == chosen


@pytest.mark.parametrize('name', dds_profile.USER_FILES)
def test_a_default_profile_file_in_the_working_directory_wins(name, release, tmp_path):
    release('fastdds')
    (tmp_path / name).write_text('<profiles/>')
    environ = {}
    assert dds_profile.use_package_profile(environ, tmp_path) is None
    assert environ == {}


def test_without_fast_dds_nothing_is_set(release, tmp_path):
    release('no such package')
    environ = {}
    assert dds_profile.use_package_profile(environ, tmp_path) is None
    assert environ == {}


def durations(profile):
    """{element name: seconds} of every sec/nanosec pair in ``profile``, namespaces and the
    release's spelling (heartbeatPeriod / heartbeat_period) aside."""
    found = {}
    for element in ElementTree.parse(paths.config_path(profile)).iter():
        parts = {child.tag.split('}')[-1]: child.text for child in element}
        if set(parts) == {'sec', 'nanosec'}:
            name = element.tag.split('}')[-1].replace('_', '').lower()
            found[name] = int(parts['sec']) + int(parts['nanosec']) * 1e-9
    return found


def test_both_releases_profiles_set_the_same_periods():
    v2, v3 = durations('fastdds_profiles_v2.xml'), durations('fastdds_profiles_v3.xml')
    assert v2 == v3 == {'leaseannouncement': 0.25, 'heartbeatperiod': 0.1}


def test_fast_dds_of_a_ros_install_is_found_on_the_ament_prefix_path(monkeypatch, tmp_path):
    """In /opt/ros/<distro> Fast DDS is a plain CMake package, in no ament index."""
    (tmp_path / 'share' / 'no_such_dds').mkdir(parents=True)
    monkeypatch.setenv('AMENT_PREFIX_PATH', os.pathsep.join(['/nonexistent', str(tmp_path)]))
    assert paths.package_share('no_such_dds') == tmp_path / 'share' / 'no_such_dds'
    monkeypatch.delenv('AMENT_PREFIX_PATH')
    assert paths.package_share('no_such_dds') is None
