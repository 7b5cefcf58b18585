"""A fast obstacle's far-away stretches do not set a figure's extent: obstacles are
drawn where they come near the team, and the animation's view holds the team."""

from __future__ import annotations

import numpy as np
import pytest

from ccmpc.analysis import plots

pytestmark = pytest.mark.unit


def _arrays() -> dict:
    K, n = 40, 2
    p = np.zeros((K, n, 3))
    p[:, 0, 0] = np.linspace(0, 2, K)
    p[:, 1, 0] = np.linspace(0, 2, K) + 0.5
    obstacle = np.zeros((K, 1, 3))
    obstacle[:, 0, 0] = np.linspace(-40, 40, K)  # 80 m at 2 m per step: mostly far away
    return {
        "t": np.arange(K) * 0.1,
        "p": p,
        "target": p.copy(),
        "obstacle_p": obstacle,
        "obstacle_axes": np.full((1, 3), 0.3),
        "obstacle_rotation": np.eye(3)[None],
    }


def test_only_the_obstacle_positions_near_the_team_count():
    arrays = _arrays()
    near = [plots._near_team(arrays, k, 0) for k in range(arrays["t"].size)]
    centres = arrays["obstacle_p"][:, 0, 0]
    assert near == [bool(-plots.NEAR_TEAM <= c <= 2.5 + plots.NEAR_TEAM) for c in centres]
    assert 0 < sum(near) < len(near)
    lo, hi = plots._view_limits(arrays)
    assert lo[0] >= -plots.NEAR_TEAM - 1 and hi[0] <= 2.5 + plots.NEAR_TEAM + 1


def test_the_figures_keep_the_team_in_view(tmp_path):
    arrays = _arrays()
    plots.plot_top(arrays, tmp_path / "top.png")
    plots.plot_3d(arrays, tmp_path / "3d.png")
    assert (tmp_path / "top.png").stat().st_size > 0 and (tmp_path / "3d.png").stat().st_size > 0
