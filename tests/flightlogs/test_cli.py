"""`flyinf check` and `flyinf ingest`."""
from __future__ import annotations

import polars as pl

from pipeline.cli import main
from pipeline.io import read_table
from tests.flightlogs import writers as W


def test_check_ok_and_rejected(tmp_path, capsys):
    t, pos, vel, yaw = W.circle(duration=10.0)
    good = W.write_airdata(tmp_path / "good.csv", t, pos, vel, yaw, n_nofix=3)
    bad = tmp_path / "bad.csv"
    bad.write_text(good.read_text().replace("latitude", "lat", 1))
    assert main(["check", str(good)]) == 0
    out = capsys.readouterr().out
    assert "format: airdata" in out and "duration: 10.0 s" in out and "rows: 101" in out
    assert "invalid rows: 3" in out and "first problem: 3 rows without a usable position fix" in out
    assert main(["check", str(good), str(bad)]) == 1
    out = capsys.readouterr().out
    assert "bad.csv: REJECTED" in out and "required column 'latitude' is missing" in out


def test_ingest_to_parquet(tmp_path, capsys):
    t, pos, vel, yaw = W.circle(duration=10.0)
    a = W.write_airdata(tmp_path / "a.csv", t, pos, vel, yaw)
    b = W.write_tum(tmp_path / "b.txt", t, pos, yaw)
    bad = tmp_path / "c.csv"
    bad.write_bytes(b"")
    out = tmp_path / "out.parquet"
    assert main(["ingest", str(a), str(b), "-o", str(out)]) == 0
    s = read_table(out, "samples")
    assert s["flight_id"].unique().sort().to_list() == sorted([str(a), str(b)])
    assert s.filter(pl.col("flight_id") == str(b)).height == 101
    out2 = tmp_path / "out2.parquet"
    assert main(["ingest", str(a), str(bad), "-o", str(out2)]) == 1
    assert "c.csv: REJECTED" in capsys.readouterr().err and out2.exists()
    out3 = tmp_path / "out3.parquet"
    assert main(["ingest", str(a), str(bad), "-o", str(out3), "--strict"]) == 1 and not out3.exists()


def test_control_characters_of_a_log_never_reach_the_terminal(tmp_path):
    """A file name and a cell with an ANSI escape sequence and a carriage return: shown as \\xNN (issue 11 §5)."""
    import subprocess
    import sys

    f = tmp_path / "evil\x1b[2J\rname.csv"
    f.write_text("time(millisecond),latitude,longitude\n0,\x1b[31mred,1\n")
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "check", str(f)], capture_output=True, text=True)
    assert proc.returncode == 1
    assert "\x1b" not in proc.stdout + proc.stderr and "\r" not in proc.stdout + proc.stderr
    assert "\\x1b[2J\\x0dname.csv" in proc.stdout
