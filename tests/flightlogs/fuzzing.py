"""Fuzzing the flight-log readers: a seed corpus (a fixture of every format + the real logs of ../shared/data/real
when present), byte- and row-level mutations, and the oracle every outcome must satisfy.

Used by ``tests/flightlogs/test_fuzz.py`` (a fast, seeded subset) and ``benchmarks/fuzz_readers.py`` (10,000 cases).

The oracle (:func:`check_file`): reading a mutated file through the path users run (``write_flight`` into a
``SamplesWriter``, what the ``ingest`` stage and ``flyinf ingest`` do) either
  * gives a valid canonical table: the samples file exists and validates, valid rows have finite positions and
    strictly increasing times on the fixed grid, speeds are physically possible (<= ``MAX_SPEED``), yaw is in
    [-pi, pi); or
  * raises :class:`FlightLogError` whose message names the file, and leaves no output or temporary file.
Anything else (another exception, a hang past the time bound, a partial file) is a failure. Benign edits
(CRLF line ends, a UTF-8 BOM, trailing blank lines) must parse, to the same samples as the unedited file.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

import numpy as np

from tests.flightlogs import writers as W

REAL = Path(__file__).resolve().parents[3] / "shared" / "data" / "real"
MAX_SPEED = 150.0   # m/s: beyond any multirotor or small fixed-wing UAV the pipeline is for

TEXT_FORMATS = ("airdata", "dji_csv", "euroc", "tum", "table")


def corpus(folder: Path) -> dict[str, Path]:
    """Seed files: one fixture per format (written into ``folder``) and the real logs when present."""
    folder.mkdir(parents=True, exist_ok=True)
    t, pos, vel, yaw = W.circle(duration=20.0)
    seeds = {
        "airdata": W.write_airdata(folder / "airdata.csv", t, pos, vel, yaw, n_nofix=3),
        "dji_csv": W.write_dji(folder / "dji.csv", t, pos, vel, yaw),
        "euroc": W.write_euroc(folder / "euroc.csv", t, pos, vel, yaw),
        "tum": W.write_tum(folder / "traj.tum", t, pos, yaw),
        "mcap": W.write_mcap(folder / "pose.mcap", t, pos, yaw),
        "ulog": W.write_ulog(folder / "flight.ulg", t, pos, vel, yaw),
        "tlog": W.write_tlog(folder / "flight.tlog", t, pos, vel, yaw, mission=W.square_mission(),
                             current=[(0.0, 1), (5.0, 2), (10.0, 3)]),
        "dataflash": W.write_dataflash(folder / "flight.bin", t, pos, vel, yaw, mission=W.square_mission()),
        "table": W.write_pose_table(folder / "pose.csv", t, pos, yaw),
    }
    for name in ("dji_air2s_airdata.csv", "ros2_nav2_turtlebot_odometry.mcap", "mavlink/pixhawk_waypoint_mission.tlog",
                 "mocap/crazyflie_mocap_pose.csv"):
        if (REAL / name).is_file():
            seeds[f"real:{name}"] = REAL / name
    return seeds


# ------------------------------------------------------------------------------------------------ mutations
def _lines(data: bytes) -> list[bytes]:
    return data.splitlines(keepends=True)


def _body(data: bytes, rng, fn) -> bytes:
    """Apply ``fn(lines, rng)`` to the data lines (the first line, a header or a comment, stays)."""
    ls = _lines(data)
    if len(ls) < 3:
        return data
    return ls[0] + b"".join(fn(ls[1:], rng))


def truncate(data, rng):
    return data[: int(rng.integers(0, len(data)))]


def bit_flips(data, rng):
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 9))):
        i = int(rng.integers(0, len(b)))
        b[i] ^= 1 << int(rng.integers(0, 8))
    return bytes(b)


def byte_garbage(data, rng):
    """A run of random bytes overwriting the middle (a corrupted sector, a corrupted compressed chunk)."""
    b = bytearray(data)
    n = int(rng.integers(1, 64))
    i = int(rng.integers(0, max(1, len(b) - n)))
    b[i:i + n] = rng.integers(0, 256, min(n, len(b) - i), dtype=np.uint8).tobytes()
    return bytes(b)


def delete_rows(data, rng):
    def f(ls, rng):
        keep = rng.random(len(ls)) > rng.uniform(0.01, 0.5)
        return [ln for ln, k in zip(ls, keep) if k]
    return _body(data, rng, f)


def duplicate_rows(data, rng):
    def f(ls, rng):
        i = int(rng.integers(0, len(ls)))
        n = int(rng.integers(1, 20))
        return ls[: i + 1] + ls[i:i + n] + ls[i + 1:]
    return _body(data, rng, f)


def reverse_rows(data, rng):
    def f(ls, rng):
        i, j = sorted(rng.integers(0, len(ls), 2).tolist())
        body = [ln if ln.endswith(b"\n") else ln + b"\n" for ln in ls]
        return body[:i] + body[i:j + 1][::-1] + body[j + 1:]
    return _body(data, rng, f)


def shift_columns(data, rng):
    """Drop one cell in some rows (everything after it moves one column left)."""
    sep = b"," if data.count(b",") > data.count(b" ") else b" "

    def f(ls, rng):
        out = []
        for ln in ls:
            cells = ln.split(sep)
            if len(cells) > 2 and rng.random() < 0.3:
                del cells[int(rng.integers(0, len(cells) - 1))]
            out.append(sep.join(cells))
        return out
    return _body(data, rng, f)


def rename_header(data, rng):
    ls = _lines(data)
    if not ls:
        return data
    sep = b"," if b"," in ls[0] else b" "
    cells = ls[0].split(sep)
    k = int(rng.integers(0, len(cells)))
    cells[k] = b"renamed_" + cells[k].strip(b"# \r\n") + (b"\n" if k == len(cells) - 1 else b"")
    return sep.join(cells) + b"".join(ls[1:])


def unknown_units(data, rng):
    ls = _lines(data)
    if not ls:
        return data
    head = ls[0]
    for unit in (b"(feet)", b"(mph)", b"(meters)", b"(m/s)", b"[m]", b"[m s^-1]", b"[MPH]", b"[m/s]"):
        if unit in head:
            head = head.replace(unit, unit[:1] + b"furlong" + unit[-1:], 1)
            break
    return head + b"".join(ls[1:])


def bad_values(data, rng):
    """NaN / inf / huge / empty / text cells in random places."""
    sep = b"," if data.count(b",") > data.count(b" ") else b" "
    vals = [b"nan", b"inf", b"-inf", b"1e308", b"-1e308", b"1e30", b"", b"abc", b"0x1F", b"1,5"]

    def f(ls, rng):
        out = list(ls)
        for _ in range(int(rng.integers(1, 10))):
            i = int(rng.integers(0, len(out)))
            cells = out[i].rstrip(b"\r\n").split(sep)
            cells[int(rng.integers(0, len(cells)))] = vals[int(rng.integers(0, len(vals)))]
            out[i] = sep.join(cells) + b"\n"
        return out
    return _body(data, rng, f)


def non_utf8(data, rng):
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 5))):
        i = int(rng.integers(0, len(b)))
        b[i:i] = bytes([int(rng.integers(0x80, 0x100))])
    return bytes(b)


def repeat_header(data, rng):
    ls = _lines(data)
    if len(ls) < 3:
        return data
    i = int(rng.integers(1, len(ls)))
    head = ls[0] if ls[0].endswith(b"\n") else ls[0] + b"\n"
    return b"".join(ls[:i] + [head] + ls[i:])


def crlf(data, rng):
    return data.replace(b"\r\n", b"\n").replace(b"\n", b"\r\n")


def bom(data, rng):
    return b"\xef\xbb\xbf" + data


def trailing_blank_lines(data, rng):
    end = b"" if data.endswith(b"\n") else b"\n"
    return data + end + b"\n" * int(rng.integers(1, 4)) + (b"  \n" if rng.random() < 0.5 else b"")


@dataclasses.dataclass(frozen=True)
class Mutation:
    name: str
    fn: Callable
    text_only: bool = False
    benign: bool = False


MUTATIONS = (
    Mutation("truncate", truncate),
    Mutation("bit_flips", bit_flips),
    Mutation("byte_garbage", byte_garbage),
    Mutation("delete_rows", delete_rows, text_only=True),
    Mutation("duplicate_rows", duplicate_rows, text_only=True),
    Mutation("reverse_rows", reverse_rows, text_only=True),
    Mutation("shift_columns", shift_columns, text_only=True),
    Mutation("rename_header", rename_header, text_only=True),
    Mutation("unknown_units", unknown_units, text_only=True),
    Mutation("bad_values", bad_values, text_only=True),
    Mutation("non_utf8", non_utf8),
    Mutation("repeat_header", repeat_header, text_only=True),
    Mutation("crlf", crlf, text_only=True, benign=True),
    Mutation("bom", bom, text_only=True, benign=True),
    Mutation("trailing_blank_lines", trailing_blank_lines, text_only=True, benign=True),
)


def is_text(seed: str) -> bool:
    return seed in TEXT_FORMATS or seed.endswith(".csv")


def cases(seeds: dict[str, Path], n: int, seed: int = 0):
    """``n`` (case number, seed name, mutation) triples, round-robin over seeds and applicable mutations."""
    pairs = [(s, m) for s in seeds for m in MUTATIONS if is_text(s) or not m.text_only]
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(pairs))
    for k in range(n):
        s, m = pairs[order[k % len(pairs)]]
        yield k, s, m


def make_case(seeds: dict[str, Path], k: int, seed_name: str, mutation: Mutation, folder: Path, seed: int = 0) -> Path:
    data = seeds[seed_name].read_bytes()
    rng = np.random.default_rng([seed, k])
    out = mutation.fn(data, rng)
    name = Path(seed_name.split(":")[-1])
    path = folder / f"case{k:05d}_{mutation.name}{name.suffix}"
    path.write_bytes(out)
    return path


# ------------------------------------------------------------------------------------------------ the oracle
@dataclasses.dataclass
class Outcome:
    kind: str              # "parsed" | "typed" | "failure"
    detail: str = ""
    n_samples: int = 0


def check_file(path: Path, out_dir: Path) -> Outcome:
    """Read ``path`` as the ingest stage does and judge the outcome (see the module doc)."""
    import polars as pl

    from pipeline.errors import FlightLogError
    from pipeline.flightlogs.writer import SamplesWriter, write_flight
    from pipeline.io import read_table

    out = out_dir / (path.name + ".samples.parquet")
    try:
        with SamplesWriter(out) as w:
            meta = write_flight(w, path, "f")
    except FlightLogError as e:
        left = [p.name for p in out_dir.iterdir() if p.name.startswith(f".{out.name}") or p == out]
        if left:
            return Outcome("failure", f"rejected but left {left}")
        if str(path) not in str(e):
            return Outcome("failure", f"FlightLogError without the file name: {e}")
        return Outcome("typed", str(e).replace(str(path), "<file>")[:200])
    except Exception as e:  # noqa: BLE001 - that is what is looked for
        return Outcome("failure", f"{type(e).__name__}: {str(e)[:300]}")
    try:
        s = read_table(out, "samples")
    finally:
        out.unlink(missing_ok=True)
    if s.height != meta.n_samples:
        return Outcome("failure", f"{s.height} rows written, meta says {meta.n_samples}")
    v = s.filter(pl.col("valid"))
    t = s["t"].to_numpy()
    if s.height > 1 and not (np.diff(t) > 0).all():
        return Outcome("failure", "times not strictly increasing")
    for c in ("x", "y", "z"):
        if v.height and not np.isfinite(v[c].to_numpy()).all():
            return Outcome("failure", f"non-finite {c} in a valid row")
    if v.height:
        sp = np.sqrt(sum(v[c].fill_null(0.0).to_numpy() ** 2 for c in ("vx", "vy", "vz")))
        if not (np.isfinite(sp) & (sp <= MAX_SPEED)).all():
            return Outcome("failure", f"speed {float(np.nanmax(np.where(np.isfinite(sp), sp, np.inf))):.3g} m/s "
                                      "in a valid row")
        if v.height > 1:
            tv = v["t"].to_numpy()
            step = np.hypot(np.diff(v["x"].to_numpy()), np.diff(v["y"].to_numpy()))
            dt = np.diff(tv)
            jump = step / dt
            if (jump > MAX_SPEED).any():
                return Outcome("failure", f"position jump of {float(jump.max()):.3g} m/s between valid samples")
        yaw = v["yaw"].drop_nulls().to_numpy()
        if yaw.size and not ((yaw >= -np.pi) & (yaw < np.pi)).all():
            return Outcome("failure", "yaw outside [-pi, pi)")
    return Outcome("parsed", n_samples=s.height)


def run_case(args) -> tuple[int, str, str, Outcome]:
    """One case end to end (for worker processes): build the mutated file, check it, remove it."""
    seeds, k, seed_name, mutation, folder, seed = args
    path = make_case(seeds, k, seed_name, mutation, folder, seed)
    try:
        return k, seed_name, mutation.name, check_file(path, folder)
    finally:
        path.unlink(missing_ok=True)
