"""World model on three hand-written demonstrations: probabilities equal hand-computed values."""
from __future__ import annotations

import math

import numpy as np
import polars as pl
import pytest

from pipeline.io import read_table, write_table
from pipeline.schemas import validate
from pipeline.worldmodel import NOVELTY, NOVELTY_ID, PAIRS, Demonstrations, WorldModel, WorldModelConfig, summary

# quadrant letters: k_theta = 4, one ring -> "0a" NE, "0b" NW, "0c" SW, "0d" SE of the depot (0, 0)
CFG = WorldModelConfig(alpha=1.0, k_theta=4, k_r=1, r_max=1000.0, motion_max_len=4)

TARGETS = {  # mission -> [(x, y)] for target ids 1..
    0: [(10, 10), (20, 5), (-10, 10)],
    1: [(10, 10), (-10, 10), (-10, -10), (10, -10)],
    2: [(10, 10), (20, 5), (5, 20)],
}
PLANS = {  # mission -> uav -> visiting order
    0: {0: [1, 2], 1: [3]},
    1: {0: [1, 2], 1: [3, 4]},
    2: {0: [2, 1, 3]},
}
LETTERS = {  # (mission, uav) -> per leg, the window letters
    (0, 0): [[1, 1, 2], [2], [1, 3, 3]],
    (0, 1): [[1], [1, 2]],
    (1, 0): [[1, 2, 2], [2], [3]],
    (1, 1): [[1], [2], [1, 2]],
    (2, 0): [[1, 2], [2], [2], [3, 3]],
}


def _tables(split_of_extra: str | None = None):
    mids = sorted(TARGETS)
    missions = pl.DataFrame({
        "mission_id": mids, "split": ["train"] * len(mids), "depot_x": [0.0] * len(mids),
        "depot_y": [0.0] * len(mids), "depot_z": [200.0] * len(mids), "area_w": [100.0] * len(mids),
        "area_h": [100.0] * len(mids), "n_targets": [len(TARGETS[m]) for m in mids],
        "n_uavs_available": [2] * len(mids),
        "d_min": [20.0] * len(mids), "d_min_obs": [10.0] * len(mids), "cruise_speed": [15.0] * len(mids),
        "altitude": [200.0] * len(mids), "seed": list(range(len(mids)))})
    trows = [(m, i + 1, float(x), float(y), 200.0) for m in mids for i, (x, y) in enumerate(TARGETS[m])]
    targets = pl.DataFrame(trows, schema=["mission_id", "target_id", "x", "y", "z"], orient="row")
    prows = [(m, "expert", u, s, tid) for m in mids for u, order in PLANS[m].items() for s, tid in enumerate(order)]
    plans = pl.DataFrame(prows, schema=["mission_id", "planner", "uav_id", "seq", "target_id"], orient="row")
    srows = []
    for (m, u), legs in LETTERS.items():
        t = 0.0
        for leg, lets in enumerate(legs, start=1):
            for w, letter in enumerate(lets):
                srows.append(("sim", str(m), u, leg, w, t, t + 1.5, 10.0 + letter, 0.1 * letter, 0.01, 0.2 * leg,
                              50.0, 60.0 - letter, None, letter))
                t += 2.0
    seg = pl.DataFrame(srows, orient="row", schema=list(validate_schema_names()))
    # go through the real schemas: tables as the stages would read them
    return (pl.from_arrow(validate(missions.to_arrow(), "missions")),
            pl.from_arrow(validate(targets.to_arrow(), "targets")),
            pl.from_arrow(validate(plans.to_arrow(), "plans")), pl.from_arrow(validate(seg.to_arrow(), "segments")))


def validate_schema_names():
    from pipeline.schemas import schema

    return schema("segments").names


@pytest.fixture(scope="module")
def wm():
    missions, targets, plans, seg = _tables()
    return WorldModel.fit(Demonstrations(missions, targets, plans), seg, CFG)


def _p(wm, level, word, parent=None):
    return wm.p_ref(level, parent)[wm.symbol_id(level, word)]


