# Flying by Inference — pipeline parameters (paper-scale defaults).
# Every key is required and validated (pipeline/config.py); an unknown or ill-typed key is an error.
# Smoke profile: params-smoke.yaml holds overrides merged onto this file (see `make smoke`).

vehicle:                 # the UAV, declared once: the expert's RF flights, the planner's workload, the closed loop
  service_s: 8.0         # hover time at each target [s]: workload W = L + v*service*n, and the hover of every simulator
  a_max: 4.0             # acceleration limit [m/s^2]
  wp_radius: 3.0         # a waypoint is reached within this radius [m]
  t_max_factor: 3.0      # a UAV not done after this multiple of its nominal flight time is flagged

scenarios:
  n_train: 5000          # training missions = expert demonstrations (paper: M = 5000)
  n_test: 1000           # test missions, independent seed
  seed_train: 1          # seed of the training split
  seed_test: 2           # seed of the test split
  n_min: 10              # minimum number of targets per mission
  n_max: 50              # maximum number of targets per mission
  area_w: 1000.0         # area width [m]
  area_h: 1000.0         # area height [m]
  altitude: 200.0        # flight altitude [m]
  depot_x: 500.0         # depot east [m] (centre of the area)
  depot_y: 500.0         # depot north [m]
  n_uavs: 8              # fleet available; the expert chooses how many fly
  n_static_min: 2        # static circular obstacles per mission, minimum
  n_static_max: 5        # ... maximum
  static_r_min: 20.0     # static obstacle radius, minimum [m]
  static_r_max: 60.0     # ... maximum [m]
  n_dynamic_min: 0       # dynamic (constant-velocity) obstacles per mission, minimum
  n_dynamic_max: 2       # ... maximum
  dynamic_r: 15.0        # dynamic obstacle radius [m]
  dynamic_speed: 3.0     # dynamic obstacle speed [m/s]
  d_min: 20.0            # minimum UAV-UAV separation [m]
  d_min_obs: 10.0        # minimum clearance to an obstacle boundary [m]
  cruise_speed: 15.0     # UAV cruise speed [m/s]
  target_clearance: 5.0  # targets lie at least d_min_obs + this from obstacle boundaries [m]

expert:
  seed: 7                # root seed; per-mission seeds derive from (seed, mission_id)
  n_jobs: 2              # joblib worker processes (-1 = all cores)
  backend: joblib        # joblib | dask (dask: LocalCluster or dask_scheduler)
  dask_scheduler: null   # address of a running dask scheduler, null = start a LocalCluster
  chunk_size: 25         # missions per parallel task
  part_missions: 1000    # missions per part of data/demos/{plans,trajectories,costs}/ (memory: ~one part)
  traj_rate_hz: 2.0      # sampling rate of the trajectories table [Hz]
  solve_test: true       # also solve the test split (expert baseline for evaluation)
  planner:
    objective: paper     # paper | minsum | minmax
    capacity: null       # minsum only: max targets per UAV (null = unlimited)
    n_uavs: null         # fleet override (null = the mission's n_uavs)
    mu_bal: 0.15         # weight of the workload balance term sum_q W_q^2 / l_ref, W_q = L_q + v*service*n_q
    l_ref: 1000.0        # reference length of the balance term [m]
    mu_launch: 100.0     # cost of launching one more UAV [m]
    mu_obs: 10.0         # weight of leg length inside inflated obstacles
    mu_uav: 50.0         # weight of J_uav (squared separation intrusion over ordered pairs, integrated over time)
    mu_obs_rf: 50.0      # weight of J_obs (squared obstacle-clearance intrusion, integrated over time)
    pop_size: 16         # GA population
    n_offspring: 8       # children per generation
    generations: 200     # maximum generations
    patience: 10         # generations without improvement before stopping
    time_budget_s: 10.0  # wall-clock cap per mission [s] (a safety net; patience stops first)
    tournament: 2        # tournament size
    p_mutation: 0.3      # probability of mutating a child
    p_ls: 1.0            # probability of local search on a child (memetic education)
    n_elite: 4           # elite polished by local search each generation
    rf: true             # fly the best elite plans with the repulsive-force simulator
    repair: true         # repair-or-reject unsafe RF flights (separation < d_min, inflated obstacle entered, unfinished)
    rf_k: 3              # number of distinct elite plans flown; the lowest full J wins
    dt: 0.25             # RF integration step [s]
    k_att: 1.0           # attractive gain
    d_sat: 15.0          # attractive potential turns conic beyond this distance [m]
    eta_obs: 2000.0      # obstacle repulsive gain
    eta_uav: 4000.0      # UAV-UAV repulsive gain
    d0_obs: 40.0         # obstacle influence distance beyond the safety margin [m]
    d0_uav: 40.0         # UAV influence distance beyond d_min [m]
    k_tan: 0.6           # tangential (right-hand rule) share of the repulsive push
    v_max_factor: 1.2    # speed limit = factor x cruise speed
    depot_radius: 30.0   # no UAV-UAV repulsion within this radius of the depot (staggered pad) [m]
    t_horizon: 6.0       # predictive (collision-cone) avoidance horizon [s]
    k_pred: 1.0          # predictive side-step speed, multiple of the cruise speed
    d_buffer: 15.0       # predictive avoidance keeps this buffer beyond d_min / d_min_obs [m]
    goal_relief: 30.0    # obstacle repulsion scaled by min(1, distance to waypoint / goal_relief) [m]
    rf_noise: 0.0        # std of white velocity noise in the RF simulator [m/s] (0 = deterministic)
    granular: 12         # local search neighbourhood: k nearest targets

