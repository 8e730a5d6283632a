"""When is a second start needed? Features of the first cold result and what the other start found (issue 14 item 2).

Not a ctest: a measuring tool behind docs/planner.md, "When is the second start needed". Moves: the generator of
random_moves_bench.py (paper_ddscara or paper_reducer(100), tm in [0.25, 0.6] s), N = 50, tol 1e-9, the default
planner (band solver). Per move, in one process:
- the planner with best_of_two_starts = False (the first result where second_start()'s always / damped rule
  applies) and the default planner: path, iterations, objective, CPU time;
- for a move of the interior-point branch (a converged interior-point S-curve start followed by Ipopt from eq. (33),
  told by the message), Ipopt from eq. (33) alone (cold_newton = second_start = False): its objective and CPU time,
  i.e. the cost of that branch's second start;
- the S-curve guess's objective J_s (Table 5, α = β = 0.2, inverse-dynamics torques clipped into eq. 32, as the
  planner's scurve_guess()), evaluated by the CasADi transcription's loss function (eq. 29, Simpson weights);
- CasADi's (tests/python/casadi_hs_reference.py) objective from eq. (33);
- tm / estimate_min_motion_time, |Δq|, the number of bounds of eqs. (31)-(32) active at the first result.
Ipopt's restoration-phase and regularization counts are not in PlanResult and are not recorded.
A move "needs" a second start when the other start (or CasADi) found an objective lower by > 1e-6 relative (1e-5
where the interior point's objective is read from the message, printed to 6 digits). The summary gives, per robot,
the needed moves' J1 / J_s against all moves', the time each second start costs, and a hold-out check of the
threshold on J1 / J_s fitted on half of the seeds (the largest that keeps every needed move there). Exit 77
without casadi. Run (about 3 minutes for 300 moves on the 2-core machine):
  OPENBLAS_NUM_THREADS=1 PYTHONPATH=$PWD/python:$PWD/tests/python DDSCARA_EXT_DIR=$PWD/build/check/python/ddscara_ext \
    .venv/bin/python tests/bench/planner/second_start_features.py --robot ddscara --seeds 14 15 --out /tmp/f.json
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import time
import warnings

import numpy as np

import ddscara as dd

try:
    import casadi_hs_reference as ref
    from random_moves_bench import random_moves
except ImportError as e:  # casadi is a test-only dependency
    print(f"skipped: {e}", file=sys.stderr)
    sys.exit(77)

SEGMENTS = 50
TOL = 1e-9


def options(**fields):
    o = dd.PlanOptions()
    o.segments = SEGMENTS
    o.tol = o.constr_viol_tol = TOL
    for k, v in fields.items():
        setattr(o, k, v)
    return o


def cpu(fn):
    c0 = time.process_time()
    out = fn()
    return out, time.process_time() - c0


def scurve_objective(robot, prob, a, b, tm, width=0.1):
    """J_s: the planner's second guess (S-curve, inverse-dynamics torques clipped into eq. 32) in eq. (29)."""
    s = dd.scurve(a, b, tm, 0.2, 0.2)
    npts = 2 * SEGMENTS + 1
    tl = np.asarray(robot.torque_limit, float).ravel()
    z = np.zeros(6 * npts)
    for p in range(npts):
        q, v, acc = (np.asarray(x, float).ravel() for x in s.sample(min(0.5 * tm / SEGMENTS * p, tm))[:3])
        tau = np.clip(np.asarray(robot.motor_torque(q, v, acc, width), float).ravel(), -tl, tl)
        z[6 * p: 6 * p + 6] = np.concatenate([q, v, tau])
    return float(np.sum(np.array(prob["loss"](z))))


def measure(robot_name, seed, count):
    robot = dd.Robot.paper_ddscara() if robot_name == "ddscara" else dd.Robot.paper_reducer(100.0)
    rows = []
    for k, (a, b, tm) in enumerate(random_moves(robot, count, seed)):
        prob = ref.build(robot, a, b, tm, SEGMENTS, width=0.1, tol=TOL)
        c, c_cpu = cpu(lambda: ref.run(prob))
        p1, t1 = cpu(lambda: dd.plan_ptp(robot, a, b, tm, options=options(best_of_two_starts=False)))
        p2, t2 = cpu(lambda: dd.plan_ptp(robot, a, b, tm, options=options()))
        r = {"robot": robot_name, "seed": seed, "move": k, "q_start": list(map(float, a)), "q_end": list(map(float, b)),
             "tm": tm, "dq": float(np.max(np.abs(np.asarray(b) - np.asarray(a)))),
             "tm_over_est": tm / dd.estimate_min_motion_time(robot, a, b),
             "casadi_ok": c["status"] == "Solve_Succeeded", "casadi_J": c["objective"], "casadi_cpu": c_cpu,
             "J_s": scurve_objective(robot, prob, a, b, tm)}
        if p1.ok:  # bounds of eqs. (31)-(32) active at the first result (fixed variables of eq. 30 not counted)
            z1, lo, hi = np.asarray(p1.z).ravel(), prob["lbx"], prob["ubx"]
            free = lo < hi
            r["p1_active_bounds"] = int(np.sum(free & ((z1 - lo < 1e-7) | (hi - z1 < 1e-7))))
        for pre, p, t in (("p1", p1, t1), ("p2", p2, t2)):
            r.update({f"{pre}_ok": bool(p.ok), f"{pre}_status": str(p.status), f"{pre}_path": p.path,
                      f"{pre}_iterations": p.iterations, f"{pre}_J": p.loss, f"{pre}_newton": bool(p.newton_kkt),
                      f"{pre}_message": p.message, f"{pre}_cpu": t})
        msg = p1.message
        r["ip_branch"] = p1.ok and ("the interior point reached J = " in msg or "Ipopt from eq. (33) reached J" in msg)
        r["always_rule"] = p1.ok and not r["ip_branch"] and (not p1.newton_kkt or p1.path == "newton_damped")
        if r["ip_branch"]:
            ip, ip_cpu = cpu(lambda: dd.plan_ptp(robot, a, b, tm, options=options(cold_newton=False, second_start=False)))
            m = re.search(r"the interior point reached J = ([0-9.e+-]+) J", msg)
            r.update({"ipopt_J": ip.loss if ip.ok else float("nan"), "ipopt_cpu": ip_cpu,
                      "interior_point_J": float(m.group(1)) if m else p1.loss})
        rows.append(r)
    return rows