def test_dictionaries_hold_the_hand_derived_words(wm):
    mission = dict(wm.dictionary("mission").select("word", "count").iter_rows())
    assert mission == {NOVELTY: 0, "0a": 2, "0b": 1, "0a+0b": 1, "0c+0d": 1}
    route = dict(wm.dictionary("route").select("word", "count").iter_rows())
    assert route == {NOVELTY: 0, "0a:cw": 1, "0b:col": 1, "0a-0b:ccw": 1, "0c-0d:ccw": 1, "0a:ccw": 1}
    motion = dict(wm.dictionary("motion").select("word", "count").iter_rows())
    assert motion == {NOVELTY: 0, "1.2": 5, "2": 5, "1": 2, "3": 2, "1.3": 1}
    assert dict(wm.dictionary("context").select("word", "count").iter_rows()) == {NOVELTY: 0, "N10/Q2": 2, "N10/Q1": 1}
    assert dict(wm.dictionary("phrase").select("word", "count").iter_rows()) == {
        NOVELTY: 0, "0a|0b": 1, "0a+0b|0c+0d": 1, "0a": 1}
    assert wm.dictionary("mission")["word"][0] == NOVELTY and wm.dictionary("mission")["count"][0] == 0


def test_mission_reference_equals_hand_values(wm):
    # Eq. mission_reference: n = 5 tours, K = 5 (four words + ∅), α = 1
    assert _p(wm, "mission", "0a") == pytest.approx(3 / 10, abs=1e-15)
    assert _p(wm, "mission", "0b") == pytest.approx(2 / 10, abs=1e-15)
    assert _p(wm, "mission", NOVELTY) == pytest.approx(1 / (5 + 1 * 5), abs=1e-15)  # α / (n + αK)


def test_mission_to_route_equals_hand_values(wm):
    # Eq. mission_to_route: row "0a" has n = 2 ("0a:cw", "0a:ccw"), K_route = 6
    assert _p(wm, "route", "0a:cw", parent="0a") == pytest.approx(2 / 8, abs=1e-15)
    assert _p(wm, "route", "0a:ccw", parent="0a") == pytest.approx(2 / 8, abs=1e-15)
    assert _p(wm, "route", "0b:col", parent="0a") == pytest.approx(1 / 8, abs=1e-15)
    assert _p(wm, "route", "0b:col", parent="0b") == pytest.approx(2 / 7, abs=1e-15)
    assert _p(wm, "route", NOVELTY, parent="0b") == pytest.approx(1 / 7, abs=1e-15)
    T = wm.transition("mission", "route")
    assert T[NOVELTY_ID] == pytest.approx(np.full(6, 1 / 6))  # unseen source: uniform


def test_route_to_motion_equals_hand_values(wm):
    # Eq. route_to_motion: "0a:cw" (mission 0, UAV 0) legs "1.2", "2", "1.3": n = 3, K_motion = 6
    assert _p(wm, "motion", "1.2", parent="0a:cw") == pytest.approx(2 / 9, abs=1e-15)
    assert _p(wm, "motion", "1", parent="0a:cw") == pytest.approx(1 / 9, abs=1e-15)
    # "0a:ccw" (mission 2): legs "1.2", "2", "2", "3": n = 4
    assert _p(wm, "motion", "2", parent="0a:ccw") == pytest.approx(3 / 10, abs=1e-15)
    assert _p(wm, "motion", NOVELTY, parent="0a:ccw") == pytest.approx(1 / 10, abs=1e-15)


def test_context_levels_equal_hand_values(wm):
    # P(Q_used | N bucket): three missions of N = 3..4 -> bucket N10; Q = 2, 2, 1; K = 3
    assert _p(wm, "q_used", 2, parent=4) == pytest.approx(3 / 6, abs=1e-15)
    assert _p(wm, "q_used", 1, parent="N10") == pytest.approx(2 / 6, abs=1e-15)
    # P(mission word | context N10/Q2): 4 tours, 4 distinct words, K = 5
    assert _p(wm, "mission", "0c+0d", parent=(3, 2)) == pytest.approx(2 / 9, abs=1e-15)
    assert _p(wm, "mission", "0a", parent="N10/Q1") == pytest.approx(2 / 6, abs=1e-15)
    # motion-letter bigrams within each UAV's window sequence; (1 -> 2) happens 6 times
    c = wm.counts("letter", "letter")
    assert c[wm.symbol_id("letter", 1), wm.symbol_id("letter", 2)] == 6
    assert c.sum() == sum(sum(len(leg) for leg in legs) - 1 for legs in LETTERS.values())