gng:                     # Growing Neural Gas motion letters (Fritzke 1995), stage `gng`
  max_nodes: 60          # simulated motion features: maximum number of nodes (= motion letters)
  max_nodes_real: 16     # real-flight velocity features [v_h, v_z, psi_dot]: maximum number of nodes
  lam: 100               # lambda: insert a node every lam signals while below the maximum
  eps_b: 0.2             # winner learning rate (Fritzke 1995)
  eps_n: 0.006           # learning rate of the winner's topological neighbours (Fritzke 1995)
  a_max: 50              # edges older than a_max signals are removed (then isolated nodes)
  alpha: 0.5             # error decay of the two nodes between which a node is inserted
  d: 0.995               # global error decay: every error is multiplied by d after each signal
  passes: 3              # fine-tuning passes over the data once the maximum number of nodes is reached
  max_epochs: 200        # hard cap on passes over the data (growth + fine-tuning)
  tol: 0.0               # stop when a pass's quantisation error (standardised units) is <= tol; 0 = off
  anneal: 0.02           # eps_b and eps_n decay geometrically to this fraction over the fine-tuning passes
  refine: 15             # batch Lloyd iterations (per call) after the online passes; 0 = pure Fritzke GNG
  utility_moves: 30      # LBG-U rounds moving lowest-utility nodes into the highest-error cells (0 = off)
  random_state: 0        # seed of the initial nodes and of the sample order
  max_fit_samples: 2000000  # fit on a uniform sample of this many windows when there are more (bounded memory)

