"""pyarrow schemas of every table (DESIGN §4) and :func:`validate`.

Each schema carries metadata ``table`` (its name), ``schema_version`` and ``stage`` (the DVC stage that
rebuilds it). Writers call :func:`validate` (through :mod:`pipeline.io`); readers refuse a table whose
name/version they do not know, with a message that says how to rebuild it.
"""
from __future__ import annotations

import pyarrow as pa

from pipeline.errors import SchemaError

__all__ = ["SCHEMAS", "SchemaError", "schema", "polars_schema", "validate"]

f64, f32, i64, i32, i16, i8, utf8, boolean = (pa.float64(), pa.float32(), pa.int64(), pa.int32(), pa.int16(),
                                              pa.int8(), pa.string(), pa.bool_())


def _s(name: str, stage: str, version: int, cols: list[tuple], nullable: tuple[str, ...] = ()) -> pa.Schema:
    fields = [pa.field(c, t, nullable=(c in nullable)) for c, t in cols]
    return pa.schema(fields, metadata={"table": name, "schema_version": str(version), "stage": stage})


SCHEMAS: dict[str, pa.Schema] = {
    "missions": _s("missions", "scenarios", 1, [
        ("mission_id", i64), ("split", utf8), ("depot_x", f64), ("depot_y", f64), ("depot_z", f64),
        ("area_w", f64), ("area_h", f64), ("n_targets", i32), ("n_uavs_available", i32),
        ("d_min", f64), ("d_min_obs", f64), ("cruise_speed", f64), ("altitude", f64), ("seed", i64)]),
    "targets": _s("targets", "scenarios", 1, [
        ("mission_id", i64), ("target_id", i32), ("x", f64), ("y", f64), ("z", f64)]),
    "obstacles": _s("obstacles", "scenarios", 1, [
        ("mission_id", i64), ("obstacle_id", i32), ("kind", utf8), ("cx", f64), ("cy", f64), ("r", f64),
        ("vx", f64), ("vy", f64)]),
    "plans": _s("plans", "expert", 1, [
        ("mission_id", i64), ("planner", utf8), ("uav_id", i32), ("seq", i32), ("target_id", i32)]),
    "trajectories": _s("trajectories", "expert", 1, [
        ("mission_id", i64), ("planner", utf8), ("uav_id", i32), ("t", f64), ("x", f64), ("y", f64), ("z", f64),
        ("vx", f64), ("vy", f64), ("vz", f64), ("leg", i32), ("u_att", f64), ("u_rep", f64)]),
    # solve_s lives in `timings` (not cached by DVC) so that `costs` is deterministic; see docs/design.md
    "costs": _s("costs", "expert", 2, [
        ("mission_id", i64), ("planner", utf8), ("j_dist", f64), ("j_bal", f64), ("j_obs", f64), ("j_uav", f64),
        ("j_total", f64), ("makespan", f64), ("n_uavs_used", i32), ("min_sep", f64), ("min_obs_clear", f64),
        ("n_flagged", i32), ("safety", utf8), ("repair", utf8), ("j_before", f64), ("makespan_before", f64)],
        nullable=("j_before", "makespan_before")),
    "timings": _s("timings", "expert", 1, [("mission_id", i64), ("planner", utf8), ("solve_s", f64)]),
    "flights": _s("flights", "ingest", 1, [
        ("flight_id", utf8), ("experiment_id", utf8), ("uav_id", i32), ("file", utf8), ("sha256", utf8),
        ("format", utf8), ("n_samples", i64), ("duration_s", f64), ("t0_utc", utf8), ("origin_lat", f64),
        ("origin_lon", f64), ("origin_alt", f64), ("status", utf8), ("reason", utf8), ("synthetic", boolean)],
        nullable=("t0_utc", "origin_lat", "origin_lon", "origin_alt", "reason", "format", "sha256", "uav_id",
                  "duration_s")),
    "samples": _s("samples", "ingest", 1, [
        ("flight_id", utf8), ("t", f64), ("x", f64), ("y", f64), ("z", f64), ("vx", f64), ("vy", f64), ("vz", f64),
        ("yaw", f64), ("lat", f64), ("lon", f64), ("alt", f64), ("valid", boolean)],
        nullable=("x", "y", "z", "vx", "vy", "vz", "yaw", "lat", "lon", "alt")),
    "visits": _s("visits", "ingest", 1, [
        ("flight_id", utf8), ("experiment_id", utf8), ("uav_id", i32), ("target_id", i32), ("t_arrive", f64),
        ("t_leave", f64), ("x", f64), ("y", f64)]),
    # beyond DESIGN §4 (ingest): experiment targets (id 0 = depot; manifest or dwell clusters) and pilot allocation
    "exp_targets": _s("exp_targets", "ingest", 1, [
        ("experiment_id", utf8), ("target_id", i32), ("x", f64), ("y", f64), ("z", f64), ("source", utf8)],
        nullable=("z",)),
    "pilot_plans": _s("pilot_plans", "ingest", 1, [
        ("experiment_id", utf8), ("uav_id", i32), ("seq", i32), ("target_id", i32)]),
    "segments": _s("segments", "features_sim features_real", 1, [
        ("source", utf8), ("mission_or_flight_id", utf8), ("uav_id", i32), ("leg", i32), ("window", i32),
        ("t0", f64), ("t1", f64), ("v", f64), ("psi_dot", f64), ("kappa", f64), ("rho", f64),
        ("d_obs_min", f64), ("d_uav_min", f64), ("v_z", f64), ("letter", i32)],
        nullable=("letter", "kappa", "rho", "d_obs_min", "d_uav_min", "v_z")),
    # beyond DESIGN §4 (worldmodel): the saved world model's dictionaries (id 0 = novelty ∅) and cost statistics
    "wm_dictionaries": _s("wm_dictionaries", "worldmodel", 1, [
        ("level", utf8), ("id", i32), ("word", utf8), ("count", i64)]),
    # beyond DESIGN §4 (closed loop, pipeline.control.simulator): per tick and airborne UAV, truth and estimate
    "sim_log": _s("sim_log", "evaluate_sim", 1, [
        ("mission_id", i64), ("planner", utf8), ("uav_id", i32), ("t", f64), ("x", f64), ("y", f64), ("z", f64),
        ("vx", f64), ("vy", f64), ("vz", f64), ("x_est", f64), ("y_est", f64), ("z_est", f64), ("leg", i32),
        ("letter", i32), ("delta", f64)], nullable=("delta",)),
    # beyond DESIGN §4 (evaluate_sim): plan-level and closed-loop rows of every planner, and their latencies
    "sim_runs": _s("sim_runs", "evaluate_sim", 1, [
        ("mission_id", i64), ("n_targets", i32), ("planner", utf8), ("phase", utf8), ("n_uavs", i32),
        ("distance", f64), ("completion_s", f64), ("objective", f64), ("division_ari", f64), ("order_tau", f64),
        ("order_ned", f64), ("order_tau_undirected", f64), ("delta_mission", f64), ("delta_route", f64),
        ("delta_motion", f64), ("delta_total", f64)],
        nullable=("division_ari", "order_tau", "order_ned", "order_tau_undirected", "delta_mission", "delta_route",
                  "delta_motion", "delta_total")),
    # motion_*_share: of the flight's motion decisions, Δ flat (within 0.05 nats) / the least Δ executed;
    # delta_pre/post/late: mean motion Δ before, just after and long after the first new target (NaN: none)
    # nominal_s: nominal completion time of the routes flown (with a new target); t_<phase>: UAV-seconds per flight
    # phase (pipeline.control.simulator.PHASES), v_cruise: mean true speed while cruising (issue 24 §3)
    # shared: flown by every planner (the comparisons' sample); sep_violated: min_sep < d_min; obs_entered: clearance
    # below d_min_obs (an inflated obstacle entered), both over the whole flight (swept, not sampled)
    "sim_flights": _s("sim_flights", "evaluate_sim", 3, [
        ("mission_id", i64), ("n_targets", i32), ("planner", utf8), ("filter", utf8), ("new_target", boolean),
        ("shared", boolean), ("sep_violated", boolean), ("obs_entered", boolean),
        ("makespan", f64), ("flown_distance", f64), ("min_sep", f64), ("sep_violation_s", f64), ("min_obs_clear", f64),
        ("inside_obstacle_s", f64), ("n_flagged", i32), ("rmse_est", f64), ("rmse_raw", f64), ("heading_rate", f64),
        ("jerk", f64), ("motion_delta", f64), ("n_decisions", i32), ("n_uavs", i32), ("motion_flat_share", f64),
        ("motion_argmin_share", f64), ("delta_pre", f64), ("delta_post", f64), ("delta_late", f64),
        ("nominal_s", f64), ("t_hover", f64), ("t_depart", f64), ("t_cruise", f64), ("t_approach", f64),
        ("v_cruise", f64)],
        nullable=("heading_rate", "jerk", "motion_delta", "rmse_est", "rmse_raw", "motion_flat_share",
                  "motion_argmin_share", "delta_pre", "delta_post", "delta_late", "v_cruise")),
    "sim_timings": _s("sim_timings", "evaluate_sim", 1, [
        ("mission_id", i64), ("planner", utf8), ("phase", utf8), ("latency_s", f64)]),
    # beyond DESIGN §4 (pilot_sim): the synthetic pilots' noise-free flown state per logged sample (scoring only)
    "pilot_truth": _s("pilot_truth", "pilot_sim", 1, [
        ("experiment_id", utf8), ("uav_id", i32), ("t", f64), ("x", f64), ("y", f64), ("z", f64), ("vx", f64),
        ("vy", f64), ("vz", f64)]),
    # beyond DESIGN §4 (ablations): the proposed planner per test mission under each variant, its decision counts
    "ablations": _s("ablations", "ablations", 1, [
        ("mission_id", i64), ("n_targets", i32), ("variant", utf8), ("n_uavs", i32), ("objective", f64),
        ("cost_vs_expert", f64), ("distance", f64), ("completion_s", f64), ("delta_mission", f64),
        ("delta_route", f64), ("delta_motion", f64),
        *[(f"{lvl}_{k}", i32) for lvl in ("mission", "route", "motion") for k in ("n", "argmin", "tie", "flat")],
        ("mission_model", i32)], nullable=("cost_vs_expert", "delta_motion")),
    # beyond DESIGN §4 (ablations): the proposed planner and Q-learning with the same number of UAVs, per mission
    "equal_fleet": _s("equal_fleet", "ablations", 1, [
        ("mission_id", i64), ("n_targets", i32), ("n_uavs_proposed", i32), ("n_uavs_qlearning", i32),
        ("distance_proposed", f64), ("distance_qlearning", f64), ("completion_proposed", f64),
        ("completion_qlearning", f64)]),
    # beyond DESIGN §4 (belief_correction): per real window, its start position and its letters
    # truth: the window's ground-truth letter where the log has one (pilot_sim), else null
    "belief": _s("belief", "belief_correction", 2, [
        ("experiment_id", utf8), ("flight_id", utf8), ("uav_id", i32), ("window", i32), ("t0", f64), ("t1", f64),
        ("x", f64), ("y", f64), ("z", f64), ("observed", i32), ("prior", i32), ("forecast", i32), ("corrected", i32),
        ("decoded", i32), ("truth", i32), ("loglik", f64), ("n_train_windows", i64)],
        nullable=("x", "y", "z", "truth")),
    # beyond DESIGN §4 (success_rate): per real experiment, the four success levels (null = not applicable)
    # targets: manifest | mission (the log's own uploaded mission) | dwell | none; route_flown: the planner's order
    # against the order the vehicles actually flew (first visits); formats, duration_s: of the experiment's logs
    "success": _s("success", "success_rate", 2, [
        ("experiment_id", utf8), ("n_flights", i32), ("synthetic", boolean), ("targets", utf8),
        ("pilot_allocation", boolean), ("formats", utf8), ("duration_s", f64),
        ("n_targets", i32), ("scale", f64), ("n_uavs_planned", i32), ("division", f64), ("route", f64),
        ("route_flown", f64), ("motion", f64), ("completion", f64), ("division_ari", f64), ("order_tau", f64),
        ("unseen_completion", f64), ("delta_mission", f64), ("unseen_delta_mission", f64), ("makespan_s", f64)],
        nullable=("duration_s", "scale", "n_uavs_planned", "division", "route", "route_flown", "motion", "completion",
                  "division_ari", "order_tau", "unseen_completion", "delta_mission", "unseen_delta_mission",
                  "makespan_s")),
    "wm_costs": _s("wm_costs", "worldmodel", 1, [
        ("level", utf8), ("id", i32), ("stat", utf8), ("n", i64), ("mean", f64), ("std", f64)]),
}