def test_every_row_of_every_matrix_sums_to_one(wm):
    for s, d in PAIRS:
        T = wm.transition(s, d)
        assert T.shape == (wm.size(s), wm.size(d))
        np.testing.assert_allclose(T.sum(axis=1), 1.0, rtol=0, atol=1e-12)
        assert (T > 0).all()
    for lvl in wm.levels():
        assert wm.p_ref(lvl).sum() == pytest.approx(1.0, abs=1e-12)


def test_unseen_words_map_to_novelty(wm):
    assert wm.symbol_id("mission", "0a+0c") == NOVELTY_ID
    assert wm.symbol_id("mission", ["0a", "0a"]) == wm.symbol_id("mission", "0a") != NOVELTY_ID
    assert wm.symbol_id("route", (["0d", "0d", "0a"], "cw")) == NOVELTY_ID
    assert wm.symbol_id("route", (["0a", "0a"], "cw")) == wm.symbol_id("route", "0a:cw")
    assert wm.symbol_id("motion", [1, 1, 2, 2]) == wm.symbol_id("motion", "1.2") != NOVELTY_ID
    assert wm.symbol_id("context", (50, 7)) == NOVELTY_ID
    # an unseen parent gives the uniform row
    assert wm.p_ref("route", parent="0d") == pytest.approx(np.full(wm.size("route"), 1 / wm.size("route")))


def test_cost_statistics_per_symbol(wm):
    mean, std = wm.cost("route", "0b:col", "length")
    assert mean == pytest.approx(2 * math.hypot(10, 10)) and std == 0.0
    assert wm.cost("route", "0b:col", "turn")[0] == pytest.approx(math.pi)
    # "0a" is flown twice: mission 0 (10,10)->(20,5) and mission 2 (20,5)->(10,10)->(5,20)
    l0 = math.hypot(10, 10) + math.hypot(10, 5) + math.hypot(20, 5)
    l2 = math.hypot(20, 5) + math.hypot(10, 5) + math.hypot(5, 10) + math.hypot(5, 20)
    mean, std = wm.cost("mission", "0a", "dist_per_target")
    assert mean == pytest.approx((l0 / 2 + l2 / 3) / 2) and std == pytest.approx(abs(l0 / 2 - l2 / 3) / 2)
    assert wm.cost("mission", "0a", "balance")[0] == pytest.approx((l0 / ((l0 + 2 * math.hypot(10, 10)) / 2) + 1) / 2)
    assert wm.cost("motion", "3", "n_windows") == (1.5, 0.5)
    assert math.isnan(wm.cost("motion", "9.9", "v")[0])
    assert NOVELTY_ID not in wm.cost_stats("mission")["id"].to_list()


def test_save_load_round_trips_exactly(wm, tmp_path):
    wm.save(tmp_path / "wm")
    back = WorldModel.load(tmp_path / "wm")
    assert back.equals(wm)
    for s, d in PAIRS:
        assert np.array_equal(back.transition(s, d), wm.transition(s, d))
    assert sorted(p.name for p in (tmp_path / "wm").iterdir()) == ["costs.parquet", "dictionaries.parquet",
                                                                  "matrices.npz", "meta.json"]
    # saving twice gives byte-identical files
    wm.save(tmp_path / "wm2")
    for name in ("costs.parquet", "dictionaries.parquet", "matrices.npz", "meta.json"):
        assert (tmp_path / "wm" / name).read_bytes() == (tmp_path / "wm2" / name).read_bytes()
    np.load(tmp_path / "wm" / "matrices.npz", allow_pickle=False)  # no object arrays


def test_meta_hash_tracks_inputs_and_params(wm):
    missions, targets, plans, seg = _tables()
    other = WorldModel.fit(Demonstrations(missions, targets, plans), seg,
                           WorldModelConfig(**{**CFG.__dict__, "alpha": 0.5}))
    assert other.meta["input_hash"] != wm.meta["input_hash"]
    same = WorldModel.fit(Demonstrations(missions, targets, plans), seg, CFG)
    assert same.meta["input_hash"] == wm.meta["input_hash"] and same.equals(wm)
    assert other.p_ref("mission")[0] == pytest.approx(0.5 / (5 + 0.5 * 5))


