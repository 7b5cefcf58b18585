"""Figures in the style of the paper: 3D view (Figs. 4/5), top view (Figs. 6/7), GIF.

Colours follow the paper: UAV 1 red, 2 green, 3 purple, 4 blue, 5 orange;
obstacles are blue ellipsoids drawn at a few snapshot times, targets are
marked with crosses. A team of more than :data:`LEGEND_LIMIT` UAVs is coloured
by UAV index along a colour map, with a colour bar instead of a legend of one
entry per UAV, and drawn with thinner lines, so that a swarm of a hundred stays
readable.

The figures are :class:`matplotlib.figure.Figure` objects drawn without pyplot,
so importing or calling this module never selects or switches the caller's
matplotlib backend and leaves no figure open in pyplot's state.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from ccmpc.files import atomic_path

__all__ = [
    "LEGEND_LIMIT",
    "UAV_COLORS",
    "animate",
    "plot_3d",
    "plot_calibration",
    "plot_top",
    "save_figure",
    "uav_colors",
]

UAV_COLORS = ["red", "green", "purple", "blue", "orange", "brown", "olive", "cyan"]
#: teams up to this size get the paper's colours and a legend; larger ones a colour map
LEGEND_LIMIT = len(UAV_COLORS)
#: the colour map of a larger team, by UAV index
TEAM_COLORMAP = "viridis"


def uav_colors(n: int) -> list:
    """One colour per UAV: the paper's for up to :data:`LEGEND_LIMIT` UAVs, else
    :data:`TEAM_COLORMAP` sampled from UAV 1 to UAV n."""
    if n <= LEGEND_LIMIT:
        return UAV_COLORS[:n]
    cmap = colormaps[TEAM_COLORMAP]
    return [cmap(i / (n - 1)) for i in range(n)]


def _team_key(fig: Figure, ax, n: int, **legend) -> None:
    """A legend of the UAVs for a small team, a colour bar of the UAV index otherwise."""
    if n <= LEGEND_LIMIT:
        ax.legend(fontsize=8, **legend)
        return
    mappable = ScalarMappable(Normalize(1, n), colormaps[TEAM_COLORMAP])
    bar = fig.colorbar(mappable, ax=ax, shrink=0.7, pad=0.02)
    bar.set_label(f"UAV (1 to {n})")


def _line_width(n: int, small: float) -> float:
    """Thinner trajectories for a larger team."""
    return small if n <= LEGEND_LIMIT else max(0.4, small * 0.5)


def _ellipsoid_mesh(center, axes, rotation, n=16):
    u = np.linspace(0, 2 * np.pi, n)
    v = np.linspace(0, np.pi, n // 2)
    x = np.outer(np.cos(u), np.sin(v)) * axes[0]
    y = np.outer(np.sin(u), np.sin(v)) * axes[1]
    z = np.outer(np.ones_like(u), np.cos(v)) * axes[2]
    pts = np.stack([x, y, z], axis=-1) @ rotation  # body -> world: R^T p, as rows
    return (pts[..., 0] + center[0], pts[..., 1] + center[1], pts[..., 2] + center[2])


#: obstacles are drawn where their centre lies within this distance (m, x-y) of the box
#: around the UAVs' paths and targets: a fast obstacle's far-away stretches would
#: otherwise set the figure's extent and shrink the team to a dot
NEAR_TEAM = 3.0


def _team_box(arrays: dict, margin: float = NEAR_TEAM) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) x-y corners of the UAVs' positions and targets, ``margin`` (m) around."""
    every = np.concatenate([arrays["p"][..., :2].reshape(-1, 2),
                            arrays["target"][..., :2].reshape(-1, 2)])  # fmt: skip
    return every.min(axis=0) - margin, every.max(axis=0) + margin


def _near_team(arrays: dict, k: int, o: int) -> bool:
    """Whether obstacle o's centre at step k lies within NEAR_TEAM of the team's box."""
    lo, hi = _team_box(arrays)
    c = arrays["obstacle_p"][k, o, :2]
    return bool(np.all(c >= lo) and np.all(c <= hi))