def schema(name: str) -> pa.Schema:
    try:
        return SCHEMAS[name]
    except KeyError:
        raise SchemaError(f"unknown table {name!r} (known: {', '.join(sorted(SCHEMAS))})") from None


def polars_schema(name: str) -> dict:
    """The table's columns as a polars schema ``{column: dtype}`` in schema order (build empty or typed frames
    from it instead of re-typing the columns)."""
    import polars as pl

    sch = schema(name)      # empty columns from pa.nulls: Schema.empty_table() imports pandas (~0.3 s a process)
    return dict(pl.from_arrow(pa.Table.from_arrays([pa.nulls(0, f.type) for f in sch], schema=sch)).schema)


def validate(table: pa.Table, name_or_schema: str | pa.Schema, where: str = "") -> pa.Table:
    """Check ``table`` against a schema and return it cast to the exact schema (column order, types,
    metadata). Raises :class:`SchemaError` naming the table, column and (for nulls/non-finite) the row."""
    sch = schema(name_or_schema) if isinstance(name_or_schema, str) else name_or_schema
    tname = (sch.metadata or {}).get(b"table", b"?").decode()
    label = f"{where}: " if where else ""
    missing = [f.name for f in sch if f.name not in table.column_names]
    if missing:
        raise SchemaError(f"{label}table {tname!r}: missing column {missing[0]!r}")
    extra = [c for c in table.column_names if c not in sch.names]
    if extra:
        raise SchemaError(f"{label}table {tname!r}: unexpected column {extra[0]!r}")
    cols = []
    for f in sch:
        col = table.column(f.name)
        if col.type != f.type:
            try:
                col = col.cast(f.type, safe=True)
            except (pa.ArrowInvalid, pa.ArrowNotImplementedError) as e:
                raise SchemaError(f"{label}table {tname!r}: column {f.name!r} has type {col.type}, expected "
                                  f"{f.type} ({e})") from None
        if not f.nullable and col.null_count:
            import pyarrow.compute as pc

            row = pc.index(pc.is_null(col), True).as_py()
            raise SchemaError(f"{label}table {tname!r}: column {f.name!r} has a null at row {row}")
        cols.append(col)
    return pa.Table.from_arrays(cols, schema=sch)


def check_version(meta: dict[bytes, bytes] | None, name: str, where: str) -> None:
    """Refuse a stored table whose name/version this code does not know."""
    sch = schema(name)
    want = sch.metadata[b"schema_version"].decode()
    stage = sch.metadata[b"stage"].decode()
    meta = meta or {}
    got_t = meta.get(b"table", b"").decode()
    got_v = meta.get(b"schema_version", b"").decode()
    if got_t != name or got_v != want:
        raise SchemaError(f"{where}: table {got_t or '?'!r} schema version {got_v or '?'!r}, this code reads "
                          f"{name!r} version {want}; rebuild it with `dvc repro {stage}`")
