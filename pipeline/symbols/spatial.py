"""Spatial letters: a polar grid of K_θ sectors × K_r rings centred on the depot (DESIGN §5.2).

A point's letter is the id of its cell, ``ring * k_theta + sector``:

- sector ``s`` covers the angles ``[s, s + 1) · 2π / k_theta`` measured counter-clockwise from east
  (the +x axis of the local ENU frame);
- ring ``r`` covers the radii between ``edges[r]`` and ``edges[r + 1]``; the last ring extends to
  infinity (points beyond ``r_max`` fall into it). With ``spacing="area"`` the rings have equal area
  (``edges[r] = r_max · sqrt(r / k_r)``, so uniformly scattered targets fill the rings evenly), with
  ``"linear"`` equal width.

The readable label of a letter is the ring digit followed by the sector letter: ``"0a"`` is the
innermost ring, first sector counter-clockwise from east; ``"2c"`` the third ring, third sector.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

__all__ = ["SpatialGrid", "letter_label", "parse_letter"]


@dataclass(frozen=True)
class SpatialGrid:
    """Polar grid about ``(cx, cy)``; :meth:`letters` maps points to letter ids."""

    k_theta: int = 8
    k_r: int = 2
    r_max: float = 710.0
    spacing: str = "area"

    def __post_init__(self):
        if not 1 <= int(self.k_theta) <= 26:
            raise ValueError(f"k_theta: got {self.k_theta}, expected 1..26 (sectors are labelled a..z)")
        if not 1 <= int(self.k_r) <= 10:
            raise ValueError(f"k_r: got {self.k_r}, expected 1..10 (rings are labelled 0..9)")
        if not self.r_max > 0:
            raise ValueError(f"r_max: got {self.r_max}, expected > 0")
        if self.spacing not in ("area", "linear"):
            raise ValueError(f"spacing: got {self.spacing!r}, expected 'area' or 'linear'")

    @property
    def n_letters(self) -> int:
        return int(self.k_theta) * int(self.k_r)

    @functools.cached_property
    def ring_edges(self) -> np.ndarray:
        """Inner radius of every ring (``k_r`` values, the first is 0)."""
        frac = np.arange(self.k_r) / self.k_r
        return self.r_max * (np.sqrt(frac) if self.spacing == "area" else frac)

    def sector(self, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        ang = np.mod(np.arctan2(dy, dx), 2 * np.pi)
        s = np.floor(ang / (2 * np.pi / self.k_theta)).astype(np.int64)
        return np.minimum(s, self.k_theta - 1)  # guards ang == 2π after rounding

    def ring(self, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        rad = np.hypot(dx, dy)
        return (np.searchsorted(self.ring_edges, rad, side="right") - 1).astype(np.int64)

    def letters(self, x, y, cx: float | np.ndarray = 0.0, cy: float | np.ndarray = 0.0) -> np.ndarray:
        """Letter ids of points ``(x, y)`` about centres ``(cx, cy)`` (scalars or arrays, broadcast)."""
        dx = np.asarray(x, dtype=np.float64) - np.asarray(cx, dtype=np.float64)
        dy = np.asarray(y, dtype=np.float64) - np.asarray(cy, dtype=np.float64)
        return self.ring(dx, dy) * self.k_theta + self.sector(dx, dy)

    def label(self, letter: int) -> str:
        return letter_label(int(letter), self.k_theta)

    def centre_angle(self, letter: int | np.ndarray) -> np.ndarray:
        """Angle [rad, CCW from east] of the middle of a letter's sector."""
        s = np.asarray(letter) % self.k_theta
        return (s + 0.5) * 2 * np.pi / self.k_theta


def letter_label(letter: int, k_theta: int) -> str:
    ring, sector = divmod(int(letter), int(k_theta))
    return f"{ring}{chr(ord('a') + sector)}"


def parse_letter(label: str, k_theta: int) -> int:
    """Inverse of :func:`letter_label`."""
    if len(label) < 2 or not label[:-1].isdigit() or not "a" <= label[-1] < chr(ord("a") + k_theta):
        raise ValueError(f"spatial letter {label!r}: expected a ring digit and a sector letter a..")
    return int(label[:-1]) * int(k_theta) + (ord(label[-1]) - ord("a"))
