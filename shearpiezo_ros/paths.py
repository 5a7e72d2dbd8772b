"""Where the installed package keeps its data (config/, package.xml).

Three layouts are supported, tried in order:
1. an ament install (colcon on a ROS 2 distribution): ``get_package_share_directory``;
2. ``pip install .`` into a venv: data_files land under ``<sys.prefix>/share``;
3. the source tree (``pip install -e .`` or ``PYTHONPATH``), which installs no data_files.
"""
import os
import pathlib
import sys

PACKAGE = 'shearpiezo_ros'


def _candidate_share_dirs(package=PACKAGE):
    try:
        from ament_index_python.packages import get_package_share_directory
        yield pathlib.Path(get_package_share_directory(package))
    except (ImportError, LookupError, ValueError, OSError):  # no ament index here
        pass
    yield pathlib.Path(sys.prefix) / 'share' / package
    if package == PACKAGE:
        yield pathlib.Path(__file__).resolve().parent.parent


def config_path(name: str) -> pathlib.Path:
    """Return the path of ``config/<name>`` from the first layout that has it."""
    if not name:
        raise FileNotFoundError('config file name is empty')
    tried = []
    for share in _candidate_share_dirs():
        path = share / 'config' / name
        if path.is_file():
            return path
        tried.append(str(path))
    raise FileNotFoundError(f"config file '{name}' not found; looked in: {', '.join(tried)}")


def package_share(package):
    """The installed share/ directory of ``package`` (another ROS package), or None. A plain
    CMake package of a ROS install (Fast DDS in /opt/ros/<distro>) is in no ament index: it
    is looked for in each prefix of AMENT_PREFIX_PATH too."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    candidates = [*_candidate_share_dirs(package),
                  *(pathlib.Path(prefix) / 'share' / package for prefix in prefixes)]
    return next((share for share in candidates if share.is_dir()), None)


def interface_text(package, relative):
    """The text of another package's installed file ``share/<package>/<relative>`` (an
    interface definition, e.g. ('std_srvs', 'srv/Trigger.srv')), from the first layout
    that has it; FileNotFoundError naming where it looked."""
    tried = []
    for share in _candidate_share_dirs(package):
        path = share / relative
        if path.is_file():
            return path.read_text()
        tried.append(str(path))
    raise FileNotFoundError(f"'{relative}' of {package} not found; looked in: "
                            f"{', '.join(tried)}")


def is_package_config(path) -> bool:
    """True if ``path`` lies directly in one of the package's config/ directories (the
    installed data, which commands must not overwrite unless told to by name)."""
    parent = pathlib.Path(path).resolve().parent
    return any(parent == (share / 'config').resolve() for share in _candidate_share_dirs())
