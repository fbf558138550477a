#!/usr/bin/env python3
"""Solve the MPC's exported QPs with several QP solvers and compare them.

Input: a folder (searched recursively) of QPs written by `washout run --export-qp DIR`, in
Clarabel's JSON form

    minimise 1/2 x'Px + q'x  subject to  Ax + s = b,  s in K,
    K = {0}^n_eq x R+^n_ineq   (zero-cone rows: Ax = b; nonnegative rows: Ax <= b),

with P stored as its upper triangle (CSC). Each QP is converted into each solver's own form,
solved `--repeat` times (fresh solver each time; the per-QP time is the median of the repeats),
and timed by the solver's own timer, never by the interpreter:

* clarabel-rs (qdldl / faer): our path, `washout bench --qp-dir DIR --json` (wall clock around
  `DefaultSolver::solve` in Rust, with the settings stored in the file, i.e. the MPC's);
* clarabel-py: Clarabel's Python wheel with the same stored settings (its `solve_time` includes
  the setup);
* OSQP (l <= Ax <= u), PIQP (Ax = b, h_l <= Gx <= h_u), ProxQP sparse (Ax = b, l <= Cx <= u),
  DAQP (dense, blower <= Ax <= bupper with equality sense flags), qpOASES via CasADi's conic
  interface (lba <= Ax <= uba, dense active set), each at tolerance 1e-6 where it has one.

Accuracy is measured against a reference solution: Clarabel (Python) with tolerances 1e-10 and
iterative refinement. Per solver: solve time (median, p99, max over the QPs), setup + solve
median, iterations, success rate (the solver's own status), largest constraint violation
max(|A_eq x - b_eq|, max(A_in x - b_in, 0)) and largest relative objective gap
|f(x) - f_ref| / max(1, |f_ref|), and the ratio of the median to the fastest median.
Writes `table.md`, `results.json` and `times.png` into `--out`.
"""
import argparse
import json
import math
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp

INF = 1e30  # "no bound" for solvers that want finite numbers


def load_qp(path):
    d = json.loads(Path(path).read_text())

    def csc(m):
        return sp.csc_matrix(
            (np.array(m["nzval"], float), np.array(m["rowval"]), np.array(m["colptr"])),
            shape=(m["m"], m["n"]),
        )

    P = csc(d["P"])  # upper triangle
    A = csc(d["A"])
    q = np.array(d["q"], float)
    b = np.array(d["b"], float)
    eq = np.zeros(A.shape[0], bool)
    row = 0
    for cone in d["cones"]:
        (kind, dim), = cone.items()
        if kind == "ZeroConeT":
            eq[row:row + dim] = True
        elif kind != "NonnegativeConeT":
            raise ValueError(f"{path}: cone {kind} is not a QP constraint")
        row += dim
    if row != A.shape[0]:
        raise ValueError(f"{path}: cones cover {row} rows, A has {A.shape[0]}")
    P_full = (P + sp.triu(P, 1).T).tocsc()
    return dict(name=str(path), P=P, P_full=P_full, A=A, q=q, b=b, eq=eq,
                settings=d.get("settings", {}))


def objective(qp, x):
    return 0.5 * float(x @ (qp["P_full"] @ x)) + float(qp["q"] @ x)


def violation(qp, x):
    r = qp["A"] @ x - qp["b"]
    v_eq = np.abs(r[qp["eq"]]).max(initial=0.0)
    v_in = np.maximum(r[~qp["eq"]], 0.0).max(initial=0.0)
    return float(max(v_eq, v_in))


# ---------------------------------------------------------------- solvers (one QP, one solve)
# Each returns dict(x, ok, iters, solve_s, total_s); total_s None where the solver does not
# separate setup from solve.

