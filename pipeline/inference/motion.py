"""Motion level: one primitive per control period, chosen by abnormality (DESIGN §5.4).

A motion letter (a GNG node of the expert's motion features) is a primitive: its prototype — the mean
features of the expert windows it labels, kept by the world model — gives a speed v_ℓ (floored at
``v_min``) and a repulsion gain g_ℓ. Because ρ is heavy-tailed (10⁻⁸ … 0.97) and its largest values are
hover windows (U_att → 0 at a target), the gain follows the *rank* of the letter's mean ρ:
g_ℓ = g_max · rank(ρ_ℓ) / (K − 1), from 0 (pure pursuit) to g_max (g = 1 is the expert's field).
The command is the field of DESIGN §5.1 with those values: u_ℓ = (s_ℓ / (k_att d_sat)) · push_att +
g_ℓ · K · push_rep (:func:`pipeline.control.field.field_at`), speed-limited, where the commanded speed s_ℓ is the
cruise speed (``command_speed: cruise``, the default) or the letter's observed speed v_ℓ (``letter``). The expert
always commanded its field at cruise: its slow letters are slow because of the field's taper near a target, the
acceleration limit after a hover and the repulsion, which the field and the truth reproduce by themselves;
commanding v_ℓ counts them twice (issue 24 §3: measured, the closed loop lost 10-15 % of the expert's speed that
way).

Each decision (Eqs. motion_action … motion_selection):

1. prior over letters (T_Rte→Mot and bigrams): p(ℓ) ∝ T_letter[ℓ_obs → ℓ] · (m_r(ℓ) + ε), ℓ_obs the letter of
   the current observation (nearest prototype), m_r the letter frequencies of the route word's motion
   words; candidates = the ``top_k`` letters by prior plus the two of largest gain (an unforeseen hazard
   can always be answered);
2. every letter's command is predicted ``horizon_s`` ahead with the filter's model (mean F x + B u, covariance
   F P Fᵀ + Q) at the mid-point and the end; predicted features φ̂ = [v, |ψ̇|, ρ, d_obs_min, d_uav_min];
3. cost (Eq. motion_cost) c = ω_x ‖x̂ − x_ref‖² + ω_o J_obs + ω_u J_uav with squared intrusions of the
   predicted clearance (minus k_σ predicted position std, Eq. predicted_collision) into d_min_obs + buffer
   and of the predicted separation into d_min + buffer; the expert's typical cost of a letter w is
   ĉ(w) = ω_x (v·period)² + the same intrusions computed from its prototype distances;
4. J(o, w, a) = d_F(φ̂_a, φ_w) + κ · max(0, c(a) − ĉ(w)) / ĉ(w) with d_F the RMS standardised feature
   distance, J(∅) = τ; Δ, surprise and selection as at the other levels.
"""
from __future__ import annotations

import functools

import numpy as np
import polars as pl
from numba import njit
from scipy import sparse

from pipeline.control.context import MotionContext
from pipeline.control.decision import LevelRecord, MotionChoice
from pipeline.control.field import R_DEPOT, R_DMIN, R_DMINOBS, R_DSAT, R_KATT, R_V, R_VMAX, field_at, field_params
from pipeline.control.filters import LagModel
from pipeline.inference.belief import _score_rows, _select, score
from pipeline.inference.config import MotionLevelConfig
from pipeline.inference.lexicon import Lexicon
from pipeline.symbols.motion import parse_motion_word

__all__ = ["MotionLevel", "MOTION_FEATURES"]

MOTION_FEATURES = ("v", "abs_psi_dot", "rho", "d_obs_min", "d_uav_min")