pilot_sim:               # synthetic human-piloted indoor flights (AirData CSV + manifest), labelled synthetic
  seed: 31               # root seed of the arena, allocations and pilot noise
  n_experiments: 3       # experiments (paper: 3)
  n_uavs: 2              # UAVs per experiment (paper: 2)
  n_targets: 10          # fixed targets in the arena, plus the depot (paper: 10)
  n_visited: 6           # targets visited per experiment (paper: 6)
  arena_w: 6.0           # arena width, east [m] (indoor)
  arena_h: 6.0           # arena depth, north [m]
  altitude: 3.5          # flight height above take-off [m] (paper: 10-15 ft, 3-4.6 m, indoors)
  cruise_speed: 0.5      # mean pilot cruise speed [m/s]
  rate_hz: 10.0          # log rate [Hz] (DJI logs: 10 Hz)
  hover_min_s: 2.5       # shortest hover at a target [s]
  hover_max_s: 5.0       # longest hover at a target [s]
  pos_noise: 0.01        # VIO position noise std [m]
  drift: 0.003           # VIO drift random walk [m / sqrt(s)]
  heading_wobble_deg: 4.0  # pilot heading wobble std [deg]
  vel_noise: 0.02        # std of the white noise on the logged velocity [m/s]
  p_not_nearest: 0.15    # chance a pilot claims its second-nearest unclaimed target (an occasional crossing)
  p_detour: 0.3          # chance a leg is flown through a lateral detour point
  detour_m: 0.4          # largest lateral offset of a detour point from the leg's midpoint [m]
  no_fix_s: 1.5          # first seconds logged without a position fix (lat = lon = 0), as DJI logs do
  origin_lat: 44.4027    # geodetic origin of the arena [deg] (a lab in Genoa)
  origin_lon: 8.9605     # geodetic origin of the arena [deg]
  origin_alt: 30.0       # arena floor altitude [m]
  units: mixed           # CSV header units: imperial | metric | mixed (alternate per experiment)

ingest:                  # flight logs -> flights, samples, visits (stage `ingest`)
  strict: false          # true: the stage fails on the first rejected file (default: list it, go on)
  include_pilot_sim: true  # also ingest the synthetic pilot_sim experiments
  cache_dir: .cache/ingest # per-file cache: unchanged logs are not read again (null = off; see docs/design.md)
  canon:                 # how a raw log becomes canonical `samples` (pipeline.flightlogs.CanonConfig)
    rate_hz: 10.0        # fixed resampling rate of `samples` [Hz]
    gap_s: 1.0           # raw gaps longer than this stay gaps (valid = false) [s]
    smooth_s: 0.5        # Savitzky-Golay window of velocities derived from positions [s]
    max_backwards_fraction: 0.01  # more backwards timestamps than this fraction rejects the file
    max_gap_s: 86400.0   # a timestamp this far after the previous one rejects the file (a corrupted stamp) [s]
    max_speed: 150.0     # a row jumping faster than this from the last kept one (or logging a faster velocity) is dropped [m/s]
    mcap_topic: null     # ROS 2 topic to read (null = auto, odometry preferred; a manifest may name one)
    min_tracked_fraction: 0.2  # a pose table with fewer tracked rows than this (the rest: dropouts, empty/NaN cells) is rejected
  visits:                # target visits and dwell detection (pipeline.flightlogs.VisitConfig)
    visit_radius: 0.5    # a visit = a stop within this horizontal radius of a target [m]
    v_dwell: 0.2         # dwell / stop = horizontal speed below this [m/s]
    t_dwell: 2.0         # ... for at least this long (visits: half of it inside the radius) [s]
    cluster_radius: 1.0  # dwell points of an experiment closer than this are one target [m]
    depot_radius: 1.0    # dwells within this radius of take-off are the depot, not a target [m]
    mission_radius: 5.0  # a waypoint of the log's own mission is visited within this radius when the log does not say when [m]

features:                # motion features phi of demonstration legs and flights -> segments (stage `features`)
  window_s: 2.0          # window length w of simulated legs [s]
  real_window_s: 2.0     # window length of real flights [s]
  d_clip_obs: null       # d_obs_min clip [m]; null = the RF influence distance, scenarios.d_min_obs + expert.planner.d0_obs
  d_clip_uav: null       # d_uav_min clip [m]; null = the RF influence distance, scenarios.d_min + expert.planner.d0_uav
  v_eps: 0.5             # below this speed the course is undefined: no heading change counted [m/s]
  real_v_eps: 0.1        # the same for real flights (the indoor pilots fly at ~0.5 m/s) [m/s]
  planner: expert        # planner whose trajectories are featurised
  split: train           # mission split featurised (the GNG and the world model learn from it)
  chunk_rows: 1000000    # rows processed at once in the distance computations (memory bound)

