"""The hand-written fast paths of the canonicaliser are exact: ENU equals pymap3d bit for bit (so far below the
1 mm requirement), unwrap equals numpy's, the resampling kernels equal numpy's searchsorted / interp."""
from __future__ import annotations

import numpy as np
import pymap3d
import pytest

from pipeline.flightlogs._resample import interp_rows, valid_grid
from pipeline.flightlogs.core import _enu, unwrap, wrap_pi
from tests.flightlogs import writers as W


@pytest.mark.parametrize("origin", [(47.5726, -122.6266, 0.0), (-33.86, 151.21, 58.0), (0.0, 0.0, 0.0),
                                    (89.99, 179.99, -30.0), W.ORIGIN])
def test_enu_is_pymap3d_geodetic2enu(origin):
    rng = np.random.default_rng(7)
    n = 200_003  # several chunks, two threads, a ragged last chunk
    lat = np.clip(origin[0] + rng.normal(0, 0.2, n), -90, 90)
    lon = origin[1] + rng.normal(0, 0.2, n)
    alt = rng.normal(100, 300, n)
    got = _enu(lat, lon, alt, origin)
    ref = pymap3d.geodetic2enu(lat, lon, alt, *origin)
    for g, r in zip(got, ref):
        np.testing.assert_array_equal(g, r)  # bit-identical, hence well within 1 mm
    small = _enu(lat[:5], lon[:5], alt[:5], origin)  # the single-threaded path
    for g, r in zip(small, ref):
        np.testing.assert_array_equal(g, r[:5])


def test_unwrap_and_wrap_pi_match_numpy():
    rng = np.random.default_rng(3)
    for trial in range(60):
        n = int(rng.integers(1, 5000))
        p = rng.uniform(-np.pi, np.pi, n) if trial % 2 else np.cumsum(rng.normal(0, 2.5, n))
        if n > 3:
            p[1], p[2] = p[0] + np.pi, p[0]  # exact +-pi steps (numpy's boundary rule)
        np.testing.assert_array_equal(unwrap(p), np.unwrap(p))
        u = np.unwrap(p)
        ref = u.copy()
        out = (ref < -np.pi) | (ref >= np.pi)
        ref[out] = (ref[out] + np.pi) % (2 * np.pi) - np.pi
        np.testing.assert_array_equal(wrap_pi(u), ref)
        np.testing.assert_array_equal(wrap_pi(u + 40 * np.pi), wrap_pi(u + 40 * np.pi))
    big = np.unwrap(np.cumsum(rng.normal(0, 3, 1000))) + 100.0  # every element outside [-pi, pi)
    ref = (big + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_array_equal(wrap_pi(big), ref)


def _valid_reference(tg, tv, gap_s):
    """The definition: exactly on a raw stamp, or between two closer than gap_s (numpy searchsorted)."""
    n = tv.shape[0]
    i = np.searchsorted(tv, tg - 1e-6, side="left")
    ic = np.minimum(i, n - 1)
    exact = (i < n) & (np.abs(tv[ic] - tg) <= 1e-6)
    inside = (i > 0) & (i < n) & ((tv[ic] - tv[np.maximum(i - 1, 0)]) <= gap_s)
    return exact | inside


def test_resampling_kernels_equal_numpy_bit_for_bit():
    rng = np.random.default_rng(1)
    for trial in range(300):
        tv = np.unique(np.round(np.cumsum(rng.exponential(0.1, int(rng.integers(1, 400)))), int(rng.integers(1, 4))))
        if trial % 3 == 0:
            tv = np.arange(tv.size) / 10.0          # on the grid
        tg = np.arange(int(rng.integers(1, 500))) / 10.0 - (0.3 if trial % 2 else 0.0)
        fp = rng.normal(size=(3, tv.size))
        fp[0, ::7] = -0.0                            # signed zeros survive exactly as in numpy
        if trial % 5 == 0:
            fp[1, ::11] = np.inf                     # numpy's NaN retry rules
        np.testing.assert_array_equal(valid_grid(tg, tv, 0.5), _valid_reference(tg, tv, 0.5))
        out = interp_rows(tg, tv, fp)
        for r in range(3):
            np.testing.assert_array_equal(out[r].view(np.int64), np.interp(tg, tv, fp[r]).view(np.int64))


def test_yaw_interval_is_half_open_minus_pi_to_pi():
    """docs/design.md: yaw in [-pi, pi) — due west is -pi, never +pi."""
    out = wrap_pi(np.array([np.pi, -np.pi, 3 * np.pi, 0.5, -0.5 - 2 * np.pi]))
    np.testing.assert_allclose(out, [-np.pi, -np.pi, -np.pi, 0.5, -0.5])
    assert np.all((out >= -np.pi) & (out < np.pi))
