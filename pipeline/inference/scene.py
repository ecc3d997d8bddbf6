"""Per-instance arrays every level reuses: distances, obstacle-leg lengths, spatial letters and angles."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.geometry import obstacle_matrix, segment_inside_length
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
        return cls(instance, D, O, xy, letters, theta)

    def with_target(self, instance: MissionInstance, grid) -> Scene:
        """The scene of ``instance`` = this scene's instance with one target appended (id N+1), extended by
        one row and column instead of being rebuilt (the new-target path must stay well under 1 ms)."""
        n1 = self.D.shape[0]
        if instance.n_targets != n1:
            raise ValueError(f"with_target: instance has {instance.n_targets} targets, expected {n1}")
        nodes = instance.nodes[:, :2]
        p = nodes[-1]
        d = np.hypot(nodes[:, 0] - p[0], nodes[:, 1] - p[1])
        D = np.zeros((n1 + 1, n1 + 1))
        D[:n1, :n1] = self.D
        D[-1, :] = d
        D[:, -1] = d
        O = np.zeros((n1 + 1, n1 + 1))
        O[:n1, :n1] = self.O
        so = instance.static_obstacles
        if len(so):
            circles = np.array(so[:, :3], dtype=np.float64)
            circles[:, 2] += instance.d_min_obs
            o = segment_inside_length(nodes[:n1], np.broadcast_to(p, (n1, 2)), circles)   # as obstacle_matrix: i < new
            O[-1, :n1] = o
            O[:n1, -1] = o
        xy = nodes - instance.depot[None, :2]
        letters = np.concatenate((self.letters, grid.letters(xy[-1:, 0], xy[-1:, 1]).astype(np.int64)))
        theta = np.concatenate((self.theta, [np.arctan2(xy[-1, 1], xy[-1, 0])]))
        return Scene(instance, D, O, xy, letters, theta)
