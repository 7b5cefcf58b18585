"""Figures: importing or calling the plotting modules leaves the caller's matplotlib
backend alone (they draw on Figure objects, not through pyplot)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

SCRIPT = textwrap.dedent(
    """
    import sys
    from pathlib import Path

    import matplotlib
    import numpy as np

    matplotlib.use("svg")  # a caller's choice, not Agg
    import ccmpc.analysis.plots as plots
    import ccmpc.sim.run  # noqa: F401  (imports the plots lazily, must not switch either)
    from ccmpc.sweep.summary import plot_summary, summarise_records

    assert matplotlib.get_backend() == "svg", "import switched to " + matplotlib.get_backend()
    out = Path(sys.argv[1])
    K, n = 30, 2
    t = np.arange(K) * 0.1
    p = np.zeros((K, n, 3))
    p[:, 0, 0] = np.linspace(0, 1, K)
    p[:, 1, 1] = np.linspace(0, 1, K) + 1
    arrays = {
        "t": t,
        "p": p,
        "target": p + 0.1,
        "uav_radius": np.full(n, 0.1),
        "obstacle_p": np.ones((K, 1, 3)),
        "obstacle_axes": np.array([[0.4, 0.4, 0.4]]),
        "obstacle_rotation": np.eye(3)[None],
    }
    plots.plot_3d(arrays, out / "p3d.png", "3d")
    plots.plot_top(arrays, out / "top.png", "top")
    plots.animate(arrays, out / "anim.gif")
    uav = {"id": 1, "convergence_time_s": 1.0, "orbital_length_m": 1.0, "rms_m": 0.5,
           "min_clearance_m": 0.2}
    metrics = {"scenario": "s", "method": "ccmpc", "seed": 1, "duration_s": 1.0,
               "uavs": [uav], "collisions": 0, "collision_steps": 0, "uav_steps": 10,
               "min_separation_m": None, "fallbacks": 0,
               "chance_margin_m": {"first_stage": 0.0, "last_stage": 0.0},
               "solve_time_ms": {"mean": 0.1, "p99": 0.2, "max": 0.3}}
    records = [
        {"scenario": "s", "method": m, "seed": s, "params": {"controller.delta": d},
         "metrics": {**metrics, "method": m, "seed": s}}
        for s in (1, 2) for d in (0.01, 0.1) for m in ("ccmpc", "deterministic")
    ]
    plot_summary(records, summarise_records(records), out)
    assert matplotlib.get_backend() == "svg", "plotting switched to " + matplotlib.get_backend()
    print("backend", matplotlib.get_backend())
    """
)


def test_plotting_keeps_the_callers_backend(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp_path)], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert "backend svg" in proc.stdout
    for name in ("p3d.png", "top.png", "anim.gif", "metric_distributions.png"):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert (tmp_path / "collision_rate_vs_delta.png").exists()
    assert not [p.name for p in tmp_path.iterdir() if ".tmp" in p.name]  # renamed, none left


def test_a_failed_figure_leaves_the_old_file_and_no_temporary(tmp_path, monkeypatch):
    from matplotlib.figure import Figure

    from ccmpc.analysis.plots import save_figure

    path = tmp_path / "trajectory.png"
    path.write_bytes(b"earlier figure")

    def broken(self, fname, **kw):
        Path(fname).write_bytes(b"half a png")
        raise RuntimeError("disk full")

    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        save_figure(Figure(), path)
    assert path.read_bytes() == b"earlier figure"
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.png"]
    monkeypatch.undo()
    save_figure(Figure(figsize=(1, 1)), path)
    assert path.read_bytes()[:4] == b"\x89PNG"