@njit(cache=True)
def _predict_letters(x, att, rep, speed, gain, par, F1, B1, F2, B2, t, h, static, dynamic, others, depot,
                     clip_obs, clip_uav):
    """Command of every letter at the estimate and its predicted state at h/2 and h (mean of the lag model
    with the command held): commands (K, 3), state at h (K, 6), the smallest predicted obstacle clearance
    and UAV separation over both points (clipped), and the current clearance and separation."""
    K = speed.shape[0]
    ks = par[R_KATT] * par[R_DSAT]
    Kc = par[R_V] / ks
    vmax = par[R_VMAX]
    U = np.empty((K, 3))
    X2 = np.empty((K, 6))
    clear = np.empty(K)
    sep = np.empty(K)
    fx1 = F1 @ x
    fx2 = F2 @ x
    pad_r = par[R_DEPOT]
    x1 = np.empty(6)
    for l in range(K):
        for c in range(3):
            U[l, c] = speed[l] / ks * att[c] + gain[l] * Kc * rep[c]
        s = np.sqrt(U[l, 0] ** 2 + U[l, 1] ** 2 + U[l, 2] ** 2)
        if s > vmax:
            for c in range(3):
                U[l, c] *= vmax / s
        for r in range(6):
            x1[r] = fx1[r] + B1[r, 0] * U[l, 0] + B1[r, 1] * U[l, 1] + B1[r, 2] * U[l, 2]
            X2[l, r] = fx2[r] + B2[r, 0] * U[l, 0] + B2[r, 1] * U[l, 1] + B2[r, 2] * U[l, 2]
        cl = clip_obs
        sp = clip_uav
        for k in range(2):
            px = x1[0] if k == 0 else X2[l, 0]
            py = x1[1] if k == 0 else X2[l, 1]
            pz = x1[2] if k == 0 else X2[l, 2]
            tt = t + (0.5 * h if k == 0 else h)
            hh = 0.5 * h if k == 0 else h
            for o in range(static.shape[0]):
                cl = min(cl, np.sqrt((px - static[o, 0]) ** 2 + (py - static[o, 1]) ** 2) - static[o, 2])
            for o in range(dynamic.shape[0]):
                cx = dynamic[o, 0] + dynamic[o, 3] * tt
                cy = dynamic[o, 1] + dynamic[o, 4] * tt
                cl = min(cl, np.sqrt((px - cx) ** 2 + (py - cy) ** 2) - dynamic[o, 2])
            if np.sqrt((px - depot[0]) ** 2 + (py - depot[1]) ** 2) >= pad_r:
                for j in range(others.shape[0]):
                    if np.sqrt((others[j, 0] - depot[0]) ** 2 + (others[j, 1] - depot[1]) ** 2) < pad_r:
                        continue
                    ox = others[j, 0] + others[j, 3] * hh
                    oy = others[j, 1] + others[j, 4] * hh
                    oz = others[j, 2] + others[j, 5] * hh
                    sp = min(sp, np.sqrt((px - ox) ** 2 + (py - oy) ** 2 + (pz - oz) ** 2))
        clear[l] = cl
        sep[l] = sp
    cn = clip_obs
    for o in range(static.shape[0]):
        cn = min(cn, np.sqrt((x[0] - static[o, 0]) ** 2 + (x[1] - static[o, 1]) ** 2) - static[o, 2])
    for o in range(dynamic.shape[0]):
        cn = min(cn, np.sqrt((x[0] - dynamic[o, 0] - dynamic[o, 3] * t) ** 2
                             + (x[1] - dynamic[o, 1] - dynamic[o, 4] * t) ** 2) - dynamic[o, 2])
    sn = clip_uav
    if np.sqrt((x[0] - depot[0]) ** 2 + (x[1] - depot[1]) ** 2) >= pad_r:
        for j in range(others.shape[0]):
            if np.sqrt((others[j, 0] - depot[0]) ** 2 + (others[j, 1] - depot[1]) ** 2) < pad_r:
                continue
            sn = min(sn, np.sqrt((x[0] - others[j, 0]) ** 2 + (x[1] - others[j, 1]) ** 2 + (x[2] - others[j, 2]) ** 2))
    return U, X2, clear, sep, cn, sn


