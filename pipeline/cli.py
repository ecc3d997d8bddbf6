"""`flyinf` console script. Subcommands register themselves in ``COMMANDS`` (name -> (configure, run)):
``configure(parser)`` adds arguments, ``run(args) -> int`` returns the exit code. Add a subcommand with
``COMMANDS["name"] = (configure, run)`` (plus a help line in ``HELP``)."""
from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from pathlib import Path

from pipeline.errors import printable  # file names and cells come from logs: no control characters to the terminal

__all__ = ["main", "COMMANDS", "HELP"]

COMMANDS: dict[str, tuple[Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]] = {}
HELP: dict[str, str] = {}


def _canon_args(p: argparse.ArgumentParser) -> None:
    from pipeline.flightlogs.detect import FORMATS

    p.add_argument("files", nargs="+", metavar="FILE", help="flight logs (format detected from content)")
    p.add_argument("--format", choices=FORMATS, default=None, help="override format detection")
    p.add_argument("--rate-hz", type=float, default=10.0, help="resampling rate [Hz] (default 10)")
    p.add_argument("--gap-s", type=float, default=1.0, help="gaps longer than this stay gaps [s] (default 1)")
    p.add_argument("--topic", default=None, help="ROS 2 MCAP topic (default: auto, odometry preferred)")


def _canon_config(args):
    from pipeline.flightlogs.config import CanonConfig

    return CanonConfig(rate_hz=args.rate_hz, gap_s=args.gap_s, mcap_topic=args.topic)


def _check_configure(p: argparse.ArgumentParser) -> None:
    _canon_args(p)


def _check_run(args: argparse.Namespace) -> int:
    from pipeline.errors import PipelineError
    from pipeline.flightlogs import read_log

    cfg = _canon_config(args)
    bad = 0
    for f in args.files:
        try:
            fl = read_log(f, args.format, config=cfg)
        except PipelineError as e:
            bad += 1
            print(f"{printable(f)}: REJECTED\n  problem: {printable(e)}")
            continue
        m = fl.meta
        first = m.warnings[0] if m.warnings else "none"
        extra = f"  topic: {printable(m.extra['topic'])}\n" if "topic" in m.extra else ""
        if "modes" in m.extra:
            from pipeline.flightlogs.mavlogs import mission_targets

            modes = list(dict.fromkeys(v for _, v in m.extra["modes"]))
            items = m.extra.get("mission", {}).get("items", [])
            extra += (f"  flight modes: {printable(' -> '.join(v for _, v in m.extra['modes'][:12]))}"
                      f"{' ...' if len(m.extra['modes']) > 12 else ''} ({len(modes)} distinct)\n"
                      f"  mission items: {len(items)} ({len(mission_targets(m.extra))} waypoints as targets)\n")
        print(f"{printable(f)}: OK\n  format: {m.format}\n  duration: {m.duration_s:.1f} s\n  rows: {m.n_raw_rows}\n"
              f"  invalid rows: {m.n_invalid_rows}\n  samples: {m.n_samples} at {cfg.rate_hz:g} Hz "
              f"({m.n_valid_samples} valid)\n{extra}  first problem: {printable(first)}")
    return 1 if bad else 0


def _ingest_configure(p: argparse.ArgumentParser) -> None:
    _canon_args(p)
    p.add_argument("-o", "--output", required=True, metavar="OUT.parquet", help="canonical samples table")
    p.add_argument("--strict", action="store_true", help="write nothing if any file is rejected")


def _ingest_run(args: argparse.Namespace) -> int:
    from pipeline.errors import PipelineError
    from pipeline.flightlogs.writer import SamplesWriter, write_flight

    cfg = _canon_config(args)
    if args.strict:  # check everything first, write nothing on a rejection
        rc = _check_quiet(args, cfg)
        if rc:
            print("file(s) rejected; nothing written (--strict)", file=sys.stderr)
            return rc
    bad = 0
    with SamplesWriter(Path(args.output)) as w:
        for f in args.files:  # one flight at a time, block by block, rolled back if rejected (bounded memory)
            try:
                m = write_flight(w, f, str(f), args.format, config=cfg)
            except PipelineError as e:
                bad += 1
                print(f"{printable(f)}: REJECTED: {printable(e)}", file=sys.stderr)
                continue
            print(f"{printable(f)}: {m.format}, {m.n_raw_rows} rows -> {m.n_samples} samples", file=sys.stderr)
    print(f"wrote {args.output} ({w.n_rows} samples)", file=sys.stderr)
    return 1 if bad else 0


