"""The hierarchical world model: dictionaries, smoothed reference distributions and transitions.

Levels (each a dictionary of words; id 0 is the novelty symbol ∅ with count 0):

========  ======================================  ==================  ============
level     word                                    one count per       parent level
========  ======================================  ==================  ============
nbucket   ``"N20"`` (nearest of 10..50)           mission             –
q_used    ``"3"`` UAVs flown                      mission             nbucket
context   ``"N20/Q3"``                            mission             –
phrase    ``"0a+1a|0c"`` (sorted multiset)        mission             context
mission   ``"0a+1a"`` (letter set of a UAV)       tour (flying UAV)   context
route     ``"0a-1a:ccw"``                         tour                mission
motion    ``"3.7.3"`` (motion letters of a leg)   leg                 route
letter    ``"7"`` (one GNG motion letter)         window              letter (bigram)
========  ======================================  ==================  ============

Smoothing (α = ``config.alpha``, K = dictionary size *including* ∅):

- reference distribution ``p(w) = (n_w + α) / (n + α K)`` (Eq. mission_reference), so
  ``p(∅) = α / (n + α K)``;
- transition ``T[s → d] = (n_{s,d} + α) / (n_s + α K_d)`` with ``n_s = Σ_d n_{s,d}`` the row total of the
  pair counts (Eqs. mission_to_route, route_to_motion; the same for P(Q_used | N bucket),
  P(mission word | context), P(phrase | context) and the motion-letter bigrams). Every row sums to 1;
  the row of ∅ (or of any source never seen) is uniform 1 / K_d.
"""
from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
from scipy import sparse

from pipeline.batches import BATCH_ROWS, key_batches, n_rows, row_batches
from pipeline.errors import SchemaError
from pipeline.io import read_npz, read_table, write_json, write_npz, write_table
from pipeline.reduce import group_reduce
from pipeline.schemas import polars_schema, schema
from pipeline.symbols.mission import context_key, mission_word, nbucket_key
from pipeline.symbols.motion import motion_word
from pipeline.symbols.route import route_word
from pipeline.worldmodel.config import WorldModelConfig
from pipeline.worldmodel.demos import (
    LETTER_COLUMNS,
    LETTER_FEATURES,
    Demonstrations,
    SymbolTables,
    symbolise,
)

__all__ = ["WorldModel", "NOVELTY", "NOVELTY_ID", "LEVELS", "PAIRS", "PARENT", "SCHEMA_VERSION"]

NOVELTY = "∅"
NOVELTY_ID = 0
SCHEMA_VERSION = 1
LEVELS = ("nbucket", "q_used", "context", "phrase", "mission", "route", "motion", "letter")
PAIRS = (("nbucket", "q_used"), ("context", "mission"), ("context", "phrase"), ("mission", "route"),
         ("route", "motion"), ("letter", "letter"))
PARENT = {"q_used": "nbucket", "mission": "context", "phrase": "context", "route": "mission",
          "motion": "route", "letter": "letter"}
# cost statistics kept per symbol (the expert's typical costs ĉ of DESIGN §5.3)
COST_STATS = {
    "mission": ("n_stops", "length", "dist_per_target", "balance", "target_share", "turn_per_target"),
    "route": ("n_stops", "length", "dist_per_target", "turn", "turn_per_target", "balance"),
    "motion": ("n_windows", "duration", "v", "abs_psi_dot", "kappa", "rho", "d_obs_min", "d_uav_min"),
    "phrase": ("q_used", "total_length", "max_length", "dist_per_target"),
    "context": ("total_length", "max_length", "dist_per_target"),
    "letter": LETTER_FEATURES,
}
_DICT_SCHEMA, _COST_SCHEMA = polars_schema("wm_dictionaries"), polars_schema("wm_costs")   # pipeline/schemas.py


# --------------------------------------------------------------------------------------------- building
def _dictionary(words: pl.Series, counts: pl.Series | None = None) -> pl.DataFrame:
    """id 0 = ∅ (count 0), then words by decreasing count, ties in lexicographic order. ``counts``: how often
    each of ``words`` occurs (the words then distinct), default once per entry. Counted before the words
    become strings: no string per occurrence (35 M letter windows at 100k demonstrations)."""
    if counts is None:
        vc = pl.DataFrame({"word": words}).group_by("word").agg(count=pl.len().cast(pl.Int64))
    else:
        vc = pl.DataFrame({"word": words, "count": counts.cast(pl.Int64)})
    vc = vc.with_columns(pl.col("word").cast(pl.Utf8)).sort(["count", "word"], descending=[True, False])
    if vc.filter(pl.col("word") == NOVELTY).height:
        raise ValueError(f"the novelty symbol {NOVELTY!r} cannot be a demonstrated word")
    d = pl.concat([pl.DataFrame({"word": [NOVELTY], "count": [0]}, schema={"word": pl.Utf8, "count": pl.Int64}), vc])
    return d.with_columns(id=pl.int_range(pl.len(), dtype=pl.Int32)).select("id", "word", "count")


