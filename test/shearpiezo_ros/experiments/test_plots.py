"""experiments.plots: each plot writes a PNG (headless)."""
import numpy as np

from shearpiezo_ros.experiments import frf, model_only as mo, plots

PNG = b'\x89PNG\r\n\x1a\n'


def _is_png(path):
    return path.exists() and path.read_bytes()[:8] == PNG and path.stat().st_size > 5000


def test_every_plot_writes_a_png(tmp_path):
    m = mo.load()
    f1 = m.frequencies_hz[0]
    plant = mo.plant_frf(m, np.unique(np.r_[0.0, 15.0, np.geomspace(0.5, 1000, 400)]))
    settings = {f'g = {g}': mo.paper_setting(f1, m.h0_v_per_v, g) for g in (0.1, 0.3)}
    rng = np.random.default_rng(0)
    est = frf.h1_estimate(rng.standard_normal(4096), rng.standard_normal(4096), 2000.0, 512)
    t = np.arange(200) / 2000.0
    run = {'time_s': t, 'tip_m': 1e-4 * np.sin(200 * t), 'applied_v': np.clip(
        400 * np.sin(200 * t), -200, 200), 'command_v': 400 * np.sin(200 * t)}
    rows = mo.gains_table(m, (0.0, 0.3))
    paths = [plots.frf_overlay({'H22 (V/V)': est}, {'H22 (V/V)': (plant.frequencies_hz,
                                                                  plant.h22)}, tmp_path),
             plots.closed_loop_gains(plant, settings, f1, tmp_path),
             plots.nyquist(plant, settings, tmp_path),
             plots.time_response({'PPF on': run}, tmp_path, limit_v=200.0),
             plots.gains_table(rows, tmp_path),
             plots.gains_table([{'gain': r['gain'], 'predicted': r, 'measured': r}
                                for r in rows], tmp_path, 'both.png')]
    assert len({p.name for p in paths}) == 6
    assert all(_is_png(p) for p in paths)
