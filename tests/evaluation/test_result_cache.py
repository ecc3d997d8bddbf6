"""The success_rate stage's result cache: canonical key bytes, hits return what was stored, a different salt or
a changed part misses, and the file keeps exactly the entries the last run used."""
from __future__ import annotations

import dataclasses
import json

import numpy as np

from pipeline.evaluation.real_flights import experiment_seed
from pipeline.evaluation.result_cache import ResultCache, tree_digest, value_bytes
from pipeline.scenarios import MissionInstance


def _inst(x: float = 100.0) -> MissionInstance:
    return MissionInstance(depot=np.array([0.0, 0.0, 50.0]), targets=np.array([[x, 0.0, 50.0], [0.0, 80.0, 50.0]]),
                           n_uavs=2)


def test_key_bytes_see_every_field_and_the_last_bit():
    a = _inst()
    assert value_bytes(a) == value_bytes(_inst())
    assert value_bytes(a) != value_bytes(_inst(np.nextafter(100.0, 200.0)))          # one ulp
    assert value_bytes(a) != value_bytes(dataclasses.replace(a, n_uavs=3))
    assert value_bytes(0.1) != value_bytes(np.nextafter(0.1, 1.0))
    assert value_bytes({"b": 1, "a": 2}) == value_bytes({"a": 2, "b": 1})
    assert value_bytes((1, 2)) != value_bytes((2, 1))


def test_hits_misses_salt_and_what_is_kept(tmp_path):
    c = ResultCache(tmp_path, "salt-1")
    k1, k2 = c.key(_inst(), (1, 2)), c.key(_inst(), (1, 3))
    assert k1 != k2 and c.get(k1) is None
    value = {"routes": [[1], [2]], "makespan_s": 123.456789012345678, "delta": float("inf"), "x": float("nan")}
    c.put(k1, value)
    c.put(k2, {"routes": []})
    c.save()
    d = ResultCache(tmp_path, "salt-1")
    got = d.get(k1)
    assert got["makespan_s"] == value["makespan_s"] and got["delta"] == float("inf") and np.isnan(got["x"])
    assert (d.hits, d.misses) == (1, 0)
    d.save()                                           # k2 was not used by this run: dropped
    assert set(json.loads((tmp_path / "entries.json").read_text())["entries"]) == {k1}
    e = ResultCache(tmp_path, "salt-2")                # another code version, world model or config: nothing
    assert e.get(k1) is None and e.key(_inst(), (1, 2)) != k1


def test_a_corrupt_cache_file_is_a_miss_not_an_error(tmp_path):
    (tmp_path / "entries.json").write_text("{not json")
    c = ResultCache(tmp_path, "s")
    assert c.get(c.key(1)) is None


def test_tree_digest_sees_names_and_bytes(tmp_path):
    (tmp_path / "m").mkdir()
    (tmp_path / "m/a.npz").write_bytes(b"1")
    h = tree_digest(tmp_path / "m")
    (tmp_path / "m/a.npz").write_bytes(b"2")
    assert tree_digest(tmp_path / "m") != h
    (tmp_path / "m/a.npz").write_bytes(b"1")
    assert tree_digest(tmp_path / "m") == h


def test_an_experiments_seed_is_its_own():
    assert experiment_seed("pilot_sim/exp01") == experiment_seed("pilot_sim/exp01")
    assert experiment_seed("pilot_sim/exp01") != experiment_seed("pilot_sim/exp02")