def _ids(dictionary: pl.DataFrame, words: pl.Series) -> np.ndarray:
    m = pl.DataFrame({"word": words.cast(pl.Utf8)}).join(dictionary.select("word", "id"), on="word", how="left",
                                                         maintain_order="left")
    return m["id"].fill_null(NOVELTY_ID).to_numpy().astype(np.int64)


def _pair_counts(dsrc: pl.DataFrame, ddst: pl.DataFrame, src: pl.Series, dst: pl.Series,
                 n: pl.Series | None = None) -> sparse.csr_array:
    """Sparse (K_src, K_dst) int64 counts of the (src, dst) occurrence pairs (``n``: how often each pair
    occurs, default once)."""
    r, c = _ids(dsrc, src), _ids(ddst, dst)
    v = np.ones(len(r), dtype=np.int64) if n is None else n.to_numpy().astype(np.int64)
    return _csr(v, r, c, (dsrc.height, ddst.height))


def _csr(values, rows, cols, shape) -> sparse.csr_array:
    m = sparse.coo_array((np.asarray(values, dtype=np.int64), (np.asarray(rows, dtype=np.int64),
                                                                np.asarray(cols, dtype=np.int64))), shape=shape).tocsr()
    m.sum_duplicates()
    m.sort_indices()
    return m


def _cost_stats(occ: pl.DataFrame, word_col: str, stats) -> pl.DataFrame:
    """``word, stat, n, mean, std`` of each statistic over each word's occurrences (nulls left out)."""
    return pl.concat([
        group_reduce(occ.select(pl.col(word_col).alias("word"), pl.col(s).cast(pl.Float64).alias("value"))
                     .drop_nulls("value"), ["word"], {"n": ("value", "count"), "mean": ("value", "mean"),
                                                     "std": ("value", "std")}).with_columns(stat=pl.lit(s))
        for s in stats])


def _cost_table(level: str, dictionary: pl.DataFrame, occ: pl.DataFrame | None, word_col: str,
                agg: pl.DataFrame | None = None) -> pl.DataFrame:
    """The ``wm_costs`` rows of a level from its occurrences ``occ``, or from their statistics ``agg``
    (``word, stat, n, mean, std``, as :func:`_cost_stats` gives them)."""
    if agg is None:
        stats = [s for s in COST_STATS.get(level, ()) if s in occ.columns]
        if not stats or occ.height == 0:
            return pl.DataFrame(schema=_COST_SCHEMA)
        agg = _cost_stats(occ, word_col, stats)   # one statistic at a time, no long table
    if agg.height == 0:
        return pl.DataFrame(schema=_COST_SCHEMA)
    out = (agg.with_columns(pl.col("word").cast(pl.Utf8)).join(dictionary.select("word", "id"), on="word")
           .with_columns(level=pl.lit(level)))
    return out.select(*_COST_SCHEMA).cast(_COST_SCHEMA).sort("id", "stat")


def _digest_column(h, column: str, chunks: Iterable[pl.Series]) -> None:
    """A column's values into ``h``, fed chunk by chunk with the bytes the whole column gives: strings joined
    by ``\x1f`` (null as ``\x00``), anything else as float64 (null as NaN)."""
    h.update(column.encode())
    first = True
    for s in chunks:
        if not s.len():
            continue
        if s.dtype == pl.Utf8:
            h.update(("" if first else "\x1f").encode() + "\x1f".join(s.fill_null("\x00").to_list()).encode())
        else:
            h.update(s.cast(pl.Float64).fill_null(np.nan).to_numpy().tobytes())
        first = False


def _frame_digest(h, name: str, df: pl.DataFrame) -> None:
    h.update(f"<{name}:{df.height}>".encode())
    for c in df.columns:
        _digest_column(h, c, (df[c].slice(i, BATCH_ROWS) for i in range(0, df.height, BATCH_ROWS)))


