"""Per-instance arrays every level reuses: distances, obstacle-leg lengths, spatial letters and angles."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from pipeline.geometry import _inside_lengths, inflated, obstacle_matrix
from pipeline.scenarios import MissionInstance

__all__ = ["Scene", "letter_centres"]


def letter_centres(grid) -> np.ndarray:
    """(n_letters, 2) depot-relative centre of every polar-grid cell: centre angle of the sector and the
    area-weighted mean radius of the ring (the outer ring is closed at ``r_max``)."""
    edges = np.r_[grid.ring_edges, grid.r_max]
    r1, r2 = edges[:-1], edges[1:]
    rad = (2.0 / 3.0) * (r2 ** 3 - r1 ** 3) / np.maximum(r2 ** 2 - r1 ** 2, 1e-12)
    ids = np.arange(grid.n_letters)
    ang = grid.centre_angle(ids)
    r = rad[ids // grid.k_theta]
    return np.column_stack([r * np.cos(ang), r * np.sin(ang)])


@dataclass(frozen=True, eq=False)
class Scene:
    instance: MissionInstance
    D: np.ndarray          # (N+1, N+1) horizontal distances, depot = 0
    O: np.ndarray          # (N+1, N+1) length of each leg inside the obstacles inflated by d_min_obs
    xy: np.ndarray         # (N+1, 2) depot-relative coordinates (xy[0] = 0)
    letters: np.ndarray    # (N+1,) spatial letter of every node (depot: -1)
    theta: np.ndarray      # (N+1,) polar angle about the depot
    circles: np.ndarray    # (S, 3) the static obstacles inflated by d_min_obs

    @property
    def n(self) -> int:
        return self.D.shape[0] - 1

    def leg_cost(self, w_obs: float) -> np.ndarray:
        """The obstacle-aware leg cost ``D + w_obs · O`` (:func:`pipeline.geometry.leg_costs` on this scene)."""
        return self.D + w_obs * self.O

    @classmethod
    def build(cls, instance: MissionInstance, grid) -> Scene:
        nodes = instance.nodes[:, :2]
        D = instance.distance_matrix()
        O = obstacle_matrix(nodes, instance.static_obstacles, instance.d_min_obs)
        xy = nodes - instance.depot[None, :2]
        letters = np.r_[-1, grid.letters(xy[1:, 0], xy[1:, 1])].astype(np.int64)
        theta = np.arctan2(xy[:, 1], xy[:, 0])
        return cls(instance, D, O, xy, letters, theta, inflated(instance.static_obstacles, instance.d_min_obs))

    def with_target(self, instance: MissionInstance, grid) -> Scene:
        """The scene of ``instance`` = this scene's instance with one target appended (id N+1), extended by
        one row and column instead of being rebuilt, in one kernel (the new-target path must stay well under
        1 ms); equal to :meth:`build` on ``instance`` bit for bit (a test checks it)."""
        n1 = self.D.shape[0]
        if instance.n_targets != n1:
            raise ValueError(f"with_target: instance has {instance.n_targets} targets, expected {n1}")
        D, O, xy, letters, theta = _extend(self.D, self.O, self.xy, self.letters, self.theta, instance.targets,
                                           instance.depot, self.circles, grid.ring_edges, int(grid.k_theta),
                                           2 * np.pi / grid.k_theta)
        return Scene(instance, D, O, xy, letters, theta, self.circles)


@njit(cache=True)
def _extend(D, O, xy, letters, theta, targets, depot, circles, ring_edges, k_theta, sector_width):
    """The arrays of :class:`Scene` grown by the last of ``targets``: its distances and obstacle-leg lengths to
    every node (legs i -> new, as :func:`~pipeline.geometry.obstacle_matrix` orients them), depot-relative
    position, spatial letter (:meth:`pipeline.symbols.spatial.PolarGrid.letters`, numpy's ``mod`` and
    ``searchsorted`` written out) and polar angle."""
    n1 = D.shape[0]
    px, py = targets[n1 - 1, 0], targets[n1 - 1, 1]
    D2 = np.zeros((n1 + 1, n1 + 1))
    O2 = np.zeros((n1 + 1, n1 + 1))
    D2[:n1, :n1] = D
    O2[:n1, :n1] = O
    a = np.empty((n1, 2))
    b = np.empty((n1, 2))
    for i in range(n1):
        x = depot[0] if i == 0 else targets[i - 1, 0]
        y = depot[1] if i == 0 else targets[i - 1, 1]
        d = np.hypot(x - px, y - py)
        D2[n1, i] = d
        D2[i, n1] = d
        a[i, 0], a[i, 1], b[i, 0], b[i, 1] = x, y, px, py
    if circles.shape[0]:
        o = _inside_lengths(a, b, circles)
        for i in range(n1):
            O2[n1, i] = o[i]
            O2[i, n1] = o[i]
    xy2 = np.empty((n1 + 1, 2))
    xy2[:n1] = xy
    dx, dy = px - depot[0], py - depot[1]
    xy2[n1, 0], xy2[n1, 1] = dx, dy
    ring = -1
    rad = np.hypot(dx, dy)
    for e in range(ring_edges.shape[0]):
        if ring_edges[e] <= rad:
            ring = e
    two_pi = 2 * np.pi
    ang = np.arctan2(dy, dx)
    m = np.fmod(ang, two_pi)
    if m != 0.0 and (m < 0.0) != (two_pi < 0.0):
        m += two_pi
    s = min(int(np.floor(m / sector_width)), k_theta - 1)
    letters2 = np.empty(n1 + 1, np.int64)
    letters2[:n1] = letters
    letters2[n1] = ring * k_theta + s
    theta2 = np.empty(n1 + 1)
    theta2[:n1] = theta
    theta2[n1] = ang
    return D2, O2, xy2, letters2, theta2