def test_load_refuses_unknown_schema_version(wm, tmp_path):
    import json

    from pipeline.errors import SchemaError

    wm.save(tmp_path)
    meta = json.loads((tmp_path / "meta.json").read_text())
    meta["schema_version"] = 99
    (tmp_path / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(SchemaError, match="dvc repro worldmodel"):
        WorldModel.load(tmp_path)
    with pytest.raises(SchemaError, match="meta.json missing"):
        WorldModel.load(tmp_path / "nowhere")


def test_test_split_and_other_planners_are_ignored(wm):
    missions, targets, plans, seg = _tables()
    extra_m = missions.filter(pl.col("mission_id") == 0).with_columns(mission_id=pl.lit(9, dtype=pl.Int64),
                                                                        split=pl.lit("test"))
    extra_t = targets.filter(pl.col("mission_id") == 0).with_columns(mission_id=pl.lit(9, dtype=pl.Int64))
    extra_p = plans.filter(pl.col("mission_id") == 0).with_columns(mission_id=pl.lit(9, dtype=pl.Int64))
    other_planner = plans.with_columns(planner=pl.lit("qlearning"))
    fitted = WorldModel.fit(Demonstrations(pl.concat([missions, extra_m]), pl.concat([targets, extra_t]),
                                           pl.concat([plans, extra_p, other_planner])), seg, CFG)
    for lvl in ("mission", "route", "motion", "context"):
        assert fitted.dictionary(lvl).equals(wm.dictionary(lvl))


def test_without_letters_motion_level_is_novelty_only():
    missions, targets, plans, _ = _tables()
    fitted = WorldModel.fit(Demonstrations(missions, targets, plans), None, CFG)
    assert fitted.size("motion") == 1 and fitted.p_ref("motion").tolist() == [1.0]
    assert fitted.transition("route", "motion").shape == (6, 1)


def test_summary_metrics(wm):
    m = summary(wm)
    assert m["dictionary_sizes"]["mission"] == 5 and m["dictionary_sizes"]["route"] == 6
    mr = m["transitions"]["mission->route"]
    assert mr["size"] == [5, 6] and mr["n"] == 5
    assert mr["nonzero_fraction"] == pytest.approx(5 / 30)
    # top 10 % of 6 route words = 1 word; each observed row's top word holds: row 0a 2/8, 0b 2/7, others 2/7
    assert mr["top10_mass"] == pytest.approx((2 * 2 / 8 + 3 * 2 / 7) / 5)
    # raw counts: row 0a splits 1/1 (top word holds 1/2), the three single-tour rows hold 1
    assert mr["top10_count_share"] == pytest.approx((2 * 0.5 + 3 * 1.0) / 5)
    ref = m["reference"]["mission"]
    p = np.array([1, 3, 2, 2, 2]) / 10
    assert ref["entropy_bits"] == pytest.approx(float(-(p * np.log2(p)).sum()))


def test_read_write_segments_round_trip(tmp_path):
    *_, seg = _tables()
    write_table(seg, tmp_path / "s.parquet", "segments")
    assert read_table(tmp_path / "s.parquet", "segments").equals(seg)


def test_config_errors_name_the_key():
    from pipeline.config import build
    from pipeline.errors import ConfigError

    with pytest.raises(ConfigError, match="alpha"):
        WorldModelConfig(alpha=0.0)
    with pytest.raises(ConfigError, match="worldmodel.ring_spacing"):
        build(WorldModelConfig, {**CFG.__dict__, "ring_spacing": "log"}, "worldmodel")
    with pytest.raises(ConfigError, match="worldmodel.k_theta"):
        build(WorldModelConfig, {**CFG.__dict__, "k_theta": 27}, "worldmodel")


def test_plan_with_unknown_target_is_a_clear_error():
    missions, targets, plans, seg = _tables()
    bad = pl.concat([plans, pl.DataFrame({"mission_id": [0], "planner": ["expert"], "uav_id": [0], "seq": [9],
                                          "target_id": [77]}).cast(plans.schema)])
    with pytest.raises(ValueError, match="mission 0 target 77"):
        WorldModel.fit(Demonstrations(missions, targets, bad), seg, CFG)


@pytest.mark.parametrize("batch_rows", [1, 5, 1 << 20])
def test_fit_from_the_file_in_batches_equals_the_in_memory_fit(tmp_path, monkeypatch, batch_rows):
    """The stage's path (the letters file, read a batch of whole missions at a time, the letter features
    spilled to disk) gives the model of the in-memory fit, byte for byte once saved."""
    import functools

    from pipeline.batches import key_batches
    from pipeline.worldmodel import model as wm_model

    missions, targets, plans, seg = _tables()
    path = write_table(seg, tmp_path / "segments_sim.parquet", "segments")
    monkeypatch.setattr(wm_model, "key_batches", functools.partial(key_batches, batch_rows=batch_rows))
    demos = Demonstrations(missions, targets, plans)
    a = WorldModel.fit(demos, seg, CFG)
    b = WorldModel.fit(demos, path, CFG)
    assert b.equals(a) and b.meta["input_hash"] == a.meta["input_hash"]
    a.save(tmp_path / "a")
    b.save(tmp_path / "b")
    for f in ("dictionaries.parquet", "costs.parquet", "matrices.npz", "meta.json"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f
    if batch_rows == 5:   # a partitioned letters folder (as the demonstrations are written) gives the same model
        from pipeline.io import TableParts

        with TableParts(tmp_path / "segments_parts", "segments") as parts:
            half = seg.height // 2
            parts.write(seg.slice(0, half))
            parts.write(seg.slice(half))
        c = WorldModel.fit(demos, tmp_path / "segments_parts", CFG)
        assert c.equals(a) and c.meta["input_hash"] == a.meta["input_hash"]


def test_flattened_models_drop_the_frequencies(wm):
    """The attribution's floors: the vocabulary scope keeps which words occur under which parent and drops how
    often; the dictionary scope (no learning) makes every plan-level row uniform over the words that can occur
    there at all; both renumber the ids in word order (a fitted model's ids follow the counts)."""
    for scope in ("vocabulary", "dictionary"):
        f = wm.flattened(scope)
        for lvl in wm.levels():
            words = f.dictionary(lvl)["word"].to_list()
            assert words[0] == NOVELTY and words[1:] == sorted(words[1:])
            assert set(words) == set(wm.dictionary(lvl)["word"].to_list())
            assert set(f.counts(lvl)[1:].tolist()) <= {0, 1}
        # mission -> route: uniform over the observed children in both scopes (no other route word can occur)
        for mword in wm.dictionary("mission")["word"].to_list()[1:]:
            kids = {w for w in wm.dictionary("route")["word"].to_list()[1:]
                    if wm.counts("mission", "route")[[wm.symbol_id("mission", mword)]].toarray()[0][
                        wm.symbol_id("route", w)] > 0}
            row = f.p_ref("route", parent=mword)
            p_kids = {row[f.symbol_id("route", w)] for w in kids}
            assert len(p_kids) == 1 and max(row) == next(iter(p_kids))
    v, d = wm.flattened("vocabulary"), wm.flattened("dictionary")
    # context N10/Q1 saw one mission word ("0a", mission 2); with no learning every mission word is as likely there
    words = wm.dictionary("mission")["word"].to_list()[1:]
    pv, pd = v.p_ref("mission", parent="N10/Q1"), d.p_ref("mission", parent="N10/Q1")
    assert len(words) > 1 and len({pd[d.symbol_id("mission", w)] for w in words}) == 1
    assert pv[v.symbol_id("mission", "0a")] > max(pv[v.symbol_id("mission", w)] for w in words if w != "0a")
    # phrases: under a context of Q UAVs only the phrases of Q words (the one-word phrase is not possible under Q2)
    pd = d.p_ref("phrase", parent="N10/Q2")
    two = [w for w in wm.dictionary("phrase")["word"].to_list()[1:] if w.count("|") == 1]
    assert len({pd[d.symbol_id("phrase", w)] for w in two}) == 1 and pd[d.symbol_id("phrase", "0a")] < pd[
        d.symbol_id("phrase", two[0])]
    # the swarm-size row of every N bucket: uniform over every Q seen anywhere
    pq = d.p_ref("q_used", parent="N10")
    assert len({pq[d.symbol_id("q_used", q)] for q in (1, 2)}) == 1
