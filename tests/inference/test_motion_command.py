"""Issue 24 §3: what a motion letter commands. By default every letter flies the expert's field at cruise speed (its
gain is what it changes): the expert never commanded a slow speed, its slow letters are slow because of the taper
near a target and the acceleration limit, which the field and the truth reproduce; `command_speed: letter` commands
the letter's observed mean speed (the old behaviour, which counted them twice)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.control.field import R_DSAT, R_KATT, R_V
from pipeline.inference import Planner
from pipeline.scenarios import MissionInstance

INST = MissionInstance(depot=[500.0, 500.0, 200.0], targets=[[900.0, 500.0, 200.0]], n_uavs=1)


@pytest.fixture(scope="module")
def planner(small_wm):
    return Planner(small_wm)


def _speeds(level, par, att, rep):
    return np.array([np.linalg.norm(level.command(i, att, rep, par)) for i in range(1, level.K) if level.valid[i]])


def test_every_letter_commands_cruise_far_from_the_goal_and_tapers_like_the_expert(planner):
    lvl = planner.motion
    assert lvl.cfg.command_speed == "cruise"
    par = planner.field_params(INST)
    ks = par[R_KATT] * par[R_DSAT]
    far = np.array([ks, 0.0, 0.0])                    # the attraction's saturated magnitude, no repulsion
    assert _speeds(lvl, par, far, np.zeros(3)) == pytest.approx(par[R_V])
    near = far * (5.0 / par[R_DSAT])                  # 5 m from the waypoint: the expert's field gives 5/15 of cruise
    assert _speeds(lvl, par, near, np.zeros(3)) == pytest.approx(par[R_V] * 5.0 / par[R_DSAT])


def test_letter_speeds_are_the_old_behaviour_and_slower(planner, small_wm):
    cfg = dataclasses.replace(planner.config, motion=dataclasses.replace(planner.config.motion, command_speed="letter"))
    lvl = Planner(small_wm, cfg).motion
    par = planner.field_params(INST)
    far = np.array([par[R_KATT] * par[R_DSAT], 0.0, 0.0])
    got = _speeds(lvl, par, far, np.zeros(3))
    want = np.minimum(lvl.speed[1:][lvl.valid[1:]], par[R_V] * 1.2)
    assert got == pytest.approx(want) and got.min() < 0.5 * par[R_V]