def _fill_obstacles_top(ax, arrays: dict, k: int, alpha: float) -> None:
    """The obstacles near the team at step ``k`` as filled shadows on the x-y plane."""
    for o in range(arrays["obstacle_axes"].shape[0]):
        if not _near_team(arrays, k, o):
            continue
        X, Y, _ = _ellipsoid_mesh(
            arrays["obstacle_p"][k, o],
            arrays["obstacle_axes"][o],
            arrays["obstacle_rotation"][o],
            n=32,
        )
        ax.fill(X.ravel(), Y.ravel(), color="tab:blue", alpha=alpha)


def _snapshots(t: np.ndarray, count: int, fraction: float = 1.0) -> list[int]:
    """Indices of ``count`` times spread over the first ``fraction`` of the run."""
    return [int(k) for k in np.linspace(0, (t.size - 1) * fraction, count)]


def plot_3d(arrays: dict, path: Path, title: str = "", snapshots: int = 5) -> None:
    """Fig. 4/5 style: trajectories in 3D, obstacles at snapshot times (where they are
    near the team, :data:`NEAR_TEAM`), targets."""
    t, p = arrays["t"], arrays["p"]
    fig = Figure(figsize=(8, 6.5))
    ax = fig.add_subplot(projection="3d")
    n = p.shape[1]
    colors, lw = uav_colors(n), _line_width(n, 1.4)
    for i, c in enumerate(colors):
        ax.plot(p[:, i, 0], p[:, i, 1], p[:, i, 2], color=c, lw=lw, label=f"UAV {i + 1}")
    marker = 18 if n <= LEGEND_LIMIT else 6
    ax.scatter(*p[0].T, color=colors, marker="o", s=marker)
    ax.scatter(*arrays["target"][-1].T, color=colors, marker="x", s=marker * 2.8)
    for k in _snapshots(t, snapshots, fraction=0.7):
        alpha = 0.15 + 0.45 * k / max(1, t.size - 1)
        for o in range(arrays["obstacle_axes"].shape[0]):
            if not _near_team(arrays, k, o):
                continue
            X, Y, Z = _ellipsoid_mesh(
                arrays["obstacle_p"][k, o],
                arrays["obstacle_axes"][o],
                arrays["obstacle_rotation"][o],
            )
            ax.plot_surface(X, Y, Z, color="tab:blue", alpha=alpha, linewidth=0)
            ax.text(
                *arrays["obstacle_p"][k, o] + np.array([0, 0, 0.5]),
                f"{t[k]:.0f}s",
                fontsize=7,
                color="tab:blue",
            )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_zlim(-1.5, 1.5)
    xr, yr = np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim())
    ax.set_box_aspect((xr, yr, 3.0))  # equal scale on all axes: ellipsoids keep their shape
    ax.view_init(elev=35, azim=-120)
    _team_key(fig, ax, n, loc="upper left")
    ax.set_title(title)
    fig.tight_layout()
    save_figure(fig, path)


def plot_top(arrays: dict, path: Path, title: str = "", snapshots: int = 5) -> None:
    """Fig. 6/7 style: top view (x-y) with the formation at snapshot times."""
    t, p = arrays["t"], arrays["p"]
    fig = Figure(figsize=(9, 5))
    ax = fig.subplots()
    n = p.shape[1]
    colors, lw = uav_colors(n), _line_width(n, 1.2)
    for i, c in enumerate(colors):
        ax.plot(p[:, i, 0], p[:, i, 1], color=c, lw=lw, label=f"UAV {i + 1}")
        ax.plot(arrays["target"][:, i, 0], arrays["target"][:, i, 1], color=c, lw=lw / 2, ls=":")
    for k in _snapshots(t, snapshots):
        ax.scatter(
            p[k, :, 0],
            p[k, :, 1],
            c=colors,
            s=25 if n <= LEGEND_LIMIT else 8,
            edgecolors="k",
            linewidths=0.5,
            zorder=3,
        )
        ax.annotate(f"{t[k]:.0f} s", p[k, 0, :2] + np.array([0, 0.25]), fontsize=8)
        _fill_obstacles_top(ax, arrays, k, alpha=0.08)
    ax.set_aspect("equal", adjustable="datalim")  # fill the box, whatever the extent
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    _team_key(fig, ax, n, loc="best")
    ax.set_title(title)
    fig.tight_layout()
    save_figure(fig, path)