@njit(cache=True)
def _decide(x, X2, clear, sep, clear_now, sep_now, psi_dot, ref, h, margin, d_min, d_min_obs, buffer, w_track,
            w_obs, w_uav, c_hat, gain, uatt, urep, proto, scale, invalid, b_ptr, b_idx, b_val, alpha, m_route, top_k,
            repulsive, tau, kappa, beta, free_energy, delta_tie):
    """Steps 1-4 of the motion decision in one pass (see the module docstring): costs and predicted features
    of every letter, the observed letter, the prior, the candidates, J, beliefs and the selection."""
    K = X2.shape[0]
    F = proto.shape[1]
    cost = np.empty(K)
    feats = np.empty((K, F))
    vnow = np.sqrt(x[3] ** 2 + x[4] ** 2 + x[5] ** 2)
    vh = np.sqrt(x[3] ** 2 + x[4] ** 2)
    hnow = np.arctan2(x[4], x[3])
    for l in range(K):
        io = max(0.0, d_min_obs + buffer + margin - clear[l])
        iu = max(0.0, d_min + buffer + margin - sep[l])
        tr = (X2[l, 0] - ref[0]) ** 2 + (X2[l, 1] - ref[1]) ** 2 + (X2[l, 2] - ref[2]) ** 2
        cost[l] = w_track * tr + w_obs * io * io + w_uav * iu * iu
        feats[l, 0] = np.sqrt(X2[l, 3] ** 2 + X2[l, 4] ** 2 + X2[l, 5] ** 2)
        if vh < 0.5:
            feats[l, 1] = 0.0
        else:
            d = np.arctan2(X2[l, 4], X2[l, 3]) - hnow
            feats[l, 1] = abs(np.arctan2(np.sin(d), np.cos(d))) / h
        feats[l, 2] = gain[l] * urep / max(uatt + gain[l] * urep, 1e-12)
        feats[l, 3] = clear[l]
        feats[l, 4] = sep[l]
    # the letter of the current observation
    obs = np.array([vnow, abs(psi_dot), urep / max(uatt + urep, 1e-12), clear_now, sep_now])
    observed, best = 0, np.inf
    for w in range(K):
        if invalid[w]:
            continue
        s = 0.0
        for f in range(F):
            z = (obs[f] - proto[w, f]) / scale[f]
            s += z * z
        if s < best:
            best, observed = s, w
    # prior: bigram row of the observed letter × (route-word letter shares + 1/K)
    row = np.zeros(K)
    tot = 0.0
    for k in range(b_ptr[observed], b_ptr[observed + 1]):
        row[b_idx[k]] = b_val[k]
        tot += b_val[k]
    lp = np.empty(K)
    z = 0.0
    eps = 1.0 / K
    for w in range(K):
        t = (row[w] + alpha) / (tot + alpha * K)
        lp[w] = t * eps if w == 0 else t * (m_route[w] + eps)
        z += lp[w]
    for w in range(K):
        lp[w] = np.log(lp[w] / z) if (w == 0 or not invalid[w]) else -np.inf
    # candidates: the top_k letters by prior, then the most repulsive ones
    order = np.argsort(-lp)
    cands = np.empty(top_k + repulsive.shape[0], np.int64)
    n = 0
    for j in range(K):
        if n >= top_k:
            break
        if not invalid[order[j]]:
            cands[n] = order[j]
            n += 1
    for r in repulsive:
        dup = False
        for j in range(n):
            if cands[j] == r:
                dup = True
        if not dup and not invalid[r]:
            cands[n] = r
            n += 1
    cands = cands[:n]
    J = _motion_J(feats, cands, proto, scale, cost, c_hat, invalid, tau, kappa)
    from_kernel = _score_rows(J, lp, beta)
    delta, surpr = from_kernel[0], from_kernel[1]
    sc = delta + surpr if free_energy else delta.copy()
    cc = np.empty(n)
    for j in range(n):
        cc[j] = cost[cands[j]]
    i = _select(sc, cc, delta_tie)
    return cands[i], observed, cands, J, cost, delta, surpr, sc, i


