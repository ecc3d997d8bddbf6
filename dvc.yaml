stages:
  scenarios:
    cmd: python -m pipeline.stages.scenarios
    deps:
    - pipeline/__init__.py
    - pipeline/config.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/scenarios.py
    - pipeline/stages/warm.py
    params:
    - scenarios
    outs:
    - data/scenarios/missions.parquet
    - data/scenarios/targets.parquet
    - data/scenarios/obstacles.parquet
  expert:
    cmd: python -m pipeline.stages.expert
    deps:
    - data/scenarios/missions.parquet
    - data/scenarios/targets.parquet
    - data/scenarios/obstacles.parquet
    - pipeline/__init__.py
    - pipeline/config.py
    - pipeline/control/__init__.py
    - pipeline/control/field.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/parallel.py
    - pipeline/params.py
    - pipeline/reports/common.py
    - pipeline/reports/expert.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/expert.py
    - pipeline/stages/warm.py
    params:
    - expert
    - vehicle
    outs:
    - data/demos/plans
    - data/demos/trajectories
    - data/demos/costs
    - reports/figures/expert_demonstrations.png
  pilot_sim:
    cmd: python -m pipeline.stages.pilot_sim
    deps:
    - pipeline/__init__.py
    - pipeline/config.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/flightlogs
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/pilot_sim.py
    - pipeline/stages/warm.py
    params:
    - pilot_sim
    outs:
    - data/interim/pilot_sim
    - data/interim/pilot_truth.parquet
  ingest:
    cmd: python -m pipeline.stages.ingest
    deps:
    - data/raw/flights
    - data/interim/pilot_sim
    - pipeline/__init__.py
    - pipeline/config.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/flightlogs
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/ingest.py
    - pipeline/stages/warm.py
    params:
    - ingest
    outs:
    - data/flights/flights.parquet
    - data/flights/samples
    - data/flights/visits.parquet
    - data/flights/exp_targets.parquet
    - data/flights/pilot_plans.parquet
    - reports/ingest.json:
        cache: false
  features_sim:
    cmd: python -m pipeline.stages.features sim
    deps:
    - data/demos/trajectories
    - data/scenarios/missions.parquet
    - data/scenarios/obstacles.parquet
    - pipeline/__init__.py
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/control/__init__.py
    - pipeline/control/field.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/features.py
    - pipeline/stages/warm.py
    - pipeline/symbols/__init__.py
    - pipeline/symbols/features.py
    params:
    - features.window_s
    - features.d_clip_obs
    - features.d_clip_uav
    - features.v_eps
    - features.planner
    - features.split
    - features.chunk_rows
    - scenarios.d_min_obs
    - scenarios.d_min
    - expert.planner.d0_obs
    - expert.planner.d0_uav
    outs:
    - data/features/sim.parquet
  gng_sim:
    cmd: python -m pipeline.stages.gng sim
    deps:
    - data/features/sim.parquet
    - pipeline/__init__.py
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/control/__init__.py
    - pipeline/control/field.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/gng.py
    - pipeline/stages/warm.py
    - pipeline/symbols
    params:
    - gng.max_nodes
    - gng.lam
    - gng.eps_b
    - gng.eps_n
    - gng.a_max
    - gng.alpha
    - gng.d
    - gng.passes
    - gng.max_epochs
    - gng.tol
    - gng.anneal
    - gng.refine
    - gng.utility_moves
    - gng.random_state
    - gng.max_fit_samples
    outs:
    - models/gng/sim.npz
    - data/symbols/segments_sim.parquet
    - reports/gng_sim.json
  features_real:
    cmd: python -m pipeline.stages.features real
    deps:
    - data/flights/samples
    - data/flights/flights.parquet
    - pipeline/__init__.py
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/control/__init__.py
    - pipeline/control/field.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/features.py
    - pipeline/stages/warm.py
    - pipeline/symbols/__init__.py
    - pipeline/symbols/features.py
    params:
    - features.real_window_s
    - features.real_v_eps
    outs:
    - data/features/real.parquet
  gng_real:
    cmd: python -m pipeline.stages.gng real
    deps:
    - data/features/real.parquet
    - pipeline/__init__.py
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/control/__init__.py
    - pipeline/control/field.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/gng.py
    - pipeline/stages/warm.py
    - pipeline/symbols
    params:
    - gng.max_nodes_real
    - gng.lam
    - gng.eps_b
    - gng.eps_n
    - gng.a_max
    - gng.alpha
    - gng.d
    - gng.passes
    - gng.max_epochs
    - gng.tol
    - gng.anneal
    - gng.refine
    - gng.utility_moves
    - gng.random_state
    - gng.max_fit_samples
    outs:
    - models/gng/real.npz
    - data/symbols/segments_real.parquet
    - reports/gng_real.json
  worldmodel:
    cmd: python -m pipeline.stages.worldmodel
    deps:
    - data/scenarios/missions.parquet
    - data/scenarios/targets.parquet
    - data/demos/plans
    - data/symbols/segments_sim.parquet
    - pipeline/__init__.py
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/reports/common.py
    - pipeline/reports/figures.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/warm.py
    - pipeline/stages/worldmodel.py
    - pipeline/symbols
    - pipeline/worldmodel
    params:
    - worldmodel
    outs:
    - models/worldmodel
    - reports/figures/worldmodel_a_qused_given_nbucket.png
    - reports/figures/worldmodel_b_mission_given_context.png
    - reports/figures/worldmodel_c_route_given_mission.png
    - reports/figures/worldmodel_d_motion_given_route.png
    - reports/worldmodel.json
    - reports/metrics/worldmodel.json
  qlearning:
    cmd: python -m pipeline.stages.qlearning
    deps:
    - data/scenarios/missions.parquet
    - data/scenarios/targets.parquet
    - data/scenarios/obstacles.parquet
    - data/demos/plans
    - data/demos/trajectories
    - data/symbols/segments_sim.parquet
    - models/worldmodel
    - pipeline/__init__.py
    - pipeline/baselines
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/control
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/inference
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/qlearning.py
    - pipeline/stages/warm.py
    - pipeline/symbols
    - pipeline/worldmodel
    params:
    - qlearning
    - expert
    - worldmodel
    - vehicle
    outs:
    - models/qlearning/qtable.npz
    - reports/qlearning.json
  evaluate_sim:
    cmd: python -m pipeline.stages.evaluate_sim
    deps:
    - data/scenarios/missions.parquet
    - data/scenarios/targets.parquet
    - data/scenarios/obstacles.parquet
    - data/demos/plans
    - models/worldmodel
    - models/qlearning/qtable.npz
    - pipeline/__init__.py
    - pipeline/baselines
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/control
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/evaluation/__init__.py
    - pipeline/evaluation/metrics.py
    - pipeline/evaluation/simulated.py
    - pipeline/evaluation/summary.py
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/inference
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/parallel.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/evaluate_sim.py
    - pipeline/stages/warm.py
    - pipeline/symbols
    - pipeline/worldmodel
    params:
    - evaluate_sim
    - planner
    - simulation
    - expert
    - vehicle
    outs:
    - data/eval/sim_runs.parquet
    - data/eval/sim_flights.parquet
    - data/eval/sim_logs.parquet
    - reports/eval/summary.json
    - reports/plots/completion_time.csv
    - reports/plots/distance.csv
    - reports/plots/objective_vs_expert.csv
    - reports/plots/division_similarity.csv
    - reports/plots/order_similarity.csv
    - reports/plots/swarm_size.csv
    - reports/plots/makespan.csv
    - reports/plots/min_separation.csv
    - reports/plots/separation_violation.csv
    - reports/eval/headline.json
    - reports/eval/compare.json
    metrics:
    - reports/metrics/sim.json:
        cache: false
    - reports/metrics/sim_proposed_pf.json:
        cache: false
    - reports/metrics/sim_ga_rf.json:
        cache: false
    - reports/metrics/sim_qlearning.json:
        cache: false
    - reports/metrics/sim_insertion.json:
        cache: false
    - reports/metrics/sim_pyvrp.json:
        cache: false
    - reports/metrics/sim_ortools.json:
        cache: false
  ablations:
    cmd: python -m pipeline.stages.ablations
    deps:
    - data/scenarios/missions.parquet
    - data/scenarios/targets.parquet
    - data/scenarios/obstacles.parquet
    - data/demos/plans
    - data/symbols/segments_sim.parquet
    - models/worldmodel
    - models/qlearning/qtable.npz
    - pipeline/__init__.py
    - pipeline/baselines
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/control
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/evaluation/__init__.py
    - pipeline/evaluation/ablations.py
    - pipeline/evaluation/metrics.py
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/inference
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/parallel.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/reports/ablation_figures.py
    - pipeline/reports/common.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/ablations.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/warm.py
    - pipeline/symbols
    - pipeline/worldmodel
    params:
    - ablations
    - planner
    - expert
    - worldmodel
    - vehicle
    outs:
    - models/worldmodel_curve
    - data/eval/ablations.parquet
    - data/eval/equal_fleet.parquet
    - reports/eval/ablations.json
    - reports/figures/fig_learning_curve.png
  belief_correction:
    cmd: python -m pipeline.stages.belief_correction
    deps:
    - data/symbols/segments_real.parquet
    - models/gng/real.npz
    - data/flights/flights.parquet
    - data/flights/samples
    - data/interim/pilot_truth.parquet
    - pipeline/__init__.py
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/control/__init__.py
    - pipeline/control/field.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/evaluation/__init__.py
    - pipeline/evaluation/belief_correction.py
    - pipeline/evaluation/path_prediction.py
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/reports/common.py
    - pipeline/reports/real_figures.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/belief_correction.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/warm.py
    - pipeline/symbols
    params:
    - belief_correction
    - features.real_window_s
    - features.real_v_eps
    outs:
    - data/eval/belief.parquet
    - reports/eval/belief.json
    - reports/figures/fig19_velocity_transitions.png
    - reports/figures/fig20_belief_errors.png
    - reports/figures/fig21_belief_trajectory.png
    - reports/figures/fig22_belief_labels.png
  success_rate:
    cmd: python -m pipeline.stages.success_rate
    deps:
    - data/flights/flights.parquet
    - data/flights/exp_targets.parquet
    - data/flights/pilot_plans.parquet
    - data/flights/visits.parquet
    - data/flights/samples
    - data/eval/belief.parquet
    - reports/eval/belief.json
    - models/gng/real.npz
    - models/worldmodel
    - data/scenarios/missions.parquet
    - data/scenarios/targets.parquet
    - pipeline/__init__.py
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/control
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/evaluation
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/inference
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/reports/common.py
    - pipeline/reports/real_figures.py
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/success_rate.py
    - pipeline/stages/warm.py
    - pipeline/symbols
    - pipeline/worldmodel
    params:
    - success_rate
    - planner
    - simulation
    - expert
    - vehicle
    outs:
    - data/eval/success.parquet
    - reports/eval/real.json
    - reports/figures/fig23_unseen_layout.png
    - reports/figures/fig24_path_prediction.png
    - reports/figures/fig25_success_rates.png
    metrics:
    - reports/metrics/real.json:
        cache: false
  report_sim:
    cmd: python -m pipeline.stages.report_sim
    deps:
    - data/eval/sim_runs.parquet
    - data/eval/sim_flights.parquet
    - data/eval/sim_logs.parquet
    - reports/eval/headline.json
    - reports/eval/compare.json
    - reports/eval/ablations.json
    - reports/figures/fig_learning_curve.png
    - reports/eval/summary.json
    - reports/metrics/sim.json
    - reports/metrics/sim_proposed_pf.json
    - reports/metrics/sim_ga_rf.json
    - reports/metrics/sim_qlearning.json
    - reports/metrics/sim_insertion.json
    - reports/metrics/sim_pyvrp.json
    - reports/metrics/sim_ortools.json
    - data/scenarios/missions.parquet
    - data/scenarios/targets.parquet
    - data/scenarios/obstacles.parquet
    - data/demos/plans
    - data/demos/trajectories
    - data/demos/costs
    - models/worldmodel
    - reports/figures/worldmodel_a_qused_given_nbucket.png
    - reports/figures/worldmodel_b_mission_given_context.png
    - reports/figures/worldmodel_c_route_given_mission.png
    - reports/figures/worldmodel_d_motion_given_route.png
    - pipeline/__init__.py
    - pipeline/baselines
    - pipeline/batches.py
    - pipeline/config.py
    - pipeline/control
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/evaluation/__init__.py
    - pipeline/evaluation/claims.py
    - pipeline/evaluation/metrics.py
    - pipeline/evaluation/simulated.py
    - pipeline/evaluation/summary.py
    - pipeline/expert
    - pipeline/geometry.py
    - pipeline/inference
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/parallel.py
    - pipeline/params.py
    - pipeline/reduce.py
    - pipeline/reports
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/report_sim.py
    - pipeline/stages/warm.py
    - pipeline/symbols
    - pipeline/worldmodel
    params:
    - evaluate_sim
    - planner
    - expert
    - vehicle
    outs:
    - reports/figures/fig02_ga_rf_solution.png
    - reports/figures/fig04_abnormality.png
    - reports/figures/fig05_06_execution.png
    - reports/figures/fig07_08_new_target.png
    - reports/figures/fig09_10_filters.png
    - reports/figures/fig11_rmse.png
    - reports/figures/fig12_proposed_vs_qlearning.png
    - reports/figures/fig13_completion_distance.png
    - reports/figures/fig14_similarity.png
    - reports/figures/fig15_swarm_size.png
    - reports/sections/sim.json
  report:
    cmd: python -m pipeline.stages.report
    deps:
    - reports/sections/sim.json
    - reports/eval/headline.json
    - reports/eval/summary.json
    - reports/eval/compare.json
    - reports/eval/ablations.json
    - reports/eval/belief.json
    - reports/eval/real.json
    - reports/figures/fig19_velocity_transitions.png
    - reports/figures/fig20_belief_errors.png
    - reports/figures/fig21_belief_trajectory.png
    - reports/figures/fig22_belief_labels.png
    - reports/figures/fig23_unseen_layout.png
    - reports/figures/fig24_path_prediction.png
    - reports/figures/fig25_success_rates.png
    - pipeline/__init__.py
    - pipeline/config.py
    - pipeline/dispatch.py
    - pipeline/errors.py
    - pipeline/evaluation/__init__.py
    - pipeline/evaluation/claims.py
    - pipeline/evaluation/metrics.py
    - pipeline/evaluation/summary.py
    - pipeline/geometry.py
    - pipeline/io.py
    - pipeline/kernel_cache.py
    - pipeline/params.py
    - pipeline/reports
    - pipeline/scenarios.py
    - pipeline/schemas.py
    - pipeline/stages/__init__.py
    - pipeline/stages/common.py
    - pipeline/stages/dvcfile.py
    - pipeline/stages/report.py
    - pipeline/stages/warm.py
    params:
    - evaluate_sim
    outs:
    - reports/REPORT.md:
        cache: false
    - reports/index.html:
        cache: false
