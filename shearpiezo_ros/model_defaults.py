"""Design values read from the reduced beam model: f1 and H0 for the PPF defaults."""
import functools
import os

from shearpiezo_ros import paths


def model_path(name):
    """An absolute path as given, else ``name`` in the package's config/."""
    return name if os.path.isabs(name) else str(paths.config_path(name))


@functools.lru_cache(maxsize=4)
def first_mode_and_h0(model_file):
    """(f1 [Hz], H0 [V/V]) of the reduced model in ``model_file`` (read once per process:
    the experiments build a controller for every run of the graph)."""
    from sim_node.model.model_file import load_reduced_model
    model = load_reduced_model(model_path(model_file))
    return float(model.frequencies_hz[0]), float(model.h0_v_per_v)