def clarabel_settings(clarabel, stored, tight):
    s = clarabel.DefaultSettings()
    for k, v in stored.items():
        if hasattr(s, k):
            try:
                setattr(s, k, v)
            except (TypeError, ValueError):
                pass
    if getattr(s, "time_limit", 0) >= 1e300:
        s.time_limit = math.inf
    s.verbose = False
    if tight:
        for k in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
            setattr(s, k, 1e-10)
        s.max_iter = 500
        s.time_limit = math.inf
        s.iterative_refinement_enable = True
        s.presolve_enable = True
    return s


def clarabel_cones(clarabel, qp):
    n_eq = int(qp["eq"].sum())
    # The export writes the zero cone first (checked by the cone walk in load_qp).
    assert qp["eq"][:n_eq].all() and not qp["eq"][n_eq:].any()
    return [clarabel.ZeroConeT(n_eq), clarabel.NonnegativeConeT(len(qp["b"]) - n_eq)]


def solve_clarabel(qp, tight=False):
    import clarabel
    st = clarabel_settings(clarabel, qp["settings"], tight)
    solver = clarabel.DefaultSolver(qp["P"], qp["q"], qp["A"], qp["b"], clarabel_cones(clarabel, qp), st)
    sol = solver.solve()
    # The reference accepts Clarabel's reduced-accuracy stop too (tolerances 5e-5 instead of 1e-10).
    ok = str(sol.status) == "Solved" or (tight and str(sol.status) == "AlmostSolved")
    return dict(x=np.array(sol.x), ok=ok, iters=int(sol.iterations),
                solve_s=float(sol.solve_time), total_s=float(sol.solve_time))


def solve_osqp(qp):
    import osqp
    l = np.where(qp["eq"], qp["b"], -np.inf)
    prob = osqp.OSQP()
    prob.setup(qp["P"], qp["q"], qp["A"], l, qp["b"], eps_abs=1e-6, eps_rel=1e-6,
               max_iter=4000, polishing=True, verbose=False)
    res = prob.solve()
    info = res.info
    ok = str(info.status).lower() == "solved"
    return dict(x=np.array(res.x), ok=ok, iters=int(info.iter), solve_s=float(info.solve_time),
                total_s=float(info.setup_time + info.solve_time))


def solve_piqp(qp):
    import piqp
    eq = qp["eq"]
    A, b = qp["A"][eq], qp["b"][eq]
    G, hu = qp["A"][~eq], qp["b"][~eq]
    s = piqp.SparseSolver()
    s.settings.eps_abs = 1e-6
    s.settings.eps_rel = 1e-6
    s.settings.compute_timings = True
    s.settings.verbose = False
    s.setup(qp["P_full"], qp["q"], A.tocsc(), b, G.tocsc(), np.full(len(hu), -np.inf), hu)
    status = s.solve()
    info = s.result.info
    return dict(x=np.array(s.result.x), ok=status == piqp.PIQP_SOLVED, iters=int(info.iter),
                solve_s=float(info.solve_time), total_s=float(info.setup_time + info.solve_time))


def solve_proxqp(qp):
    import proxsuite
    eq = qp["eq"]
    n = len(qp["q"])
    A, b = qp["A"][eq].tocsc(), qp["b"][eq]
    C, u = qp["A"][~eq].tocsc(), qp["b"][~eq]
    p = proxsuite.proxqp.sparse.QP(n, A.shape[0], C.shape[0])
    p.settings.eps_abs = 1e-6
    p.settings.eps_rel = 0.0
    p.settings.compute_timings = True
    p.settings.verbose = False
    p.init(qp["P_full"], qp["q"], A, b, C, np.full(len(u), -INF), u)
    p.solve()
    info = p.results.info
    ok = info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    # ProxQP reports microseconds.
    return dict(x=np.array(p.results.x), ok=ok, iters=int(info.iter),
                solve_s=float(info.solve_time) * 1e-6,
                total_s=float(info.setup_time + info.solve_time) * 1e-6)