plots:
- completion_time:
    template: linear
    title: nominal completion time [s] by N
    x: N
    y:
      reports/plots/completion_time.csv:
      - proposed
      - ga_rf
      - qlearning
      - insertion
      - pyvrp
      - ortools
- distance:
    template: linear
    title: total distance [m] by N
    x: N
    y:
      reports/plots/distance.csv:
      - proposed
      - ga_rf
      - qlearning
      - insertion
      - pyvrp
      - ortools
- objective_vs_expert:
    template: linear
    title: plan cost / expert's by N
    x: N
    y:
      reports/plots/objective_vs_expert.csv:
      - proposed
      - ga_rf
      - qlearning
      - insertion
      - pyvrp
      - ortools
- division_similarity:
    template: linear
    title: division similarity to the expert (ARI) by N
    x: N
    y:
      reports/plots/division_similarity.csv:
      - proposed
      - ga_rf
      - qlearning
      - insertion
      - pyvrp
      - ortools
- order_similarity:
    template: linear
    title: order similarity to the expert (Kendall tau) by N
    x: N
    y:
      reports/plots/order_similarity.csv:
      - proposed
      - ga_rf
      - qlearning
      - insertion
      - pyvrp
      - ortools
- swarm_size:
    template: linear
    title: UAVs flown by N
    x: N
    y:
      reports/plots/swarm_size.csv:
      - proposed
      - ga_rf
      - qlearning
      - insertion
      - pyvrp
      - ortools
- makespan:
    template: linear
    title: closed-loop completion time [s] by N
    x: N
    y:
      reports/plots/makespan.csv:
      - proposed
      - ga_rf
      - qlearning
      - insertion
      - pyvrp
      - ortools
- min_separation:
    template: linear
    title: minimum inter-UAV distance [m] by N
    x: N
    y:
      reports/plots/min_separation.csv:
      - proposed
      - ga_rf
      - qlearning
      - insertion
      - pyvrp
      - ortools
- separation_violation:
    template: linear
    title: time closer than d_min [s] by N
    x: N
    y:
      reports/plots/separation_violation.csv:
      - proposed
      - ga_rf
      - qlearning
      - insertion
      - pyvrp
      - ortools