def _check_quiet(args, config) -> int:
    from pipeline.errors import PipelineError
    from pipeline.flightlogs import read_log

    bad = 0
    for f in args.files:
        try:
            read_log(f, args.format, config=config)
        except PipelineError as e:
            bad += 1
            print(f"{printable(f)}: REJECTED: {printable(e)}", file=sys.stderr)
    return 1 if bad else 0


def _plan_configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("mission", metavar="MISSION", help="mission file (JSON or YAML: depot, targets, obstacles, n_uavs)")
    p.add_argument("--world-model", default="models/worldmodel", help="world model folder (default models/worldmodel)")
    p.add_argument("--params", default="params.yaml",
                   help="params file whose `planner` section configures the planner (default params.yaml; "
                        "built-in defaults when the file does not exist)")
    p.add_argument("--new-target", metavar="X,Y[,Z]", action="append", default=[],
                   help="then insert a new target (repeatable, in order)")
    p.add_argument("-o", "--output", metavar="DECISION.json", help="write the decision (routes, Δ, candidates) as JSON")
    p.add_argument("--top", type=int, default=5, help="candidates printed per level (default 5)")
    p.add_argument("--simulate", metavar="LOG.parquet",
                   help="also fly the decision in the closed-loop simulator and write its per-tick log")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulator's noise (default 0)")
    p.add_argument("--figure", metavar="FIG.png",
                   help="draw the decision (and, with --simulate, the flown trajectories) to a PNG")


def _decision_json(d) -> dict:
    return {"routes": d.routes, "delta": dict(d.delta), "mission_words": d.mission_words, "route_words": d.route_words,
            "latency_s": d.latency_s,
            "candidates": {k: r.candidates.to_dicts() for k, r in d.records.items()}}


def _plan_run(args: argparse.Namespace) -> int:
    import numpy as np
    import polars as pl

    from pipeline.errors import PipelineError
    from pipeline.inference import Planner, PlannerConfig
    from pipeline.io import write_json
    from pipeline.scenarios import read_mission_file
    from pipeline.worldmodel import WorldModel

    try:
        inst = read_mission_file(args.mission)
        cfg, sim_cfg, field = PlannerConfig(), None, None
        if Path(args.params).exists():
            from pipeline.params import load_params

            p = load_params(args.params, sections=("planner", "simulation", "expert"))
            cfg, sim_cfg, field = p.planner, p.simulation, p.expert.planner
        planner = Planner(WorldModel.load(args.world_model), cfg, field)
        new = []
        for s in args.new_target:
            try:
                xyz = [float(v) for v in s.split(",")]
            except ValueError:
                xyz = []
            if len(xyz) not in (2, 3):
                print(f"--new-target {s!r}: expected X,Y or X,Y,Z", file=sys.stderr)
                return 2
            new.append(xyz)
    except PipelineError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    # the first decision of a process loads the compiled kernels (about a second): a warm-up decision takes
    # that one-off cost, so that the times printed are what a running planner takes
    t0 = time.perf_counter()
    warm = planner.plan(inst)
    if new:
        planner.on_new_target(warm, warm.instance, new[0])
    startup = time.perf_counter() - t0
    d = planner.plan(inst)
    times = [f"plan {d.latency_s * 1e3:.1f} ms"]
    for xyz in new:
        d = planner.on_new_target(d, d.instance, xyz)
        times.append(f"new target {d.latency_s * 1e3:.2f} ms")
    print(f"{d.instance.name or args.mission}: {d.instance.n_targets} targets, {d.n_used} of {len(d.routes)} UAVs fly"
          f" (decided in {', '.join(times)}; one-off start-up {startup * 1e3:.0f} ms)")
    for q, r in enumerate(d.routes):
        if r:
            print(f"  UAV {q}: {' '.join(map(str, r))}   [{d.mission_words[q]} | {d.route_words[q]}]")
    print("  Δ: " + ", ".join(f"{k} {v:.3f}" for k, v in d.delta.items()))
    with pl.Config(tbl_rows=args.top, tbl_cols=12, tbl_width_chars=160, fmt_str_lengths=40):
        for level, rec in d.records.items():
            t = rec.candidates.sort("score").head(args.top)
            cols = [c for c in ("uav_id", "source", "word", "delta", "surprise", "score", "cost", "q_novel", "selected")
                    if c in t.columns]
            print(f"\n{level} candidates ({rec.candidates.height}, best {args.top} by score):\n{t.select(cols)}")
    if args.output:
        write_json(_decision_json(d), args.output)
        print(f"\nwrote {args.output}")
    res = None
    if args.simulate:
        from pipeline.control.simulator import SimConfig, simulate
        from pipeline.io import write_table

        res = simulate(inst, _Replay(planner, inst, new), sim_cfg or SimConfig(), cfg.filter,
                       np.random.default_rng(args.seed))
        write_table(res.log_table(inst.mission_id, "active_inference"), args.simulate, "sim_log")
        print(f"simulated: makespan {res.makespan:.1f} s, min separation {res.min_sep:.1f} m, min obstacle clearance "
              f"{res.min_obs_clear:.1f} m, flagged {res.flagged}; wrote {args.simulate} ({res.log.height} rows)")
    if args.figure:
        from pipeline.reports.planner import decision_figure

        decision_figure(d, args.figure, n_original=inst.n_targets, sim=res,
                        gains=planner.motion.gain if planner.motion.available else None)
        print(f"wrote {args.figure}")
    return 0