def _file_digest(h, name: str, path: Path, table: str) -> None:
    """:func:`_frame_digest` of ``read_table(path, table)``, read a column at a time (bounded memory)."""
    h.update(f"<{name}:{n_rows(path, table)}>".encode())
    for c in schema(table).names:
        _digest_column(h, c, (df[c] for df in row_batches(path, table, [c])))


def input_hash(demos: Demonstrations, letters: pl.DataFrame | Path | None, config: WorldModelConfig) -> str:
    """sha256 of the training inputs (missions, targets, plans, letters) and the config. ``letters``: a
    segments DataFrame or the path of a segments Parquet file (the same digest, read a column at a time)."""
    h = hashlib.sha256()
    for name in ("missions", "targets", "plans"):
        _frame_digest(h, name, getattr(demos, name))
    if isinstance(letters, Path):
        _file_digest(h, "letters", letters, "segments")
    elif letters is not None:
        _frame_digest(h, "letters", letters)
    h.update(json.dumps(asdict(config), sort_keys=True).encode())
    return h.hexdigest()


def _as_csr(m) -> sparse.csr_array:
    r, c, v = _triplets(m)
    return _csr(v, r, c, m.shape if sparse.issparse(m) else np.shape(m))


def _triplets(m) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rows, cols, values) of the nonzero entries in row-major order (dense or sparse input)."""
    if sparse.issparse(m):
        coo = sparse.csr_array(m).tocoo()
        r, c, v = coo.row, coo.col, coo.data
    else:
        a = np.asarray(m)
        r, c = np.nonzero(a)
        v = a[r, c]
    keep = v != 0
    r, c, v = (np.asarray(x)[keep] for x in (r, c, v))
    order = np.lexsort((c, r))
    return r[order].astype(np.int64), c[order].astype(np.int64), v[order].astype(np.int64)


# --------------------------------------------------------------------------------------------- model
class WorldModel:
    """Dictionaries + pair counts; probabilities are computed from counts with smoothing α."""

    def __init__(self, config: WorldModelConfig, dictionaries: dict[str, pl.DataFrame],
                 pair_counts: dict[tuple[str, str], np.ndarray], costs: pl.DataFrame, meta: dict[str, Any]):
        self.config = config
        self._dicts = {k: v.select("id", "word", "count").cast({"id": pl.Int32, "count": pl.Int64})
                       for k, v in dictionaries.items()}
        self._pairs = {k: _as_csr(v) for k, v in pair_counts.items()}
        self._costs = costs
        self.meta = dict(meta)
        self._index = {k: dict(zip(v["word"].to_list(), v["id"].to_list())) for k, v in self._dicts.items()}
        for (s, d), c in self._pairs.items():
            if c.shape != (self._dicts[s].height, self._dicts[d].height):
                raise ValueError(f"pair counts {s}->{d}: shape {c.shape}, expected "
                                 f"({self._dicts[s].height}, {self._dicts[d].height})")

    # ----------------------------------------------------------------------------------------- fit
    @classmethod
    def fit(cls, demonstrations: Demonstrations, letters: pl.DataFrame | str | Path | None,
            config: WorldModelConfig | None = None) -> WorldModel:
        """Learn the model from expert demonstrations.

        ``demonstrations``: :class:`Demonstrations` (missions, targets, plans tables).
        ``letters``: the ``segments`` table with motion letters, or the path of that table
        (``data/symbols/segments_sim.parquet``: read in batches of whole missions, bounded memory; the same
        model), or None — the motion and letter levels then hold only ∅.
        """
        config = config or WorldModelConfig()
        if isinstance(letters, (str, Path)):
            letters = Path(letters)
            batches = key_batches(letters, "segments", "mission_or_flight_id", columns=LETTER_COLUMNS)
        else:
            batches = letters
        sym = symbolise(demonstrations, batches, config)
        return cls.from_symbols(sym, config, input_hash(demonstrations, letters, config))

    @classmethod
    def from_symbols(cls, sym: SymbolTables, config: WorldModelConfig, digest: str = "") -> WorldModel:
        m, t, g = sym.missions, sym.tours, sym.legs
        occurrences = {"nbucket": m["nbucket"], "q_used": m["q_used_word"], "context": m["context"],
                       "phrase": m["phrase"], "mission": t["mission_word"], "route": t["route_word"],
                       "motion": g["motion_word"]}
        dicts = {k: _dictionary(v) for k, v in occurrences.items()}
        dicts["letter"] = _dictionary(sym.letters["letter"], sym.letters["count"])
        ctx_of_tour = t.select("mission_id").join(m.select("mission_id", "context"), on="mission_id", how="left",
                                                  maintain_order="left")["context"]
        pair_data = {("nbucket", "q_used"): (m["nbucket"], m["q_used_word"]),
                     ("context", "mission"): (ctx_of_tour, t["mission_word"]),
                     ("context", "phrase"): (m["context"], m["phrase"]),
                     ("mission", "route"): (t["mission_word"], t["route_word"]),
                     ("route", "motion"): (g["route_word"], g["motion_word"]),
                     ("letter", "letter"): (sym.bigrams["prev"], sym.bigrams["next"], sym.bigrams["count"])}
        pairs = {(s, d): _pair_counts(dicts[s], dicts[d], *pair_data[(s, d)]) for s, d in PAIRS}
        costs = pl.concat([_cost_table("mission", dicts["mission"], t, "mission_word"),
                           _cost_table("route", dicts["route"], t, "route_word"),
                           _cost_table("motion", dicts["motion"], g, "motion_word"),
                           _cost_table("phrase", dicts["phrase"], m, "phrase"),
                           _cost_table("context", dicts["context"], m, "context"),
                           _cost_table("letter", dicts["letter"], None, "letter",
                                       sym.letter_stats.rename({"letter": "word"}))])
        meta = {"schema_version": SCHEMA_VERSION, "input_hash": digest, "config": asdict(config),
                "n_missions": m.height, "n_tours": t.height, "n_legs": g.height,
                "n_windows": int(sym.letters["count"].sum())}
        return cls(config, dicts, pairs, costs, meta)

    # ----------------------------------------------------------------------------------------- queries
    @property
    def alpha(self) -> float:
        return float(self.config.alpha)

    def dictionary(self, level: str) -> pl.DataFrame:
        """``id, word, count`` of a level (id 0 = ∅)."""
        return self._dicts[self._level(level)]

    def size(self, level: str) -> int:
        return self.dictionary(level).height

    def encode(self, level: str, word: Any) -> str:
        """Canonical word string from its natural form: context ``(n_targets, q_used)``, nbucket an int N,
        q_used / letter an int, mission an iterable of letter labels, route ``(labels, sense)``, motion a
        sequence of letter ints. Strings pass through unchanged."""
        level = self._level(level)
        if isinstance(word, str):
            return word
        if level == "context":
            return context_key(*word)
        if level == "nbucket":
            return nbucket_key(int(word))
        if level in ("q_used", "letter"):
            return str(int(word))
        if level == "mission":
            return mission_word(word)
        if level == "route":
            return route_word(list(word[0]), word[1])
        if level == "motion":
            return motion_word(list(word), self.config.motion_max_len)
        raise TypeError(f"{level}: cannot encode {word!r}; pass the canonical word string")

    def symbol_id(self, level: str, word: Any) -> int:
        """Id of ``word`` in ``level``; an unseen word maps to the novelty id 0.

        ``word``: the canonical string or a natural form (see :meth:`encode`). For the levels whose
        natural form is not an int (context, phrase, mission, route, motion) an int is taken to be
        an id already and returned unchanged."""
        if isinstance(word, (int, np.integer)) and level not in ("nbucket", "q_used", "letter"):
            return int(word)
        return int(self._index[self._level(level)].get(self.encode(level, word), NOVELTY_ID))

    def word(self, level: str, symbol_id: int) -> str:
        return self.dictionary(level)["word"][int(symbol_id)]

    def counts(self, src: str, dst: str | None = None) -> np.ndarray | sparse.csr_array:
        """Raw counts: a level's occurrence counts (ndarray), or the pair counts ``src -> dst`` as a
        ``scipy.sparse.csr_array`` of shape (K_src, K_dst) (``.toarray()`` for a dense copy)."""
        if dst is None:
            return self.dictionary(src)["count"].to_numpy()
        try:
            return self._pairs[(src, dst)]
        except KeyError:
            raise KeyError(f"no transition {src}->{dst} (known: {', '.join(f'{s}->{d}' for s, d in PAIRS)})") from None

    def transition(self, src: str, dst: str, rows: Any = None) -> np.ndarray:
        """Smoothed matrix ``T[s → d] = (n_sd + α) / (n_s + α K_dst)`` as a dense array; every row sums
        to 1. ``rows``: source ids to return (default all — K_src × K_dst floats, large for route→motion
        at paper scale; prefer :meth:`p_ref` with a parent for one row)."""
        c = self.counts(src, dst)
        sel = np.arange(c.shape[0]) if rows is None else np.atleast_1d(np.asarray(rows, dtype=np.int64))
        sub = c[sel].toarray().astype(np.float64)
        return (sub + self.alpha) / (sub.sum(axis=1, keepdims=True) + self.alpha * c.shape[1])

    def p_ref(self, level: str, parent: Any = None) -> np.ndarray:
        """Reference distribution over ``level``'s dictionary: ``(n_w + α) / (n + α K)``, or, with
        ``parent`` (a word of the parent level, see :data:`PARENT`, or its id), the transition row."""
        level = self._level(level)
        if parent is None:
            c = self.counts(level).astype(np.float64)
            return (c + self.alpha) / (c.sum() + self.alpha * len(c))
        if level not in PARENT:
            raise KeyError(f"{level}: has no parent level (levels with one: {', '.join(PARENT)})")
        src = PARENT[level]
        return self.transition(src, level, rows=[self.symbol_id(src, parent)])[0]

    def cost_stats(self, level: str) -> pl.DataFrame:
        """Per-symbol expert cost statistics: ``id, word, stat, n, mean, std`` (no rows for ∅)."""
        level = self._level(level)
        return (self._costs.filter(pl.col("level") == level).drop("level")
                .join(self.dictionary(level).select("id", "word"), on="id", how="left")
                .select("id", "word", "stat", "n", "mean", "std"))

    def cost(self, level: str, word: Any, stat: str) -> tuple[float, float]:
        """``(mean, std)`` of ``stat`` over the demonstrations of ``word``; NaNs for ∅ / unseen words."""
        sid = self.symbol_id(level, word)
        r = self._costs.filter((pl.col("level") == level) & (pl.col("id") == sid) & (pl.col("stat") == stat))
        return (float(r["mean"][0]), float(r["std"][0])) if r.height else (float("nan"), float("nan"))

    def _level(self, level: str) -> str:
        if level not in self._dicts:
            raise KeyError(f"unknown level {level!r} (known: {', '.join(LEVELS)})")
        return level

    # ----------------------------------------------------------------------------------------- io
    def save(self, directory: str | Path) -> Path:
        """``dictionaries.parquet``, ``costs.parquet``, ``matrices.npz`` (sparse pair counts as
        ``counts__src__dst__{row,col,n,shape}`` and the smoothed reference distributions ``ref__level``),
        ``meta.json``. No pickle; every file written atomically."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        dicts = pl.concat([v.with_columns(level=pl.lit(k)).select(*_DICT_SCHEMA) for k, v in self._dicts.items()])
        write_table(dicts.cast(_DICT_SCHEMA), d / "dictionaries.parquet", "wm_dictionaries")
        write_table(self._costs.cast(_COST_SCHEMA), d / "costs.parquet", "wm_costs")
        arrays = {}
        for s, dst in PAIRS:  # sparse: COO triplets of the nonzero counts (dense would be ~0.5 GB at paper scale)
            r, c, v = _triplets(self._pairs[(s, dst)])
            arrays[f"counts__{s}__{dst}__row"] = r.astype(np.int32)
            arrays[f"counts__{s}__{dst}__col"] = c.astype(np.int32)
            arrays[f"counts__{s}__{dst}__n"] = v
            arrays[f"counts__{s}__{dst}__shape"] = np.asarray(self._pairs[(s, dst)].shape, dtype=np.int64)
        for lvl in self._dicts:
            arrays[f"ref__{lvl}"] = self.p_ref(lvl)
        write_npz(d / "matrices.npz", **arrays)
        meta = dict(self.meta, levels=list(self._dicts), pairs=[f"{s}->{dst}" for s, dst in PAIRS],
                    sizes={k: v.height for k, v in self._dicts.items()})
        write_json(meta, d / "meta.json")
        return d

    @classmethod
    def load(cls, directory: str | Path) -> WorldModel:
        d = Path(directory)
        try:
            meta = json.loads((d / "meta.json").read_text())
        except FileNotFoundError:
            raise SchemaError(f"{d}: no world model here (meta.json missing); build it with "
                              "`dvc repro worldmodel`") from None
        if meta.get("schema_version") != SCHEMA_VERSION:
            raise SchemaError(f"{d / 'meta.json'}: world-model schema version {meta.get('schema_version')!r}, this "
                              f"code reads version {SCHEMA_VERSION}; rebuild it with `dvc repro worldmodel`")
        dicts_all = read_table(d / "dictionaries.parquet", "wm_dictionaries")
        dicts = {lvl: dicts_all.filter(pl.col("level") == lvl).sort("id").drop("level") for lvl in meta["levels"]}
        costs = read_table(d / "costs.parquet", "wm_costs")
        arr = read_npz(d / "matrices.npz")
        pairs = {}
        for s, dst in PAIRS:
            k = f"counts__{s}__{dst}"
            shape = tuple(int(x) for x in arr[f"{k}__shape"])
            pairs[(s, dst)] = _csr(arr[f"{k}__n"], arr[f"{k}__row"], arr[f"{k}__col"], shape)
        config = WorldModelConfig(**meta["config"])
        keep = {k: v for k, v in meta.items() if k not in ("levels", "pairs", "sizes")}
        return cls(config, dicts, pairs, costs, keep)

    def flattened(self, scope: str = "dictionary") -> WorldModel:
        """The no-learning floors of the attribution: the same dictionaries and cost statistics with every
        frequency dropped, and every level's ids renumbered in word order (∅ stays 0) so that not even the order
        of the ids (by decreasing count in a fitted model) tells which symbols the expert used most.

        ``scope="dictionary"`` (no learning): every reference distribution uniform over its level's dictionary,
        and every transition row uniform over the words of the child level that can occur under that parent at
        all: any swarm size under any N bucket, any mission word under any context, any phrase of Q words under a
        context of Q UAVs; under a mission word, the route words of exactly its letters (a route word's letters
        are its mission word's, so no other can occur — these are the children observed under it); the
        motion-level rows (route→motion, letter→letter, which do not enter a plan's cost) likewise uniform over
        the observed children. ``scope="vocabulary"``: every row uniform over the children observed under its
        parent — which words occur where is kept, how often is not."""
        if scope not in ("dictionary", "vocabulary"):
            raise ValueError(f"flattened: scope {scope!r}, expected 'dictionary' or 'vocabulary'")
        remap, dicts = {}, {}
        for lvl, d in self._dicts.items():
            body = d.filter(pl.col("id") != NOVELTY_ID).sort("word")
            new = np.zeros(d.height, dtype=np.int64)
            new[body["id"].to_numpy()] = np.arange(1, body.height + 1)
            remap[lvl] = new
            dicts[lvl] = pl.concat([d.filter(pl.col("id") == NOVELTY_ID),
                                    body.with_columns(id=pl.int_range(1, body.height + 1, dtype=pl.Int32),
                                                      count=(pl.col("count") > 0).cast(pl.Int64))])
        pairs = {}
        for (s, dst), c in self._pairs.items():
            if scope == "dictionary" and (s, dst) in (("nbucket", "q_used"), ("context", "mission"),
                                                      ("context", "phrase")):
                words = dicts[dst]["word"].to_list()
                seen = dicts[dst]["count"].to_numpy() > 0
                rows_, cols_ = [], []
                for i, src_word in enumerate(dicts[s]["word"].to_list()):
                    ok = seen.copy()
                    if dst == "phrase" and i != NOVELTY_ID:
                        q = int(src_word.rsplit("Q", 1)[1])
                        ok &= np.array([w.count("|") + 1 == q for w in words])
                    cols = np.flatnonzero(ok)
                    rows_.append(np.full(len(cols), i))
                    cols_.append(cols)
                r, col = np.concatenate(rows_), np.concatenate(cols_)
                pairs[(s, dst)] = _csr(np.ones(len(r), dtype=np.int64), r, col, c.shape)
            else:
                r, col, _ = _triplets(c)
                pairs[(s, dst)] = _csr(np.ones(len(r), dtype=np.int64), remap[s][r], remap[dst][col], c.shape)
        costs = pl.concat([g.with_columns(id=pl.Series(remap[lvl][g["id"].to_numpy()], dtype=pl.Int32))
                           for (lvl,), g in self._costs.group_by("level", maintain_order=True)]).sort("level", "id",
                                                                                                      "stat")
        return WorldModel(self.config, dicts, pairs, costs, dict(self.meta, flat=scope))

    def equals(self, other: WorldModel) -> bool:
        """Same config, dictionaries, counts, costs and meta."""
        return (self.config == other.config and self.meta == other.meta
                and all(self._dicts[k].equals(other._dicts[k]) for k in LEVELS)
                and all(all(np.array_equal(a, b) for a, b in zip(_triplets(self._pairs[p]), _triplets(other._pairs[p])))
                        and self._pairs[p].shape == other._pairs[p].shape for p in PAIRS)
                and self._costs.equals(other._costs))

    def levels(self) -> Iterable[str]:
        return tuple(self._dicts)