def classify(r):
    """(kind, J1 / J_s of the first result, needed) or None for a failed first start."""
    if not r["p1_ok"]:
        return None
    cas_lower = r["casadi_ok"] and r["casadi_J"] < r["p1_J"] * (1 - 1e-6)
    if r["ip_branch"]:
        jip = r["interior_point_J"]
        return "interior_point", jip / r["J_s"], bool(r["ipopt_J"] < jip * (1 - 1e-5) or cas_lower)
    needed = r["p2_ok"] and r["p2_J"] < r["p1_J"] * (1 - 1e-6)
    return ("always" if r["always_rule"] else "newton"), r["p1_J"] / r["J_s"], bool(needed or cas_lower)


def summary(rows):
    out = {}
    for robot in sorted({r["robot"] for r in rows}):
        R = [r for r in rows if r["robot"] == robot]
        feats = [(r, classify(r)) for r in R if classify(r)]
        cas = sum(r["casadi_cpu"] for r in R)
        total = sum(r["p2_cpu"] for r in R)
        s = {"moves": len(R), "casadi_cpu_s": cas, "default_cpu_s": total, "default_vs_casadi": total / cas,
             "best_of_two_off_vs_casadi": sum(r["p1_cpu"] for r in R) / cas}
        for kind in ("always", "interior_point", "newton"):
            K = [(r, f) for r, f in feats if f[0] == kind]
            s[kind] = {"moves": len(K), "needed": [(r["seed"], r["move"], round(f[1], 3)) for r, f in K if f[2]],
                       "J1_over_Js_range": [round(min((f[1] for _, f in K), default=np.nan), 3),
                                            round(max((f[1] for _, f in K), default=np.nan), 3)]}
        for kind in ("always", "interior_point", "newton"):
            act = [(r.get("p1_active_bounds", -1), f[2]) for r, f in feats if f[0] == kind]
            s[kind]["active_bounds_needed"] = sorted(a for a, n in act if n)
            s[kind]["active_bounds_range"] = [min((a for a, _ in act), default=-1), max((a for a, _ in act), default=-1)]
        s["always"]["second_start_cpu_share"] = sum(r["p2_cpu"] - r["p1_cpu"] for r in R if r["always_rule"]) / total
        s["interior_point"]["ipopt_cpu_share"] = sum(r.get("ipopt_cpu", 0.0) for r in R) / total
        s["default_worse_than_casadi_1e6"] = [(r["seed"], r["move"], r["p2_path"], (r["p2_J"] - r["casadi_J"]) / r["casadi_J"])
                                              for r in R if r["p2_ok"] and r["casadi_ok"]
                                              and r["p2_J"] > r["casadi_J"] * (1 + 1e-6)]
        # Hold-out: fit "skip the second start when J1 / J_s < theta" on the even-numbered seeds.
        seeds = sorted({r["seed"] for r in R})
        fit_seeds = set(seeds[::2]) if len(seeds) > 1 else set(seeds)
        fit = [f for r, f in feats if r["seed"] in fit_seeds]
        hold = [f for r, f in feats if r["seed"] not in fit_seeds]
        theta = min((f[1] for f in fit if f[2]), default=float("nan"))
        s["holdout"] = {"fit_seeds": sorted(fit_seeds), "theta": theta,
                        "fit_skipped": sum(f[1] < theta for f in fit), "fit_moves": len(fit),
                        "holdout_skipped": sum(f[1] < theta for f in hold), "holdout_moves": len(hold),
                        "holdout_missed": [(f[0], round(f[1], 3)) for f in hold if f[2] and f[1] < theta]}
        out[robot] = s
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", choices=("ddscara", "reducer"), action="append")
    ap.add_argument("--seeds", type=int, nargs="+", default=list(range(14, 24)))
    ap.add_argument("--moves", type=int, default=30)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    rows = []
    for robot in args.robot or ["ddscara"]:
        for seed in args.seeds:
            rows += measure(robot, seed, args.moves)
    s = summary(rows)
    print(json.dumps(s, indent=1))
    if args.out:
        with open(args.out, "w") as f:
            json.dump({"summary": s, "rows": rows}, f, indent=1)
    return 0


if __name__ == "__main__":
    warnings.simplefilter("ignore", FutureWarning)
    sys.exit(main())