def save_figure(fig: Figure, path: Path, dpi: int = 110) -> None:
    """Save ``fig`` to ``path`` atomically (format from the suffix)."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi)


#: predicted probabilities below this are drawn at it (left-pointing markers)
CALIBRATION_X_FLOOR = 1e-8


def plot_calibration(report: dict, path: Path) -> Path:
    """The calibration curve (calibration.json, :mod:`ccmpc.analysis.calibration`):
    one panel per method, one series per group of swept settings. x: the bin's
    mean predicted stage-0 violation probability (log); y: the empirical
    frequency with its Wilson 95 % interval (log; a bin without violation shows
    the interval's upper end as a down-pointing marker); y = x dashed; each
    delta as a vertical dotted line in its group's colour. Empty bins are left out."""
    from ccmpc.analysis.calibration import plot_position
    from ccmpc.analysis.groups import params_label

    methods = sorted({m["method"] for g in report["groups"] for m in g["methods"]})
    fig = Figure(figsize=(5.4 * max(1, len(methods)), 6.2))
    axes = np.atleast_1d(fig.subplots(1, max(1, len(methods)), squeeze=False)[0])
    colors = [f"C{i}" for i in range(10)]
    for ax, method in zip(axes, methods, strict=False):
        for g, color in zip(report["groups"], colors * 10, strict=False):
            label = params_label(g["params"]) if g["params"] else "all runs"
            for m in g["methods"]:
                if m["method"] == method:
                    _calibration_series(ax, m["bins"], color, label, plot_position)
            for delta in g.get("deltas", []) if _uses_delta(method) else []:
                ax.axvline(delta, color=color, ls=":", lw=1.2, label=f"delta = {delta:g}")
        ax.plot([CALIBRATION_X_FLOOR, 1], [CALIBRATION_X_FLOOR, 1], "k--", lw=1, label="y = x")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(CALIBRATION_X_FLOOR / 2, 1.5)
        ax.set_ylim(top=1.5)
        ax.set_xlabel("predicted stage-0 violation probability (bin mean)")
        ax.set_ylabel("empirical frequency in the violating half-space")
        ax.set_title(method + ("" if _uses_delta(method) else " (delta not used)"))
        ax.grid(alpha=0.3, which="both")
        handles, labels = ax.get_legend_handles_labels()
        unique = dict(zip(labels, handles, strict=True))
        ax.legend(
            unique.values(),
            unique.keys(),
            fontsize=7,
            loc="upper center",
            bbox_to_anchor=(0.5, -0.14),
            ncol=2,
        )
    fig.tight_layout()
    save_figure(fig, path)
    return path


def _uses_delta(method: str) -> bool:
    """Whether the method's constraint depends on delta (a chance margin); unknown: yes."""
    from ccmpc.avoidance.registry import get_method
    from ccmpc.errors import ConfigError

    try:
        return get_method(method).chance_margin
    except ConfigError:  # a method of another ccmpc version: draw the line
        return True


def _calibration_series(ax, bins: list, color: str, label: str, position) -> None:
    """One pooled curve: points with 95 % bars (the bootstrap over runs where the
    bin has it, else Wilson), upper bounds where nothing happened."""
    x, y, lo, hi, zero_x, zero_hi, clipped = [], [], [], [], [], [], []
    kinds = set()
    for b in bins:
        if not b["samples"]:
            continue  # an empty bin is no evidence: left out, not drawn at 0
        pos = position(b["bin"][0], b["bin"][1], b["mean_predicted"])
        clipped.append(pos < CALIBRATION_X_FLOOR)
        pos = max(pos, CALIBRATION_X_FLOOR)
        interval = b.get("run_bootstrap95") or [None, None]
        kind = "run bootstrap"
        if interval[0] is None or not b["violations"]:  # no violation: Wilson's upper bound
            interval, kind = b["wilson95"], "Wilson"
        kinds.add(kind)
        if b["violations"]:
            f = b["empirical_frequency"]
            x.append(pos)
            y.append(f)
            lo.append(f - max(interval[0], f * 1e-3))  # a bar to 0 runs off the log axis
            hi.append(interval[1] - f)
        else:
            zero_x.append(pos)
            zero_hi.append(interval[1])
    what = " / ".join(sorted(kinds))
    if x:
        ax.errorbar(x, y, yerr=[lo, hi], fmt="o", color=color, capsize=3,
                    label=f"{label}: frequency ({what} 95 %)")  # fmt: skip
    if zero_x:
        ax.scatter(zero_x, zero_hi, marker="v", facecolors="none", edgecolors=color,
                   label=f"{label}: no violation, upper 95 % bound")  # fmt: skip
    if any(clipped):
        ax.annotate(
            f"bin means < {CALIBRATION_X_FLOOR:g} drawn at {CALIBRATION_X_FLOOR:g}",
            (0.02, 0.02),
            xycoords="axes fraction",
            fontsize=7,
        )


def _top_shadow(arrays: dict, k: int, o: int) -> np.ndarray:
    """(m, 2) outline points of obstacle o's shadow on the x-y plane at step k."""
    X, Y, _ = _ellipsoid_mesh(
        arrays["obstacle_p"][k, o], arrays["obstacle_axes"][o], arrays["obstacle_rotation"][o], n=32
    )
    return np.column_stack([X.ravel(), Y.ravel()])


def _view_limits(arrays: dict) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) x-y corners that hold every UAV position and every obstacle position
    near the team (:data:`NEAR_TEAM`), 1 m around."""
    points = [arrays["p"][..., :2].reshape(-1, 2)]
    if arrays["obstacle_p"].size:
        lo, hi = _team_box(arrays)
        centres = arrays["obstacle_p"][..., :2].reshape(-1, 2)
        points.append(centres[np.all((centres >= lo) & (centres <= hi), axis=1)])
    every = np.concatenate(points)
    return every.min(axis=0) - 1, every.max(axis=0) + 1


def animate(arrays: dict, path: Path, fps: int = 20, seconds_per_frame: float = 0.2) -> Path:
    """Top-view animation; MP4 if ffmpeg is available and path ends in .mp4, else GIF.

    The artists are made once and updated each frame (one collection per kind of
    artist), so a frame costs about the same for a team of three as for a hundred."""
    import shutil

    from matplotlib import animation
    from matplotlib.patches import Polygon

    t, p = arrays["t"], arrays["p"]
    step = max(1, round(seconds_per_frame / (t[1] - t[0])))
    frames = list(range(0, t.size, step))
    fig = Figure(figsize=(6, 6))
    ax = fig.subplots()
    lo, hi = _view_limits(arrays)
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    n = p.shape[1]
    colors = uav_colors(n)
    diameters = 2 * np.asarray(arrays["uav_radius"], dtype=float)
    trails = ax.add_collection(LineCollection([], colors=colors, lw=1))
    bodies = ax.add_collection(
        EllipseCollection(
            diameters, diameters, np.zeros(n), units="xy", offsets=p[0, :, :2],
            offset_transform=ax.transData, facecolors=colors,
        )
    )  # fmt: skip
    targets = ax.scatter(*arrays["target"][0, :, :2].T, marker="x", color=colors, s=30)
    shadows = [
        ax.add_patch(Polygon(_top_shadow(arrays, 0, o), color="tab:blue", alpha=0.3))
        for o in range(arrays["obstacle_axes"].shape[0])
    ]
    title = ax.set_title("")

    def draw(k):
        trails.set_segments([p[: k + 1, i, :2] for i in range(n)])
        bodies.set_offsets(p[k, :, :2])
        targets.set_offsets(arrays["target"][k, :, :2])
        for o, shadow in enumerate(shadows):
            shadow.set_xy(_top_shadow(arrays, k, o))
        title.set_text(f"t = {t[k]:.1f} s")

    anim = animation.FuncAnimation(fig, draw, frames=frames)
    path = Path(path)
    if path.suffix == ".mp4" and shutil.which("ffmpeg"):
        writer = animation.FFMpegWriter(fps=fps)
    else:
        path = path.with_suffix(".gif")
        writer = animation.PillowWriter(fps=fps)
    with atomic_path(path) as tmp:
        anim.save(tmp, writer=writer)
    return path