worldmodel:              # dictionaries, reference distributions, transitions (stage `worldmodel`)
  alpha: 0.01            # Dirichlet smoothing: p = (n_w + alpha) / (n + alpha K), K includes the novelty symbol (1 = Laplace)
  k_theta: 8             # spatial letters: sectors of the polar grid about the depot (<= 26)
  k_r: 2                 # spatial letters: rings of the polar grid (<= 10)
  r_max: 710.0           # outer radius of the polar grid [m]; farther targets join the last ring
  ring_spacing: area     # area (rings of equal area) | linear (rings of equal width)
  rotation_eps: 0.001    # route rotation sense is 'col' (collinear) when |2A| <= eps * sum r_i^2
  motion_max_len: 4      # motion word cap: at most this many runs (the longest) per leg
  planner: expert        # planner whose plans are the demonstrations
  split: train           # mission split the world model is fitted on
  fig_top_k: 15          # figures: symbols shown per axis, the rest aggregated into 'other'

planner:                 # online active-inference planner (pipeline.inference, DESIGN §5.3-§5.4)
  rule: delta                  # selection score: delta = the paper's argmin Δ (default); free_energy = Δ + surprise (an ablation)
  lambda_mission: 1.0          # λ_Msn of the total abnormality
  lambda_route: 1.0            # λ_Rte
  lambda_motion: 1.0           # λ_Mot
  mission:
    beta: 12.0                 # likelihood precision β_Msn of softmax(−β J) (calibrated on training missions)
    kappa: 2.0                 # weight κ of the relative cost excess in J_Msn
    kappa_plan: 100.0          # weight of the mission cost's relative excess over the cheapest candidate's in the swarm-size J
    tau: 0.5                   # mismatch J(∅) of the novelty symbol (1 = a word sharing no letter)
    delta_tie: 0.05            # tie tolerance [nats]: candidates within δ of the least Δ are ranked by cost
    q_top: 2                   # swarm sizes tried: the most probable under P(Q_used | N bucket)
    q_min_prob: 0.05           # ... with at least this probability (the most probable always)
    n_phrases: 8               # most probable mission phrases of the context turned into allocations
    n_covers: 8                # allocations built greedily from the most probable mission words
    rotations: true            # also rotate every phrase/cover allocation by whole sectors
    n_sweeps: 8                # angular sweep partitions (equal target counts) with different start angles
    w_dist: 1.0                # ω_d: weight of the tour length J_dist [per m]
    w_bal: null                # ω_b: weight of the workload term J_bal = W²/l_ref (null: expert.planner.mu_bal)
    w_safe: null               # ω_s: weight of J_safe = tour length inside inflated obstacles (null: expert.planner.mu_obs)
    w_launch: null             # cost of each UAV flown in the tie-break cost [m] (null: expert.planner.mu_launch)
    l_ref: null                # reference length of J_bal [m] (null: expert.planner.l_ref)
  route:
    beta: 3.0                  # likelihood precision β_Rte
    kappa: 20.0                # weight κ of the relative cost excess in J_Rte (calibrated on training missions)
    tau: 1.0                   # mismatch J(∅) of the novelty symbol (1 = the largest edit distance)
    delta_tie: 0.05            # tie tolerance [nats]: candidates within δ of the least Δ are ranked by cost
    n_words: 20                # most probable route words of the mission word turned into orders
    generic: true              # also score the nearest-neighbour and angular-sweep (cw, ccw) orders
    polish: true               # 2-opt polish of the chosen order, one more candidate flown only if the rule prefers it (an ablation)
    w_len: 1.0                 # ω_L: weight of the route length [per m]
    w_obs: null                # route length inside obstacles inflated by d_min_obs counts (1 + w_obs) times (null: expert.planner.mu_obs)
    w_turn: 20.0               # ω_T: weight of J_turn = Σ|heading change| at targets [m per rad]
    w_cross: 100.0             # ω_C: weight of J_cross = crossings (self and with other UAVs) [m each]
    cost_reference: instance   # ĉ: the expert's typical cost scaled so the cheapest candidate is typical (instance), or unscaled (expert)
  motion:
    enabled: true              # motion level on (off: track the nominal leg at cruise speed, no avoidance)
    beta: 6.0                  # likelihood precision β_Mot (calibrated on training missions, closed loop)
    kappa: 40.0                # weight κ of the relative cost excess in J_Mot
    tau: 1.5                   # mismatch J(∅) of the novelty symbol
    delta_tie: 0.05            # tie tolerance [nats]: candidates within δ of the least Δ are ranked by cost
    top_k: 8                   # motion letters scored per tick: the most probable under the prior
    period_s: 1.0              # a motion decision every this many seconds
    horizon_s: 3.0             # one-step-ahead prediction horizon of a candidate letter [s]
    w_track: 1.0               # ω_x: weight of ‖x̂ − x_ref‖² [per m²]
    track_typical_m: 15.0      # ĉ: the tracking error regarded as typical of every letter [m]
    w_obs: 400.0               # ω_o: weight of J_obs (squared clearance intrusion, per m²)
    w_uav: 400.0               # ω_u: weight of J_uav (squared separation intrusion, per m²)
    k_sigma: 2.0               # predicted distances are reduced by k_σ predicted position std (Eq. predicted_collision)
    buffer: 10.0               # extra margin beyond d_min / d_min_obs that counts as intrusion [m]
    g_max: 2.0                 # largest repulsion gain: letters' gains follow the rank of their mean ρ, 0 … g_max
    v_min: 2.0                 # slowest commanded speed of a letter [m/s]
    command_speed: cruise      # a letter commands the expert's field at cruise (cruise) or at its observed mean speed (letter: the taper counted twice)
    shield: true               # safety shield on every command: approach speed to each obstacle / UAV limited to what stops in the gap
    shield_brake: 2.0          # shield: braking deceleration assumed [m/s²] (below a_max: slack for lag, noise, limits)
    shield_margin: 2.0         # shield: margin beyond d_min / d_min_obs [m]
    shield_k_sigma: 3.0        # shield: the gap is also reduced by k position std of each estimate
  filter:
    kind: ekf                  # state estimator of the motion level
    tau_v: 0.8                 # velocity lag τ of the motion model [s]
    q_acc: 0.5                 # white-acceleration process noise intensity q [m²/s³]
    meas_sigma: 2.0            # position measurement noise scale σ [m]
    vel_sigma: 0.5             # velocity measurement noise scale [m/s] (measure_velocity only)
    measure_velocity: false    # the sensor also measures velocity
    noise: gaussian            # measurement noise model (the simulator's sensors and the filters)
    nu: 3.0                    # Student-t degrees of freedom (heavy tails; > 2 for a finite variance)
    n_particles: 500           # particle filter: number of particles N_p
    resample_threshold: 0.5    # PF: resample when N_eff < threshold · N_p
    init_pos_sigma: 2.0        # initial position uncertainty [m]
    init_vel_sigma: 0.5        # initial velocity uncertainty [m/s]

