"""The safety shield of a commanded velocity (docs/design.md, "Separation is a guarantee"): the last step of a
motion level's command, every tick, on the UAV's estimate.

For every obstacle (static, and dynamic at time t) and every other airborne UAV, the gap is
the estimated distance beyond the safety distance (d_min_obs to an obstacle boundary, d_min to a UAV) less a
margin (``margin`` metres plus ``k_sigma`` position standard deviations of both estimates). The command's speed of
approach towards it (relative to the obstacle's or the other UAV's estimated velocity) is limited to the speed v
from which a UAV with a velocity lag ``tau`` and a braking deceleration ``brake`` stops within the gap,
v tau + v² / (2 brake) = gap; a negative gap commands a retreat at gap / RETREAT_S. An excess is removed along the
line of centres only, so the UAV keeps sliding past. The constraints are applied in turn, SWEEPS times, then the
speed limit. A command that already respects them is returned unchanged (bit for bit).

The depot pad: the separation statistics exempt a pair while either UAV is within ``depot_r`` of the depot (the
shared take-off and landing area). The shield is stricter: only a *landing* UAV (its leg ends at the depot) inside
the pad ignores the others inside it (so that UAVs coming home do not hold each other off the pad). A UAV taking off
keeps its distance to one ahead of it, so the two do not leave the pad closer than d_min (measured: a UAV right
behind a slow one left the pad 10 m from it when the pad was exempt for both).
"""
from __future__ import annotations

import math

from numba import njit

__all__ = ["shield", "allowed_approach", "SWEEPS", "RETREAT_S"]

SWEEPS = 3          # passes over the constraints (a correction for one may violate another)
RETREAT_S = 1.0     # a negative gap is closed in this many seconds [s]


@njit(cache=True)
def allowed_approach(gap: float, tau: float, brake: float) -> float:
    """The largest approach speed [m/s] from which the UAV stops within ``gap`` [m] (lag ``tau``, deceleration
    ``brake``): the positive root of v tau + v² / (2 brake) = gap, or gap / RETREAT_S (a retreat) for gap <= 0."""
    if gap <= 0.0:
        return gap / RETREAT_S
    return brake * (-tau + math.sqrt(tau * tau + 2.0 * gap / brake))


@njit(cache=True)
def _limit(u, nx, ny, nz, vox, voy, voz, v_allow):
    """Remove the excess of u's approach speed (towards -n, relative to velocity vo) over v_allow, along n."""
    approach = -((u[0] - vox) * nx + (u[1] - voy) * ny + (u[2] - voz) * nz)
    if approach > v_allow:
        e = approach - v_allow
        u[0] += e * nx
        u[1] += e * ny
        u[2] += e * nz
        return True
    return False


@njit(cache=True)
def shield(u, p, sigma, t, static, dynamic, others_p, others_v, others_sigma, depot, d_min, d_min_obs, depot_r,
           v_max, tau, brake, margin, k_sigma, landing):
    """The shielded command of a UAV at estimated position ``p`` (std ``sigma`` [m]) commanded ``u`` (module
    docstring); ``others_*``: the other airborne UAVs' estimates; ``landing``: its leg ends at the depot. Returns a
    new array."""
    out = u.copy()
    changed = False
    in_pad = math.hypot(p[0] - depot[0], p[1] - depot[1]) < depot_r
    m_own = margin + k_sigma * sigma
    for _ in range(SWEEPS):
        hit = False
        for o in range(static.shape[0] + dynamic.shape[0]):
            if o < static.shape[0]:
                cx, cy, r, vox, voy = static[o, 0], static[o, 1], static[o, 2], 0.0, 0.0
            else:
                k = o - static.shape[0]
                cx = dynamic[k, 0] + dynamic[k, 3] * t
                cy = dynamic[k, 1] + dynamic[k, 4] * t
                r, vox, voy = dynamic[k, 2], dynamic[k, 3], dynamic[k, 4]
            dx, dy = p[0] - cx, p[1] - cy
            dist = math.hypot(dx, dy)
            if dist < 1e-9:
                continue
            gap = dist - r - d_min_obs - m_own
            if _limit(out, dx / dist, dy / dist, 0.0, vox, voy, 0.0, allowed_approach(gap, tau, brake)):
                hit = True
        for j in range(others_p.shape[0]):
            q = others_p[j]
            if landing and in_pad and math.hypot(q[0] - depot[0], q[1] - depot[1]) < depot_r:
                continue                         # landing on the shared pad, where the other is
            dx, dy, dz = p[0] - q[0], p[1] - q[1], p[2] - q[2]
            dist = math.sqrt(dx * dx + dy * dy + dz * dz)
            if dist < 1e-9:
                continue
            gap = dist - d_min - m_own - k_sigma * others_sigma[j]
            if _limit(out, dx / dist, dy / dist, dz / dist, others_v[j, 0], others_v[j, 1], others_v[j, 2],
                      allowed_approach(gap, tau, brake)):
                hit = True
        changed = changed or hit
        if not hit:
            break
    if changed:
        s = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
        if s > v_max:
            out *= v_max / s
    return out
