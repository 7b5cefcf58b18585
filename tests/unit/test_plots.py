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


def _team(n: int, steps: int = 30) -> dict:
    """Trajectory arrays of n UAVs on a grid flying along -x, one obstacle."""
    import numpy as np

    t = np.arange(steps) * 0.1
    grid = np.array([[i // 10, i % 10, 0.0] for i in range(n)])
    p = grid[None] + np.stack([-t, 0 * t, 0 * t], axis=1)[:, None, :]
    return {
        "t": t,
        "p": p,
        "target": p + 0.05,
        "uav_radius": np.full(n, 0.1),
        "obstacle_p": np.full((steps, 1, 3), 2.0),
        "obstacle_axes": np.array([[0.4, 0.4, 0.4]]),
        "obstacle_rotation": np.eye(3)[None],
    }


def _drawn(monkeypatch, plot, arrays):
    """The figure ``plot`` draws (caught where it would be saved)."""
    import ccmpc.analysis.plots as plots

    drawn = []
    monkeypatch.setattr(plots, "save_figure", lambda fig, path: drawn.append(fig))
    plot(arrays, Path("unused.png"), "team")
    return drawn[0]


@pytest.mark.parametrize("plot_name", ["plot_top", "plot_3d"])
def test_a_small_team_gets_the_papers_colours_and_a_legend(monkeypatch, plot_name):
    import ccmpc.analysis.plots as plots

    fig = _drawn(monkeypatch, getattr(plots, plot_name), _team(3))
    ax = fig.axes[0]
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert labels == ["UAV 1", "UAV 2", "UAV 3"] and len(fig.axes) == 1
    assert [line.get_color() for line in ax.get_lines()[:1]] == ["red"]


@pytest.mark.parametrize("plot_name", ["plot_top", "plot_3d"])
def test_a_swarm_gets_a_colour_bar_not_a_legend_of_a_hundred(monkeypatch, plot_name):
    import matplotlib.colors as mcolors

    import ccmpc.analysis.plots as plots

    fig = _drawn(monkeypatch, getattr(plots, plot_name), _team(100))
    ax, bar = fig.axes
    assert ax.get_legend() is None
    assert bar.get_ylabel() == "UAV (1 to 100)"
    colours = plots.uav_colors(100)
    assert len({mcolors.to_hex(c) for c in colours}) > 50  # distinguishable along the map
    assert mcolors.to_hex(colours[0]) != mcolors.to_hex(colours[-1])


def test_the_colours_switch_to_the_map_above_the_legend_limit():
    import ccmpc.analysis.plots as plots

    assert plots.uav_colors(plots.LEGEND_LIMIT) == plots.UAV_COLORS
    assert plots.uav_colors(plots.LEGEND_LIMIT + 1)[0] != plots.UAV_COLORS[0]


def test_the_animation_has_one_frame_per_period_and_every_uav(tmp_path):
    from PIL import Image

    import ccmpc.analysis.plots as plots

    arrays = _team(12, steps=21)  # 2 s at 0.1 s: a frame every 0.2 s -> 11 frames
    path = plots.animate(arrays, tmp_path / "team.gif")
    with Image.open(path) as gif:
        assert gif.n_frames == 11
        gif.seek(10)
        frame = gif.convert("RGB")
    # the last frame differs from the first: the UAVs and their trails moved
    with Image.open(path) as gif:
        first = gif.convert("RGB")
    assert frame.tobytes() != first.tobytes()