@njit(cache=True)
def _motion_J(feats, cands, proto, scale, cost, c_hat, invalid, tau, kappa):
    """J(o, w, a) = d_F(φ̂_a, φ_w) + κ max(0, c(a) − ĉ(w)) / ĉ(w) for the candidate letters (rows) against
    every letter (columns; ∅ = column 0 gets τ, letters without a prototype +inf)."""
    n, K, F = cands.shape[0], proto.shape[0], proto.shape[1]
    J = np.empty((n, K))
    for i in range(n):
        a = cands[i]
        for w in range(K):
            if invalid[w]:
                J[i, w] = np.inf
                continue
            s = 0.0
            for f in range(F):
                z = (feats[a, f] - proto[w, f]) / scale[f]
                s += z * z
            ex = cost[a] - c_hat[w]
            J[i, w] = np.sqrt(s / F) + (kappa * ex / c_hat[w] if ex > 0 else 0.0)
        J[i, 0] = tau
    return J


class MotionLevel:
    def __init__(self, lex: Lexicon, config: MotionLevelConfig, rule: str, model: LagModel, P0: np.ndarray,
                 field=None):
        self.lex, self.cfg, self.rule = lex, config, rule
        self.model, self.P0 = model, P0
        self.field = field   # the RF field's gains (an ExpertConfig): the primitives command the expert's field
        wm = lex.wm
        self.words = wm.dictionary("letter")["word"].to_list()
        self.K = len(self.words)
        stats = {f: lex.stat("letter", f) for f in MOTION_FEATURES} if self.K > 1 and \
            np.isfinite(lex.stat("letter", "v")[1:]).any() else None
        self.available = stats is not None
        if not self.available:
            return
        self.proto = np.column_stack([stats[f] for f in MOTION_FEATURES])      # (K, F), row 0 (∅) NaN
        ok = np.isfinite(self.proto).all(axis=1)
        ok[0] = False
        self.valid = ok
        counts = wm.counts("letter").astype(float)
        stds = np.column_stack([lex.stat("letter", f + "__std") for f in MOTION_FEATURES])
        w = counts[ok] / counts[ok].sum()
        mu = w @ self.proto[ok]
        var = w @ (np.nan_to_num(stds[ok]) ** 2 + (self.proto[ok] - mu) ** 2)
        self.scale = np.sqrt(np.maximum(var, 1e-12))
        self.z = np.where(ok[:, None], (self.proto - mu) / self.scale, np.nan)
        self.speed = np.maximum(config.v_min, np.nan_to_num(stats["v"]))
        self._cruise: tuple[float, np.ndarray] | None = None
        rho = np.where(ok, stats["rho"], -np.inf)
        rank = np.empty(self.K)
        rank[np.argsort(rho, kind="stable")] = np.arange(self.K)
        n_ok = int(ok.sum())
        self.gain = np.where(ok, config.g_max * (rank - (self.K - n_ok)) / max(1, n_ok - 1), 0.0)
        self._repulsive = np.argsort(-self.gain, kind="stable")[:2]
        self._bigram = wm.counts("letter", "letter")
        self._bigram_data = self._bigram.data.astype(np.float64)
        self._route_freq: dict[int, np.ndarray] = {}
        self._shares = None
        self._model_cache: dict[float, tuple] = {}
        self.clip_obs = float(np.nanmax(self.proto[ok, 3]))
        self.clip_uav = float(np.nanmax(self.proto[ok, 4]))
        self.proto0 = np.where(ok[:, None], self.proto, 0.0)
        self.invalid = ~ok                       # no prototype: ∅ (column 0) and letters never seen
        self._no_symbol = self.invalid.copy()    # ... of which all but ∅ are left out of the posterior
        self._no_symbol[0] = False
        self._chat: dict[tuple, np.ndarray] = {}

    # ----------------------------------------------------------------------------------------- prior
    def _letter_of_node(self, word: str) -> int:
        return self.lex.wm.symbol_id("letter", word)

    def _letter_shares(self) -> sparse.csr_array:
        """(K_motion, K_letter) share of each letter in each motion word (rows sum to 1; ∅ row empty)."""
        words = self.lex.wm.dictionary("motion")["word"].to_list()
        rows, cols, vals = [], [], []
        for i, w in enumerate(words[1:], start=1):
            letters = parse_motion_word(w)
            for a in letters:
                rows.append(i)
                cols.append(self._letter_of_node(str(a)))
                vals.append(1.0 / len(letters))
        m = sparse.coo_array((vals, (rows, cols)), shape=(len(words), self.K)).tocsr()
        m.sum_duplicates()
        return m

    def route_frequencies(self, route_id: int) -> np.ndarray:
        """m_r: expected share of each letter in the motion words of route word r (T_Rte→Mot row)."""
        hit = self._route_freq.get(route_id)
        if hit is None:
            m = np.zeros(self.K)
            if route_id:
                sup = self.lex.support("route", "motion", route_id)
                if self._shares is None:
                    self._shares = self._letter_shares()
                m = np.exp(sup.log_p[1:]) @ self._shares[sup.ids].toarray()
            hit = m
            if len(self._route_freq) > 50_000:
                self._route_freq.clear()
            self._route_freq[route_id] = hit
        return hit

    def log_prior(self, observed: int, route_id: int) -> np.ndarray:
        C = self._bigram
        lo, hi = C.indptr[observed], C.indptr[observed + 1]
        row = np.zeros(self.K)
        row[C.indices[lo:hi]] = C.data[lo:hi]
        a = self.lex.alpha
        t = (row + a) / (row.sum() + a * self.K)
        m = self.route_frequencies(route_id)
        eps = 1.0 / self.K
        p = t * (m + eps)
        p[0] = t[0] * eps
        return np.log(p / p.sum())

    # ----------------------------------------------------------------------------------------- decision
    def _matrices(self, model: LagModel, h: float):
        key = (id(model), h)
        hit = self._model_cache.get(key)
        if hit is None:
            F1, B1, Q1 = model.matrices(h / 2)
            F2, B2, Q2 = model.matrices(h)
            hit = (F1, B1, Q1, F2, B2, Q2)
            if len(self._model_cache) > 64:
                self._model_cache.clear()
            self._model_cache[key] = hit
        return hit

    def commanded_speeds(self, par: np.ndarray) -> np.ndarray:
        """Every letter's commanded speed s_ℓ (module docstring): the cruise speed of ``par``, or the letters'."""
        if self.cfg.command_speed == "letter":
            return self.speed
        if self._cruise is None or self._cruise[0] != par[R_V]:
            self._cruise = (float(par[R_V]), np.full(self.K, float(par[R_V])))
        return self._cruise[1]

    def command(self, letter: int, att: np.ndarray, rep: np.ndarray, par: np.ndarray) -> np.ndarray:
        K = par[R_V] / (par[R_KATT] * par[R_DSAT])
        u = self.commanded_speeds(par)[letter] / (par[R_KATT] * par[R_DSAT]) * att + self.gain[letter] * K * rep
        s = float(np.sqrt(u @ u))
        return u * (par[R_VMAX] / s) if s > par[R_VMAX] else u

    def step(self, ctx: MotionContext) -> MotionChoice:
        if not self.available:
            raise ValueError("the world model has no motion-letter statistics; rebuild it with `dvc repro worldmodel`")
        cfg, par = self.cfg, ctx.par
        x = np.asarray(ctx.x, dtype=np.float64)
        att, rep, uatt, urep, _, _ = field_at(x[:3], x[3:], np.asarray(ctx.goal, dtype=np.float64), float(ctx.t),
                                             ctx.static, ctx.dynamic, ctx.others[:, :3], ctx.others[:, 3:],
                                             ctx.depot, par)
        h = cfg.horizon_s
        F1, B1, Q1, F2, B2, Q2 = self._matrices(ctx.model, h)
        U, X2, clear, sep, clear_now, sep_now = _predict_letters(
            x, att, rep, self.commanded_speeds(par), self.gain, par, F1, B1, F2, B2, float(ctx.t), h, ctx.static,
            ctx.dynamic, ctx.others, ctx.depot, self.clip_obs, self.clip_uav)
        P2 = F2 @ ctx.P @ F2.T + Q2
        margin = cfg.k_sigma * float(np.sqrt(max((P2[0, 0] + P2[1, 1] + P2[2, 2]) / 3.0, 0.0)))
        c_hat = cfg.w_track * cfg.track_typical_m ** 2 + self._c_hat_intrusion(par[R_DMIN], par[R_DMINOBS])
        C = self._bigram
        a, observed, cands, J, cost, delta, surpr, sc, i = _decide(
            x, X2, clear, sep, clear_now, sep_now, float(ctx.psi_dot), np.asarray(ctx.ref, dtype=np.float64), h,
            margin, par[R_DMIN], par[R_DMINOBS], cfg.buffer, cfg.w_track, cfg.w_obs, cfg.w_uav, c_hat, self.gain,
            uatt, urep, self.proto0, self.scale, self.invalid, C.indptr, C.indices, self._bigram_data,
            self.lex.alpha, self.route_frequencies(int(ctx.route_id)), cfg.top_k, self._repulsive, cfg.tau,
            cfg.kappa, cfg.beta, self.rule == "free_energy", cfg.delta_tie)
        table = None
        if ctx.record:      # the posterior's masses only when the table is read (LevelRecord.candidates)
            route_id = int(ctx.route_id)
            belief = functools.cache(lambda: score(J, self._log_prior_masked(observed, route_id), cfg.beta))
            table = {"uav_id": np.full(len(cands), ctx.uav, dtype=np.int32),
                     "candidate": np.arange(len(cands), dtype=np.int32),
                     "word": lambda: [self.words[c] for c in cands], "speed": lambda: self.speed[cands],
                     "gain": lambda: self.gain[cands], "J": lambda: np.min(J[:, 1:], axis=1), "delta": delta,
                     "surprise": surpr, "score": sc, "cost": cost[cands], "q_map": lambda: belief().map_mass,
                     "q_novel": lambda: belief().novel_mass, "selected": np.arange(len(cands)) == i}
        return MotionChoice(a, self.words[a], U[a].copy(), float(self.speed[a]), float(self.gain[a]),
                            float(delta[i]), float(surpr[i]), float(sc[i]), float(cost[a]), observed, table,
                            float(delta.min()), float(delta.max()))

    def _log_prior_masked(self, observed: int, route_id: int) -> np.ndarray:
        return np.where(self._no_symbol, -np.inf, self.log_prior(observed, route_id))

    def _c_hat_intrusion(self, d_min: float, d_min_obs: float) -> np.ndarray:
        key = (d_min, d_min_obs)
        hit = self._chat.get(key)
        if hit is None:
            cfg = self.cfg
            hit = (cfg.w_obs * np.maximum(0.0, d_min_obs + cfg.buffer - self.proto0[:, 3]) ** 2
                   + cfg.w_uav * np.maximum(0.0, d_min + cfg.buffer - self.proto0[:, 4]) ** 2)
            self._chat[key] = hit
        return hit

    def initial_record(self, decision) -> LevelRecord:
        """The first motion decision of every flying UAV at the depot (plan time)."""
        inst = decision.instance
        if not self.available or not any(decision.routes):
            empty = pl.DataFrame(schema={"uav_id": pl.Int32, "candidate": pl.Int32, "word": pl.Utf8})
            return LevelRecord("motion", empty, float("nan"), float("nan"))
        par = field_params(inst, self.field)
        depot = np.asarray(inst.depot, dtype=np.float64)
        flying = [q for q, r in enumerate(decision.routes) if r]
        others = np.column_stack([np.repeat(depot[None, :], len(flying), 0), np.zeros((len(flying), 3))])
        tables, ds, ss = [], [], []
        for q in flying:
            goal = inst.nodes[decision.routes[q][0]]
            e = goal - depot
            n = float(np.linalg.norm(e))
            ref = depot + e * min(1.0, inst.cruise_speed * self.cfg.horizon_s / max(n, 1e-9))
            ctx = MotionContext(x=np.r_[depot, 0.0, 0.0, 0.0], P=self.P0, t=0.0, goal=goal, ref=ref, par=par,
                                static=np.ascontiguousarray(inst.static_obstacles),
                                dynamic=np.ascontiguousarray(inst.dynamic_obstacles), others=others, depot=depot,
                                model=self.model, route_id=int(decision.route_ids[q]), uav=q, record=True)
            c = self.step(ctx)
            tables.append(c.table)
            ds.append(c.delta)
            ss.append(c.surprise)
        return LevelRecord("motion", tables, float(np.mean(ds)), float(np.mean(ss)))