simulation:              # closed-loop swarm simulator (pipeline.control.simulator)
  dt: 0.25                     # simulation and control step [s]
  process_noise: 0.3           # std of the white acceleration noise on the true velocity [m/s²]
  fallback: rf                 # control without a motion level: the expert's field (rf) or straight pursuit
  record: true                 # keep the per-tick log

qlearning:               # the paper's modified Q-learning baseline (stage `qlearning`, DESIGN §5.5)
  k_nearest: 5           # actions: the k nearest unvisited targets, or return
  heading_sectors: 8     # state: sectors of the last leg's heading
  work_bins: 5           # state: buckets of targets served / expected share N / Q (last bucket open)
  episodes: 2000         # epsilon-greedy training episodes (one training mission each)
  alpha: 0.01            # learning rate
  gamma: 0.98            # discount
  epsilon: 0.3           # initial exploration rate (decays linearly to epsilon_min)
  epsilon_min: 0.02      # final exploration rate
  warm_start: 20.0       # weight of the expert's empirical policy pi_E(a|s) in the initial Q (with its returns)
  agreement_bonus: 5.0   # reward bonus x pi_E(a|s) during training
  threat_bins: [10.0, 20.0, 35.0, 50.0]   # motion: threat-distance bin edges [m]
  heading_bins: [15.0, 45.0, 90.0]        # motion: heading-error bin edges [deg]
  seed: 0                # seed of the episodes

