"""Statistics of a sweep table: row selection, rank correlations with significance, bootstrap intervals, Pareto
fronts and the density split. No text, no verdicts (mgcore.study.verdicts), no charts (mgcore.study.charts)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def g3(v) -> str:
    """A number with 3 significant digits, '—' for NaN/None."""
    if v is None or (isinstance(v, (float, np.floating)) and not math.isfinite(v)):
        return "—"
    return f"{v:.3g}"


def in_grid(t: dict, grid: str | None = "report") -> np.ndarray:
    """[G] bool: rows of one grid ("report", "fine", "control"; None: all). Tables without a grid column are all
    the report's."""
    if grid is None or "grid" not in t:
        return np.ones(t["mode"].shape[0], bool)
    return t["grid"] == grid


def select(t: dict, mode: str, grid: str | None = "report", **fixed) -> np.ndarray:
    """Row indices of `mode` in `grid` whose thresholds equal `fixed` (e.g. lin=10), sorted by the free thresholds."""
    m = (t["mode"] == mode) & in_grid(t, grid)
    for k, v in fixed.items():
        m &= np.isclose(t[k], v, rtol=1e-9, atol=1e-12)
    idx = np.flatnonzero(m)
    keys = [t[k][idx] for k in ("ang", "lin", "pc")]  # lexsort: last key is primary
    return idx[np.lexsort(keys)] if idx.size else idx


def axis_values(t: dict, mode: str, name: str, grid: str | None = "report") -> np.ndarray:
    v = t[name][(t["mode"] == mode) & in_grid(t, grid)]
    v = v[np.isfinite(v)]
    return np.unique(v)


MIN_NODES = 3  # below, a graph's density is fixed by the formula (2 nodes: 1 or 2), not measured


def live(t: dict) -> np.ndarray:
    """[G] bool: graphs of at least MIN_NODES nodes, whose density measures something."""
    return t["nodes"] >= MIN_NODES


def walked(t: dict) -> np.ndarray:
    """[G] bool: graphs whose walks took at least one transition (the average aligned distance exists)."""
    return np.isfinite(t["walk_mean_D"])


def usable(t: dict) -> np.ndarray:
    """[G] bool: the graphs a best case is taken over, as the report did: every graph whose walks took a
    transition, whatever its size (no coverage cut: the fair comparison uses fronts against coverage instead)."""
    return walked(t)


def spearman(x, y) -> float:
    """Spearman's ρ over the finite pairs (NaN with fewer than 3, or a constant side)."""
    return spearman_test(x, y)[0]


def spearman_test(x, y) -> tuple[float, float, int]:
    """(ρ, two-sided p, n) of Spearman's rank correlation over the finite pairs (scipy.stats.spearmanr; exact
    permutation p for n ≤ 9 without ties is not needed: the t approximation is scipy's). ρ and p are NaN with fewer
    than 3 pairs or a constant side."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    n = int(np.count_nonzero(ok))
    if n < 3:
        return math.nan, math.nan, n
    xs, ys = x[ok], y[ok]
    if np.ptp(xs) == 0 or np.ptp(ys) == 0:
        return math.nan, math.nan, n
    from scipy.stats import spearmanr

    r = spearmanr(xs, ys)
    return float(r.statistic), float(r.pvalue), n


def reduction_pct(new: float, old: float) -> float:
    """Percent by which `new` is below `old` (negative: above)."""
    if not (math.isfinite(new) and math.isfinite(old)) or old == 0:
        return math.nan
    return 100.0 * (1.0 - new / old)


def best_row(t: dict, idx: np.ndarray, col: str = "walk_mean_D", largest: bool = False) -> tuple[int, float]:
    """(row, value) of the lowest (highest) finite `col` among rows idx, or (−1, NaN)."""
    if idx.size == 0:
        return -1, math.nan
    v = t[col][idx]
    ok = np.isfinite(v)
    if not ok.any():
        return -1, math.nan
    j = np.flatnonzero(ok)[np.argmax(v[ok]) if largest else np.argmin(v[ok])]
    return int(idx[j]), float(v[j])




def report_slice(t: dict) -> tuple[float, float]:
    """The (lin, ang) of the report's Figures 9–10: the smallest values of the hybrid grid (10, 1.5 by default)."""
    lin, ang = axis_values(t, "hybrid", "lin"), axis_values(t, "hybrid", "ang")
    if lin.size == 0 or ang.size == 0:
        return math.nan, math.nan
    return float(lin[0]), float(ang[0])


