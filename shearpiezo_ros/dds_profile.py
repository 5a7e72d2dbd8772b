"""The package's Fast DDS profile: faster discovery announcements and writer heartbeats.

Fast DDS announces each participant and heartbeats each reliable writer every 3 s by default.
A new process (every ``shearpiezo param ...`` call) then saw the running nodes up to 3 s after
it started, and a finished run waited up to 3 s for a subscriber to acknowledge its last
sample. The shipped profiles (``config/fastdds_profiles_v2.xml`` for Fast DDS 2, Jazzy;
``_v3`` for Fast DDS 3, Kilted) announce every 0.25 s and heartbeat every 0.1 s; nothing else
changes (leases, QoS, transports and the discovery range stay as rmw sets them).

A user's own profile always wins: the package's is used only when neither
FASTRTPS_DEFAULT_PROFILES_FILE nor FASTDDS_DEFAULT_PROFILES_FILE is set, no default profile
file lies in the working directory, and the RMW is Fast DDS. No rclpy here.
"""
import os
import pathlib

from shearpiezo_ros import paths

# Fast DDS's package (its share/ directory) -> the variable it reads, the profile for it.
PROFILE_OF_RELEASE = {'fastdds': ('FASTDDS_DEFAULT_PROFILES_FILE', 'fastdds_profiles_v3.xml'),
                      'fastrtps': ('FASTRTPS_DEFAULT_PROFILES_FILE', 'fastdds_profiles_v2.xml')}
USER_FILES = ('DEFAULT_FASTDDS_PROFILES.xml', 'DEFAULT_FASTRTPS_PROFILES.xml')
FAST_DDS_RMW = 'rmw_fastrtps_cpp'


def installed_release():
    """(the variable the installed Fast DDS reads, the package's profile for it), or None
    when no Fast DDS is installed."""
    return next((found for release, found in PROFILE_OF_RELEASE.items()
                 if paths.package_share(release) is not None), None)


def use_package_profile(environ=os.environ, cwd='.'):
    """Point Fast DDS at the package's profile in ``environ`` unless the user chose one (see
    the module's docstring). Returns the variable set, or None."""
    variables = [variable for variable, _ in PROFILE_OF_RELEASE.values()]
    if any(v in environ for v in variables) or environ.get('RMW_IMPLEMENTATION',
                                                           FAST_DDS_RMW) != FAST_DDS_RMW:
        return None
    if any((pathlib.Path(cwd) / name).is_file() for name in USER_FILES):
        return None
    release = installed_release()
    if release is None:
        return None
    variable, profile = release
    environ[variable] = str(paths.config_path(profile))
    return variable