evaluate_sim:            # every planner on the unseen test missions (stage `evaluate_sim`)
  n_missions: null       # test missions evaluated at mission/route level (null = all)
  closed_loop: 50        # missions flown in closed loop by every planner (spread over N): the comparisons' sample
  closed_loop_proposed: 200  # missions the proposed planner flies in closed loop with every filter (the safety sample)
  new_target_share: 0.3  # share of missions in which a target appears mid-mission
  new_target_time_frac: 0.35  # ... at this fraction of the expert's nominal completion time
  planners: [proposed, ga_rf, qlearning, insertion, pyvrp, ortools]   # planners compared (edit the metrics list of evaluate_sim in dvc.yaml to match)
  filters: [ekf, pf]     # the proposed planner is flown once per filter
  pyvrp_iterations: 1000 # PyVRP budget: iterations per solve (deterministic stop; ~0.2 s at N = 30 here)
  ortools_solutions: 50  # OR-Tools budget: solutions per solve (deterministic stop)
  log_missions: 4        # closed-loop missions whose per-tick logs are kept (for the figures)
  seed: 11               # root seed of the new targets and of the simulations (per mission)
  n_jobs: 2              # worker processes (-1 = all cores)
  backend: joblib        # joblib | dask
  dask_scheduler: null   # address of a running dask scheduler (null = a LocalCluster)
  chunk_size: 25         # missions per parallel task

ablations:               # what decides the plan: the planner under named variants and a learning curve (stage `ablations`)
  n_missions: null       # test missions planned per variant (null = all)
  fractions: [0.01, 0.05, 0.2]   # learning curve: world models from these shares of the training demonstrations (1.0 = the default model)
  seed: 5                # seed of the nested subsets of training missions
  tol: 0.05              # argmin Δ tolerance of the decision shares [nats]
  n_jobs: 2              # worker processes (-1 = all cores)
  chunk_size: 50         # missions per parallel task

belief_correction:       # HMM belief correction of the real-flight motion letters (stage `belief_correction`)
  alpha: 0.5             # Dirichlet pseudo-count added to every letter bigram count
  protocol: loeo         # loeo (every other experiment) | chronological (only earlier ones) - never the scored one
  online_update: false   # true: add each observed transition to the counts while scoring (the ablation)
  cov_shrink: 5.0        # pseudo-windows of the pooled covariance in each letter's emission covariance
  cov_reg: 0.001         # added to the diagonal of every emission covariance (standardised units)

success_rate:            # the planner on the real experiments, four success levels (stage `success_rate`)
  scale_rule: median_radius  # farthest target -> the training missions' median (or max_radius: largest) target radius
  rotation_deg: 30.0     # unseen layout: targets rotated about the depot [deg]
  radial_scale: 0.8      # unseen layout: every target's distance to the depot times this
  filter: ekf            # motion filter of the closed-loop completion runs (ekf | pf)
  seed: 0                # seed of the closed-loop completion runs (plus each experiment's own number)
  cache_dir: .cache/success_rate  # per-experiment cache of the plan and closed-loop flights (null = off; see docs/design.md)