def hybrid_slices(t: dict) -> list[tuple[float, float]]:
    """(lin, ang) slices drawn against the point-cloud curve: the report's (smallest), the middle and the largest."""
    lin, ang = axis_values(t, "hybrid", "lin"), axis_values(t, "hybrid", "ang")
    if lin.size == 0 or ang.size == 0:
        return []
    out = []
    for i in (0, (lin.size - 1) // 2, lin.size - 1):
        pair = (float(lin[min(i, lin.size - 1)]), float(ang[min(i * ang.size // lin.size, ang.size - 1)]))
        if pair not in out:
            out.append(pair)
    return out


def matched_pc(t: dict, rows: np.ndarray) -> np.ndarray:
    """[len(rows)] row of the point-cloud graph with the same pc as each (hybrid) row, −1 if none."""
    pc_rows = select(t, "pointcloud")
    out = np.full(rows.shape[0], -1, np.int64)
    if pc_rows.size == 0 or rows.size == 0:
        return out
    pcs = t["pc"][pc_rows]
    for i, r in enumerate(rows):  # ≤ 1,000 rows, a vectorised lookup each
        hit = np.flatnonzero(np.isclose(pcs, t["pc"][r], rtol=1e-9, atol=1e-12))
        if hit.size:
            out[i] = pc_rows[hit[0]]
    return out


def matched_momentum(t: dict, rows: np.ndarray) -> np.ndarray:
    mom = select(t, "momentum")
    out = np.full(rows.shape[0], -1, np.int64)
    if mom.size == 0:
        return out
    for i, r in enumerate(rows):
        hit = np.flatnonzero(np.isclose(t["lin"][mom], t["lin"][r]) & np.isclose(t["ang"][mom], t["ang"][r]))
        if hit.size:
            out[i] = mom[hit[0]]
    return out




def median_slice_rho(t: dict, axis: str, others: tuple[str, str], col: str) -> tuple[float, int]:
    """Median over the slices (fixed `others`) of ρ(axis, col) on non-empty hybrid graphs; (median, slices)."""
    hyb = np.flatnonzero((t["mode"] == "hybrid") & in_grid(t) & live(t))
    if hyb.size == 0:
        return math.nan, 0
    keys = np.stack([t[o][hyb] for o in others], axis=1)
    _, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = np.asarray(inv).reshape(-1)
    rhos = []
    for s in range(int(inv.max()) + 1):  # one slice at a time (≤ 100)
        rows = hyb[inv == s]
        r = spearman(t[axis][rows], t[col][rows])
        if math.isfinite(r):
            rhos.append(r)
    return (float(np.median(rhos)) if rhos else math.nan), len(rhos)


def matched_ratios(t: dict, rows: np.ndarray, match: np.ndarray, ok: np.ndarray, col: str) -> np.ndarray:
    both = (match >= 0) & ok[rows] & ok[np.maximum(match, 0)]
    return t[col][rows[both]] / t[col][match[both]]




@dataclass
class CurveSplit:
    """Change of log density_report from the first to the last graph of one curve, split into its parts."""

    label: str
    first: int
    last: int
    dlog_density: float
    dlog_edges_per_node: float
    dlog_size: float  # −Δ log(|V| − 1)
    rho_density: float
    rho_before: float  # the same before pruning
    rho_edges_per_node: float
    rho_coverage: float
    pruned_frac: tuple[float, float]  # share of nodes removed by pruning at first and last

    @property
    def size_share(self) -> float:
        """|size part| / (|size part| + |connectivity part|): above 0.5 the |V| term dominates."""
        tot = abs(self.dlog_size) + abs(self.dlog_edges_per_node)
        return abs(self.dlog_size) / tot if tot > 0 else math.nan


def split_curve(t: dict, rows: np.ndarray, x: str, label: str) -> CurveSplit | None:
    rows = rows[t["nodes"][rows] >= 3]
    if rows.size < 2:
        return None
    a, b = int(rows[0]), int(rows[-1])
    v, e = t["nodes"].astype(float), t["edges"].astype(float)
    dl_d = math.log(t["density_report"][b] / t["density_report"][a])
    dl_epn = math.log((e[b] / v[b]) / (e[a] / v[a]))
    dl_size = -math.log((v[b] - 1) / (v[a] - 1))
    bn = t["before_nodes"].astype(float)
    pruned = (float(1 - v[a] / bn[a]) if bn[a] else math.nan, float(1 - v[b] / bn[b]) if bn[b] else math.nan)
    xs = t[x][rows]
    return CurveSplit(label, a, b, dl_d, dl_epn, dl_size, spearman(xs, t["density_report"][rows]),
                      spearman(xs, t["before_density_report"][rows]), spearman(xs, t["edges_per_node"][rows]),
                      spearman(xs, t["coverage"][rows]), pruned)


def density_analysis(t: dict) -> dict:
    """Curves (point cloud, hybrid slices) split into connectivity and size parts, plus the causes' verdicts."""
    curves = []
    pc = select(t, "pointcloud")
    if pc.size:
        s = split_curve(t, pc, "pc", "point cloud")
        if s:
            curves.append(s)
    for lin, ang in hybrid_slices(t):
        s = split_curve(t, select(t, "hybrid", lin=lin, ang=ang), "pc",
                        f"hybrid along pc, lin {g3(lin)}, ang {g3(ang)}")
        if s:
            curves.append(s)
    pcs, lins, angs = (axis_values(t, "hybrid", a) for a in ("pc", "lin", "ang"))
    if pcs.size and lins.size and angs.size:  # the report's Figure 8 walks along lin and ang at the smallest pc
        mid_pc, mid_lin, mid_ang = (float(v[(v.size - 1) // 2]) for v in (pcs, lins, angs))
        for x, fixed in (("lin", {"pc": mid_pc, "ang": mid_ang}), ("ang", {"pc": mid_pc, "lin": mid_lin})):
            label = f"hybrid along {x}, " + ", ".join(f"{k} {g3(v)}" for k, v in fixed.items())
            s = split_curve(t, select(t, "hybrid", **fixed), x, label)
            if s:
                curves.append(s)
    falling = [c for c in curves if c.dlog_density < 0]
    out = {"curves": curves, "falling": len(falling), "total": len(curves)}
    if falling:
        out["size_dominates"] = sum(c.size_share > 0.5 for c in falling)
        out["edges_per_node_rises"] = sum(c.dlog_edges_per_node > 0 for c in falling)
        out["before_pruning_falls"] = sum(c.rho_before < 0 for c in falling)
    return out




# ----------------------------------------------------------------------------------------------------------------
# Bootstrap over walk seeds and source clips

BOOTSTRAP_RESAMPLES = 1000
BOOTSTRAP_SEED = 20140403  # the report's date: fixed, so every run draws the same resamples


@dataclass
class Resamples:
    """Bootstrap weights: `seed_w [B, S]` and `clip_w [B, C]`, the multiplicity of each walk seed and each source
    clip in each of the B resamples (multinomial counts). Resampling clips reweights what each walk took from each
    clip (its transitions, its frames): a cluster bootstrap over the source data that needs no graph rebuilt."""

    seed_w: np.ndarray
    clip_w: np.ndarray

    @property
    def n(self) -> int:
        return int(self.seed_w.shape[0])


def resamples(n_seeds: int, n_clips: int, n: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> Resamples:
    rng = np.random.default_rng(seed)
    ws = rng.multinomial(n_seeds, np.full(n_seeds, 1.0 / n_seeds), size=n).astype(np.float64)
    wc = rng.multinomial(n_clips, np.full(n_clips, 1.0 / n_clips), size=n).astype(np.float64)
    return Resamples(ws, wc)


def bootstrap_ratio(num: np.ndarray, den: np.ndarray, rs: Resamples) -> np.ndarray:
    """`[G, B]` Σ num / Σ den under each resample, for per-graph parts `num, den [G, S, C]` (NaN where Σ den = 0):
    e.g. the walks' average aligned distance (d_sum / n_trans) or foot skate (skate_sum / frames). Each resample's
    weight of (seed, clip) is the product of their multiplicities, so both sums are one matrix product."""
    g, n_s, n_c = num.shape
    w = (rs.seed_w[:, :, None] * rs.clip_w[:, None, :]).reshape(rs.n, n_s * n_c).astype(np.float32)  # [B, S·C]
    n_ = num.reshape(g, -1).astype(np.float32) @ w.T  # float32: 7 digits are plenty for a 95 % interval
    d_ = den.reshape(g, -1).astype(np.float32) @ w.T
    out = np.full((g, rs.n), np.nan)
    np.divide(n_, d_, out=out, where=d_ > 0)
    return out


def percentile_ci(samples: np.ndarray, level: float = 0.95, axis: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) percentile interval over `axis`, NaN-aware; NaN where fewer than half the resamples are finite."""
    a = (1.0 - level) / 2.0
    samples = np.asarray(samples, float)
    with np.errstate(invalid="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            lo = np.nanquantile(samples, a, axis=axis)
            hi = np.nanquantile(samples, 1.0 - a, axis=axis)
    enough = np.count_nonzero(np.isfinite(samples), axis=axis) >= samples.shape[axis] / 2
    return np.where(enough, lo, np.nan), np.where(enough, hi, np.nan)


# ----------------------------------------------------------------------------------------------------------------
# Pareto fronts (METHOD.md §10)


def pareto_front(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Indices of the points not dominated in (x high, y low) — no other point has x ≥ and y ≤ with one strict —
    sorted by x ascending. Non-finite points are left out."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    idx = np.flatnonzero(np.isfinite(x) & np.isfinite(y))
    if idx.size == 0:
        return idx
    order = idx[np.lexsort((y[idx], -x[idx]))]  # x descending, ties: lowest y first
    ys = y[order]
    best_before = np.concatenate([[np.inf], np.minimum.accumulate(ys)[:-1]])
    keep = order[ys < best_before]
    return keep[np.argsort(x[keep], kind="stable")]


def front_at(x: np.ndarray, y: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """`[L, ...]` the front's value at each level: min of y over the points with x ≥ level (NaN where none).
    `y` is `[G]` or `[G, B]` (a value per bootstrap resample: the front is re-selected in each)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    levels = np.asarray(levels, float)
    ok = np.isfinite(x)
    x, y = x[ok], y[ok]
    out_shape = (levels.shape[0],) + y.shape[1:]
    if x.size == 0:
        return np.full(out_shape, np.nan)
    order = np.argsort(-x, kind="stable")
    ys = np.where(np.isfinite(y[order]), y[order], np.inf)
    cum = np.minimum.accumulate(ys, axis=0)
    count = np.searchsorted(-x[order], -levels, side="right")  # points with x ≥ level
    out = np.full(out_shape, np.nan)
    has = count > 0
    out[has] = cum[count[has] - 1]
    out[np.isinf(out)] = np.nan
    return out


# ----------------------------------------------------------------------------------------------------------------
# Bootstrap replicates of a sweep, and fronts compared at equal coverage


@dataclass
class HeldOut:
    """One metric split by walk seeds: `select` from the even-indexed seeds picks a front's graph, `value` from the
    odd-indexed seeds is what it is worth (so a mode with more graphs gains nothing from picking its luckiest
    walks); `[G]` each, and `[G, B]` replicates (`select_b`, `value_b`; seeds resampled within each half, clips
    jointly)."""

    select: np.ndarray
    value: np.ndarray
    select_b: np.ndarray
    value_b: np.ndarray


@dataclass
class Boot:
    """Bootstrap replicates per graph (`[G, B]` float32, NaN where undefined): the walks' average aligned distance
    (`walk_mean_D`, m²), foot skate (`foot_skate_m_s`, or None when not measured), transitions per second, and the
    held-out split of each metric for the fronts (`held`: metric → HeldOut; empty with a single seed)."""

    walk_mean_D: np.ndarray
    foot_skate_m_s: np.ndarray | None
    transitions_per_s: np.ndarray
    n: int
    seed: int
    held: dict = field(default_factory=dict)

    def get(self, metric: str) -> np.ndarray | None:
        return getattr(self, metric, None)


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """Σ over seeds and clips of num / den `[G]` (NaN where Σ den = 0)."""
    n, d = num.sum(axis=(1, 2)), den.sum(axis=(1, 2))
    return np.divide(n, d, out=np.full(n.shape, np.nan), where=d > 0)


def bootstrap(result, n: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED) -> Boot | None:
    """Replicates of every graph of a mgcore.study.sweep.SweepResult from its per-seed, per-clip parts; None without
    parts."""
    p = result.parts
    if not p or "d_sum" not in p:
        return None
    g, n_seeds, n_clips = p["d_sum"].shape
    rs = resamples(n_seeds, n_clips, n, seed)
    empty = result.table["nodes"] == 0
    pairs = {"walk_mean_D": ("d_sum", "n_trans")}
    if "skate_sum" in p:
        pairs["foot_skate_m_s"] = ("skate_sum", "frames")
    reps = {}
    for metric, (num, den) in pairs.items():
        r = bootstrap_ratio(p[num], p[den], rs).astype(np.float32)
        r[empty] = np.nan
        reps[metric] = r
    seconds = float(result.info.get("walk", {}).get("seconds", 1.0))
    per_seed = p["n_trans"].sum(axis=2)  # [G, S]
    tps = ((per_seed @ rs.seed_w.T) / n_seeds / seconds).astype(np.float32)
    held = {}
    if n_seeds >= 2:
        halves = (np.arange(0, n_seeds, 2), np.arange(1, n_seeds, 2))
        rng = np.random.default_rng(seed + 1)
        for metric, (num, den) in pairs.items():
            out = []
            for h in halves:
                w = rng.multinomial(h.size, np.full(h.size, 1.0 / h.size), size=n).astype(np.float64)
                sub = Resamples(w, rs.clip_w)
                point = _ratio(p[num][:, h], p[den][:, h])
                rep = bootstrap_ratio(p[num][:, h], p[den][:, h], sub).astype(np.float32)
                point[empty] = np.nan
                rep[empty] = np.nan
                out.append((point, rep))
            held[metric] = HeldOut(out[0][0], out[1][0], out[0][1], out[1][1])
    return Boot(reps["walk_mean_D"], reps.get("foot_skate_m_s"), tps, n, seed, held)


def front_pick(x: np.ndarray, select: np.ndarray, value: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """`[L, ...]` the front read out on held-out values: at each level, among the points with x ≥ level, the one of
    lowest `select` is picked and its `value` returned (NaN where none). `select`, `value` `[G]` or `[G, B]`.
    One pass over the points in decreasing x, keeping the running best per resample."""
    x = np.asarray(x, float)
    levels = np.asarray(levels, float)
    select = np.asarray(select)
    value = np.asarray(value)
    tail = select.shape[1:]
    out = np.full((levels.shape[0],) + tail, np.nan)
    best_s = np.full(tail, np.inf)
    best_v = np.full(tail, np.nan)
    order = np.argsort(-x, kind="stable")
    order = order[np.isfinite(x[order])]
    xs = x[order]
    done = 0
    for i in np.argsort(-levels, kind="stable"):  # levels from the highest down: the candidate set only grows
        upto = int(np.searchsorted(-xs, -levels[i], side="right"))
        if upto > done:
            rows = order[done:upto]
            s = np.where(np.isfinite(select[rows]), select[rows], np.inf)
            j = np.argmin(s, axis=0)
            if s.ndim > 1:
                cs = np.take_along_axis(s, j[None], axis=0)[0]
                cv = np.take_along_axis(value[rows], j[None], axis=0)[0]
            else:
                cs, cv = s[j], value[rows][j]
            better = cs < best_s
            best_s = np.where(better, cs, best_s)
            best_v = np.where(better, cv, best_v)
            done = upto
        out[i] = np.where(np.isfinite(best_s), best_v, np.nan)
    return out


COVERAGE_LEVELS = tuple(round(0.05 * i, 2) for i in range(1, 20))  # 0.05 … 0.95
TPS_STEP = 0.05  # transitions per second between the levels of a front against transitions per second


@dataclass
class FrontComparison:
    """Front of mode `a` against front of mode `b` for `metric` at equal `x` (coverage or transitions_per_s): at each
    level where both fronts exist, their values, the change of a against b in percent (negative: a lower, better)
    and its 95 % bootstrap interval (fronts re-selected in every resample, on held-out walk seeds)."""

    a: str
    b: str
    metric: str
    x: str
    levels: np.ndarray
    value_a: np.ndarray
    value_b: np.ndarray
    change_pct: np.ndarray
    lo_pct: np.ndarray
    hi_pct: np.ndarray

    @property
    def lower(self) -> int:
        """Levels where a is significantly lower (the interval lies below 0)."""
        return int(np.count_nonzero(self.hi_pct < 0))

    @property
    def higher(self) -> int:
        return int(np.count_nonzero(self.lo_pct > 0))

    @property
    def n(self) -> int:
        return int(self.levels.shape[0])

    def verdict(self) -> str:
        """"lower", "higher", "mixed", "no significant difference" or "not measurable" (no common level)."""
        if self.n == 0:
            return "not measurable"
        lo, hi = self.lower, self.higher
        if lo and hi:
            return "mixed"
        if lo * 2 >= self.n:
            return "lower"
        if hi * 2 >= self.n:
            return "higher"
        if lo or hi:
            return "mixed" if lo and hi else ("lower in part" if lo else "higher in part")
        return "no significant difference"

    def median_change(self) -> float:
        c = self.change_pct[np.isfinite(self.change_pct)]
        return float(np.median(c)) if c.size else math.nan


def mode_rows(t: dict, mode: str, grids=("report", "fine", "control")) -> np.ndarray:
    """Rows of `mode` in any of `grids` (a front uses every graph of its metric)."""
    m = t["mode"] == mode
    if "grid" in t:
        m &= np.isin(t["grid"], grids)
    return np.flatnonzero(m)


def levels_for(t: dict, x: str, rows_a: np.ndarray, rows_b: np.ndarray) -> np.ndarray:
    """The levels of x at which both fronts exist (both have a graph at or beyond the level)."""
    if x == "coverage":
        cand = np.asarray(COVERAGE_LEVELS)
    else:
        top = np.nanmax(t[x][np.concatenate([rows_a, rows_b])]) if rows_a.size + rows_b.size else 0.0
        cand = np.round(np.arange(1, int(np.floor(top / TPS_STEP)) + 1) * TPS_STEP, 6) if np.isfinite(top) else []
        cand = np.asarray(cand, float)
    if cand.size == 0:
        return cand
    xa, xb = t[x][rows_a], t[x][rows_b]
    top_a = np.nanmax(xa) if np.isfinite(xa).any() else -np.inf
    top_b = np.nanmax(xb) if np.isfinite(xb).any() else -np.inf
    return cand[(cand <= top_a) & (cand <= top_b)]


def compare_fronts(t: dict, boot: Boot | None, a: str, b: str, metric: str = "walk_mean_D", x: str = "coverage",
                   level: float = 0.95) -> FrontComparison:
    """Front of mode a against mode b (see FrontComparison). With `boot`, each front's graph at a level is picked on
    half of the walk seeds and valued on the other half (HeldOut), in the point estimate and in every resample;
    without it, on the table's values. Graphs whose metric is undefined are left out."""
    ra, rb = mode_rows(t, a), mode_rows(t, b)
    ra = ra[np.isfinite(t[metric][ra])]
    rb = rb[np.isfinite(t[metric][rb])]
    lv = levels_for(t, x, ra, rb)
    held = boot.held.get(metric) if boot is not None else None
    lo = hi = np.full(lv.shape, np.nan)
    if held is None:
        va = front_at(t[x][ra], t[metric][ra], lv)
        vb = front_at(t[x][rb], t[metric][rb], lv)
    else:
        va = front_pick(t[x][ra], held.select[ra], held.value[ra], lv)
        vb = front_pick(t[x][rb], held.select[rb], held.value[rb], lv)
        if lv.size:
            ba = front_pick(t[x][ra], held.select_b[ra], held.value_b[ra], lv)
            bb = front_pick(t[x][rb], held.select_b[rb], held.value_b[rb], lv)
            with np.errstate(invalid="ignore", divide="ignore"):
                lo, hi = percentile_ci(100.0 * (ba / bb - 1.0), level, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        change = 100.0 * (va / vb - 1.0)
    ok = np.isfinite(va) & np.isfinite(vb)
    return FrontComparison(a, b, metric, x, lv[ok], va[ok], vb[ok], change[ok], lo[ok], hi[ok])


def front_table(t: dict, boot: Boot | None, modes, metrics=("walk_mean_D", "foot_skate_m_s"),
                xs=("coverage", "transitions_per_s"), level: float = 0.95) -> list[dict]:
    """The rows of fronts.csv: for each mode, metric and x, the Pareto-front graphs (x high, metric low) with their
    thresholds, x, the metric and its bootstrap interval."""
    out = []
    for mode in modes:
        rows = mode_rows(t, mode)
        for metric in metrics:
            if metric not in t or not np.isfinite(t[metric][rows]).any():
                continue
            reps = boot.get(metric) if boot is not None else None
            for x in xs:
                front = rows[pareto_front(t[x][rows], t[metric][rows])]
                if reps is not None and front.size:
                    lo, hi = percentile_ci(reps[front], level, axis=1)
                else:
                    lo = hi = np.full(front.shape, np.nan)
                for i, r in enumerate(front):
                    out.append({"mode": mode, "metric": metric, "x": x, "row": int(r), "grid": str(t["grid"][r])
                                if "grid" in t else "report", "pc": t["pc"][r], "lin": t["lin"][r], "ang": t["ang"][r],
                                "grf": t["grf"][r] if "grf" in t else math.nan,
                                "torque": t["torque"][r] if "torque" in t else math.nan,
                                "nodes": int(t["nodes"][r]), "x_value": float(t[x][r]), "value": float(t[metric][r]),
                                "lo": float(lo[i]), "hi": float(hi[i])})
    return out