def solve_daqp(qp):
    import daqp
    eq = qp["eq"]
    H = qp["P_full"].toarray()
    A = qp["A"].toarray()
    bl = np.where(eq, qp["b"], -INF)
    sense = np.where(eq, 5, 0).astype(np.int32)
    x, _f, flag, info = daqp.solve(H, qp["q"], A, qp["b"], bl, sense, eps_prox=-1)
    return dict(x=np.array(x), ok=flag == 1, iters=int(info["iterations"]),
                solve_s=float(info["solve_time"]),
                total_s=float(info["setup_time"] + info["solve_time"]))


_QPOASES = {}


def solve_qpoases(qp):
    import casadi as ca
    H = ca.DM(qp["P_full"])
    A = ca.DM(qp["A"].tocsc())
    key = (H.sparsity().hash(), A.sparsity().hash())
    if key not in _QPOASES:
        _QPOASES[key] = ca.conic("qp", "qpoases", {"h": H.sparsity(), "a": A.sparsity()},
                                 {"printLevel": "none", "error_on_fail": False})
    s = _QPOASES[key]
    lba = np.where(qp["eq"], qp["b"], -np.inf)
    r = s(h=H, g=qp["q"], a=A, lba=lba, uba=qp["b"], lbx=-np.inf, ubx=np.inf)
    st = s.stats()
    # CasADi's wall clock around the qpOASES call (its init: setup and solve from scratch).
    t = float(st.get("t_wall_solver", float("nan")))
    return dict(x=np.array(r["x"]).ravel(), ok=bool(st.get("success", False)),
                iters=int(st.get("iter_count", -1)), solve_s=t, total_s=t)


PY_SOLVERS = [
    ("clarabel-py", "clarabel", solve_clarabel),
    ("osqp", "osqp", solve_osqp),
    ("piqp", "piqp", solve_piqp),
    ("proxqp (sparse)", "proxsuite", solve_proxqp),
    ("daqp (dense)", "daqp", solve_daqp),
    ("qpoases (casadi)", "casadi", solve_qpoases),
]


def version(module):
    try:
        from importlib.metadata import version as v
        return v(module)
    except Exception:
        return "?"


def run_rust(washout, dirs, repeat, linear_solver):
    """Our Clarabel path: `washout bench --qp-dir D --json` for every folder of QPs."""
    out = {}
    for d in dirs:
        cmd = [washout, "bench", "--qp-dir", str(d), "--json", "--repeat", str(repeat),
               "--linear-solver", linear_solver]
        res = subprocess.run(cmd, capture_output=True, text=True, check=True)
        for rec in json.loads(res.stdout):
            out[str(Path(d) / rec["file"])] = dict(
                x=np.array(rec["x"]), ok=rec["status"] == "Solved", iters=rec["iterations"],
                solve_s=rec["solve_s"], total_s=rec["setup_s"] + rec["solve_s"])
    return out


def us(v):
    """Microseconds for the table: one decimal below 10."""
    return f"{v:.1f}" if v < 10 else f"{v:.0f}"


