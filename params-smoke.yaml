# Smoke profile: overrides merged onto params.yaml by `make smoke` and tests/e2e (whole graph < 90 s).
scenarios:
  n_train: 40
  n_test: 10
  n_max: 25
expert:
  n_jobs: 1
  chunk_size: 10
  planner:
    generations: 30
    patience: 8
    time_budget_s: 2.0
qlearning:
  episodes: 200
evaluate_sim:
  n_missions: 6
  closed_loop: 2
  closed_loop_proposed: 3
  pyvrp_iterations: 100
  ortools_solutions: 5
  n_jobs: 1
  log_missions: 2
ablations:
  n_missions: 6
  n_jobs: 1
  chunk_size: 10