class _Replay:
    """The planner with the CLI's new targets inserted before take-off (the simulated flight flies the
    printed decision)."""

    def __init__(self, planner, instance, new):
        self.planner, self.new, self.motion = planner, new, planner.motion

    def plan(self, instance, rng=None):
        d = self.planner.plan(instance, rng)
        for xyz in self.new:
            d = self.planner.on_new_target(d, d.instance, xyz)
        return d

    def on_new_target(self, *a, **k):
        return self.planner.on_new_target(*a, **k)

    def motion_step(self, ctx):
        return self.planner.motion_step(ctx)

    def field_params(self, instance):
        return self.planner.field_params(instance)


def _report_configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--open", action="store_true", help="open the page in the default web browser")
    p.add_argument("--root", default=".", metavar="DIR", help="the project (default: the current directory)")


def _report_run(args: argparse.Namespace) -> int:
    import datetime as dt
    import webbrowser

    page = (Path(args.root) / "reports" / "index.html").resolve()
    if not page.is_file():
        print(f"{printable(page)}: no results page yet; run `make repro` (or `dvc repro`) in "
              f"{printable(Path(args.root).resolve())} first", file=sys.stderr)
        return 1
    when = dt.datetime.fromtimestamp(page.stat().st_mtime).isoformat(" ", "seconds")
    print(f"results page: {printable(page)}\n  written {when}, {page.stat().st_size / 1e6:.1f} MB\n"
          f"  open: {page.as_uri()}\n  also: {printable(page.parent / 'REPORT.md')} (Markdown, static figures)")
    if args.open and not webbrowser.open(page.as_uri()):
        print("  no web browser found here: open the address above", file=sys.stderr)
    return 0


COMMANDS["check"] = (_check_configure, _check_run)
HELP["check"] = "check flight logs: detected format, duration, rows, invalid rows, first problem"
COMMANDS["ingest"] = (_ingest_configure, _ingest_run)
HELP["ingest"] = "canonicalise flight logs into one samples Parquet table"
COMMANDS["plan"] = (_plan_configure, _plan_run)
HELP["plan"] = "plan a mission file with the online active-inference planner: routes, Δ per level, candidates"
COMMANDS["report"] = (_report_configure, _report_run)
HELP["report"] = "print where the results page (reports/index.html) is; --open opens it in the browser"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="flyinf", description="Flying by Inference command line")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (configure, _) in COMMANDS.items():
        configure(sub.add_parser(name, help=HELP.get(name, ""), description=HELP.get(name, "")))
    args = parser.parse_args(argv)
    return COMMANDS[args.command][1](args)


if __name__ == "__main__":
    sys.exit(main())