def pct(v, p):
    """Nearest-rank percentile (as the Rust side)."""
    s = sorted(v)
    i = min(max(math.ceil(p * len(s)), 1), len(s)) - 1
    return s[i]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--qp-dir", required=True, type=Path)
    ap.add_argument("--washout", default="target/release/washout")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--qpoases-max", type=int, default=1000,
                    help="solve at most this many QPs (evenly spread) with qpOASES, the slowest")
    ap.add_argument("--out", type=Path, default=Path("benches/qp_compare/results"))
    args = ap.parse_args()

    files = sorted(args.qp_dir.rglob("*.json"))
    if not files:
        sys.exit(f"no QP files under {args.qp_dir}")
    qps = [load_qp(f) for f in files]
    dirs = sorted({f.parent for f in files})
    print(f"{len(qps)} QPs from {len(dirs)} folders; n = {qps[0]['P'].shape[0]}, "
          f"m = {qps[0]['A'].shape[0]} (eq {int(qps[0]['eq'].sum())})", flush=True)

    # Reference (tight Clarabel).
    ref = {}
    for qp in qps:
        r = solve_clarabel(qp, tight=True)
        ref[qp["name"]] = dict(obj=objective(qp, r["x"]), ok=r["ok"], viol=violation(qp, r["x"]))
    n_ref_ok = sum(r["ok"] for r in ref.values())
    print(f"reference solved {n_ref_ok}/{len(qps)}; largest reference violation "
          f"{max(r['viol'] for r in ref.values()):.1e}", flush=True)

    results = {}  # solver -> dict(version, per=[...], note)

    for ls in ("qdldl", "faer"):
        name = f"clarabel-rs ({ls})"
        try:
            per = run_rust(args.washout, dirs, args.repeat, ls)
            results[name] = dict(version="0.11.1 (Rust, MPC settings)",
                                 per=[(qp, per[qp["name"]]) for qp in qps], note="")
        except (OSError, subprocess.CalledProcessError, KeyError) as e:
            results[name] = dict(version="-", per=[], note=f"failed: {e}")
        print(f"{name}: done", flush=True)

    for name, module, fn in PY_SOLVERS:
        try:
            __import__(module)
        except ImportError as e:
            results[name] = dict(version="-", per=[], note=f"not installed ({e})")
            continue
        subset = qps
        if module == "casadi" and len(qps) > args.qpoases_max:
            step = len(qps) / args.qpoases_max
            subset = [qps[int(i * step)] for i in range(args.qpoases_max)]
        per = []
        reps = 1 if module == "casadi" else args.repeat
        for qp in subset:
            runs = []
            for _ in range(reps):
                try:
                    runs.append(fn(qp))
                except Exception as e:  # a solver error on one QP counts as a failure
                    runs.append(dict(x=np.full(len(qp["q"]), np.nan), ok=False, iters=-1,
                                     solve_s=float("nan"), total_s=None, error=str(e)))
            last = runs[-1]
            last = dict(last)
            last["solve_s"] = float(np.median([r["solve_s"] for r in runs]))
            if last["total_s"] is not None:
                last["total_s"] = float(np.median([r["total_s"] for r in runs]))
            per.append((qp, last))
        note = "" if len(subset) == len(qps) else f"{len(subset)} of {len(qps)} QPs"
        if name == "clarabel-py":
            note = "stored MPC settings; time includes setup"
        results[name] = dict(version=version(module), per=per, note=note)
        print(f"{name}: done", flush=True)

    # Casadi's HPIPM needs the OCP's stage structure; the generic QP form is rejected.
    results["hpipm (casadi)"] = dict(
        version=version("casadi"), per=[],
        note="not run: CasADi's HPIPM interface asserts on this A (needs OCP stage structure)")

    rows, summary = [], {}
    medians = {}
    for name, r in results.items():
        per = r["per"]
        if not per:
            continue
        t = [p["solve_s"] * 1e6 for _, p in per if math.isfinite(p["solve_s"])]
        medians[name] = pct(t, 0.5) if t else float("nan")
    fastest = min(v for v in medians.values() if math.isfinite(v))
    tot_medians = {}
    for name, r in results.items():
        tot = [p["total_s"] * 1e6 for _, p in r["per"] if p.get("total_s") is not None
               and math.isfinite(p["total_s"])]
        if tot:
            tot_medians[name] = pct(tot, 0.5)
    fastest_tot = min(tot_medians.values())
    for name, r in results.items():
        per = r["per"]
        if not per:
            rows.append(f"| {name} | {r['version']} | - | - | - | - | - | - | - | - | - | - | {r['note']} |")
            summary[name] = dict(note=r["note"])
            continue
        t = [p["solve_s"] * 1e6 for _, p in per if math.isfinite(p["solve_s"])]
        tot = [p["total_s"] * 1e6 for _, p in per if p.get("total_s") is not None
               and math.isfinite(p["total_s"])]
        it = [p["iters"] for _, p in per]
        ok = [p["ok"] for _, p in per]
        # Accuracy over the QPs the solver reported solved (the success column counts the rest).
        solved = [(qp, p) for qp, p in per if p["ok"] and np.all(np.isfinite(p["x"]))]
        viol = [violation(qp, p["x"]) for qp, p in solved] or [math.nan]
        gap = [abs(objective(qp, p["x"]) - ref[qp["name"]]["obj"]) / max(1.0, abs(ref[qp["name"]]["obj"]))
               for qp, p in solved] or [math.nan]
        s = dict(version=r["version"], qps=len(per), p50_us=pct(t, 0.5), p99_us=pct(t, 0.99),
                 max_us=max(t), total_p50_us=pct(tot, 0.5) if tot else None,
                 iters_p50=pct(it, 0.5), iters_max=max(it), success=sum(ok) / len(ok),
                 max_violation=max(viol), max_gap=max(gap), ratio=medians[name] / fastest,
                 ratio_total=tot_medians[name] / fastest_tot if name in tot_medians else None,
                 note=r["note"], times_us=t, total_times_us=tot)
        summary[name] = s
        tot_p50 = "-" if s["total_p50_us"] is None else us(s["total_p50_us"])
        tot_ratio = "-" if s["ratio_total"] is None else f"{s['ratio_total']:.1f}"
        rows.append(
            f"| {name} | {r['version']} | {us(s['p50_us'])} | {us(s['p99_us'])} | {us(s['max_us'])} | "
            f"{tot_p50} | {s['iters_p50']} / {s['iters_max']} | {100 * s['success']:.1f} | "
            f"{s['max_violation']:.1e} | {s['max_gap']:.1e} | {s['ratio']:.1f} | {tot_ratio} | {r['note']} |")

    head = ("| solver | version | solve p50 µs | p99 µs | max µs | setup+solve p50 µs | iterations p50 / max "
            "| success % | max violation | max objective gap | solve p50 / fastest | setup+solve p50 / fastest | note |\n"
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|\n")
    n, m = qps[0]["P"].shape[0], qps[0]["A"].shape[0]
    ctx = (f"{len(qps)} QPs ({n} variables, {m} constraint rows, {int(qps[0]['eq'].sum())} equalities) "
           f"from {', '.join(d.name for d in dirs)}; {args.repeat} repeats per QP (median); "
           f"reference: Clarabel-py, tol 1e-10, solved (or almost solved) {n_ref_ok}/{len(qps)}, largest reference violation {max(r['viol'] for r in ref.values()):.1e}.\n\n")
    table = ctx + head + "\n".join(rows) + "\n"
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "table.md").write_text(table)
    (args.out / "results.json").write_text(json.dumps(
        dict(machine=platform.processor() or platform.machine(), python=sys.version.split()[0],
             qps=len(qps), solvers=summary), indent=1) + "\n")
    print(table)

    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, axes = plt.subplots(1, 2, figsize=(14, 5.5), sharey=True)
        for ax, key, title in ((axes[0], "times_us", "solve phase"),
                               (axes[1], "total_times_us", "setup + solve")):
            names = [k for k, v in summary.items() if v.get(key)]
            ax.boxplot([summary[k][key] for k in names], whis=(1, 99), showfliers=True,
                       flierprops=dict(markersize=2))
            ax.set_xticks(range(1, len(names) + 1), names, rotation=25, ha="right")
            ax.set_yscale("log")
            ax.set_title(title)
            ax.grid(True, which="both", axis="y", alpha=0.3)
        axes[0].set_ylabel("time per QP, µs (solver's own timer)")
        fig.suptitle(f"MPC washout QPs ({len(qps)} QPs, {n} vars, {m} rows): box p25-p75, "
                     "line median, whiskers p1-p99, dots beyond")
        fig.tight_layout()
        fig.savefig(args.out / "times.png", dpi=110)
        print(f"wrote {args.out / 'times.png'}")
    except Exception as e:
        print(f"no plot: {e}")


if __name__ == "__main__":
    main()
