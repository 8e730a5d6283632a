"""Which start, at what cost, reaches the reference's optimum? (issue 14, "Why the total stays above 1/3").

Not a ctest: a measuring tool behind docs/planner.md. Moves: the generator of random_moves_bench.py
(paper_ddscara or paper_reducer(100), start and end uniform in 0.9 x the joint limits, tm in [0.25, 0.6] s),
N = 50, tol 1e-9. The C++ tool planner_start_study (start_study.cpp) solves each move with the planner's
interior-point iteration from seven starts (eq. 33; S-curves of Table 5 with (α, β) = (0.2, 0.2), (0.5, 0.5),
(0.05, 0.05), (0.1, 0.4); cubic and quintic polynomials; inverse-dynamics torques) and with Ipopt alone from
eq. (33); this script adds CasADi's objective from eq. (33) (tests/python/casadi_hs_reference.py) and reports:
- cost: CPU of one interior-point solve against one Ipopt solve (sums over the moves both converge on), and how
  often each start converges;
- quality: per start, and for the lowest of 2-3 interior-point starts, the moves whose result is above CasADi's
  (> 1e-6 relative; a start that did not converge counts as above) - i.e. what a cheap guard instead of Ipopt
  from eq. (33) would lose; CasADi's moves are those it ends Solve_Succeeded;
- agreement rules: when 2-3 interior-point starts agree (1e-6), how often Ipopt or CasADi is still lower;
- the totals of Ipopt alone and of the default planner (both as plan_ptp calls in the C++ tool) against CasADi's, and
  the floor (the default's Newton-path moves at their cost, one Ipopt solve from eq. 33 on every other move).
Process CPU times, one run. Exit 77 without casadi or the tool. Run (about 2 minutes per 120 moves):
  OPENBLAS_NUM_THREADS=1 PYTHONPATH=$PWD/python:$PWD/tests/python DDSCARA_EXT_DIR=$PWD/build/check/python/ddscara_ext \
    .venv/bin/python tests/bench/planner/start_study.py --tool build/check/tests/bench/planner/planner_start_study \
    --robot ddscara --seeds 14 15 16 17 --out /tmp/starts.json
"""
from __future__ import annotations

import argparse
import itertools
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings

import ddscara as dd

try:
    import casadi_hs_reference as ref
    from random_moves_bench import NEWTON_PATHS, floor_vs_casadi, random_moves
except ImportError as e:  # casadi is a test-only dependency
    print(f"skipped: {e}", file=sys.stderr)
    sys.exit(77)

IP_STARTS = ("eq33", "S.2", "S.5", "S.05", "S.1/.4", "cubic", "quintic")
REL = 1e-6  # "above" means above by more than this, relative


def run_tool(tool: str, robot: str, segments: int, moves) -> list[dict]:
    text = "".join(f"{float(a[0])!r} {float(a[1])!r} {float(b[0])!r} {float(b[1])!r} {float(tm)!r}\n"
                   for a, b, tm in moves)
    out = subprocess.run([tool, "--robot", robot, "--segments", str(segments)], input=text, capture_output=True,
                         text=True, check=True, env={**os.environ, "OPENBLAS_NUM_THREADS": "1"}).stdout
    rows = []
    for line in out.splitlines():
        row = {}
        for field in line.split("|"):
            name, j, it, ms, *path = field.split()
            row[name] = {"objective": float(j) if float(j) >= 0 else None, "iterations": int(it), "cpu_ms": float(ms)}
            if path:
                row[name]["path"] = path[0]
        rows.append(row)
    if len(rows) != len(moves):
        raise RuntimeError(f"{tool}: {len(rows)} result lines for {len(moves)} moves")
    return rows


def above(j, ref_j) -> bool:
    return j is None or j > ref_j * (1.0 + REL)


def summary(rows: list[dict]) -> dict:
    s: dict = {"moves": len(rows)}
    both = [r for r in rows if r["ipopt"]["objective"] is not None]
    s["ipopt_solved"] = len(both)
    s["converged"] = {n: sum(r[n]["objective"] is not None for r in rows) for n in IP_STARTS}
    for n in ("S.2", "eq33"):
        pair = [r for r in both if r[n]["objective"] is not None]
        # Over the moves both converge on, and over all moves (failed solves included on both sides).
        s[f"cpu_ratio_ip_{n}_vs_ipopt"] = (sum(r[n]["cpu_ms"] for r in pair) / sum(r["ipopt"]["cpu_ms"] for r in pair)
                                           if pair else float("nan"))
        s[f"cpu_ratio_ip_{n}_vs_ipopt_all_moves"] = (sum(r[n]["cpu_ms"] for r in rows) /
                                                     sum(r["ipopt"]["cpu_ms"] for r in rows))
        s[f"iterations_ip_{n}_vs_ipopt"] = (sum(r[n]["iterations"] for r in pair) /
                                            sum(r["ipopt"]["iterations"] for r in pair) if pair else float("nan"))
    s["cpu_ms_per_iteration_ip_S.2"] = (sum(r["S.2"]["cpu_ms"] for r in rows) / max(1, sum(r["S.2"]["iterations"]
                                                                                          for r in rows)))
    s["cpu_ms_per_iteration_ipopt"] = (sum(r["ipopt"]["cpu_ms"] for r in rows) /
                                       max(1, sum(r["ipopt"]["iterations"] for r in rows)))
    # The planners' totals in this C++ harness against CasADi's (Python, its own harness) over all moves, and the floor
    # of docs/planner.md: the default's Newton moves (cold, active set) at their cost, one Ipopt solve on every other.
    cas = sum(r["casadi_cpu_ms"] for r in rows)
    s["default_vs_casadi_cpu"] = sum(r["default"]["cpu_ms"] for r in rows) / cas
    s["ipopt_only_vs_casadi_cpu_all_moves"] = sum(r["ipopt"]["cpu_ms"] for r in rows) / cas
    s["default_newton_moves"] = sum(r["default"].get("path") in NEWTON_PATHS for r in rows)
    s["off_newton_ipopt_vs_casadi_cpu"], s["floor_vs_casadi_cpu"] = floor_vs_casadi(
        rows, lambda r: r["default"].get("path"), lambda r: r["default"]["cpu_ms"], lambda r: r["ipopt"]["cpu_ms"], cas)
    solved = [r for r in rows if r["casadi_objective"] is not None]
    s["default_above_casadi"] = sum(above(r["default"]["objective"], r["casadi_objective"]) for r in solved)
    s["casadi_solved"] = len(solved)
    s["ipopt_vs_casadi_cpu"] = (sum(r["ipopt"]["cpu_ms"] for r in solved) / sum(r["casadi_cpu_ms"] for r in solved)
                                if solved else float("nan"))
    s["ipopt_above_casadi"] = sum(above(r["ipopt"]["objective"], r["casadi_objective"]) for r in solved)
    # Guards: the lowest of a set of interior-point starts (always with S.2, the planner's own), against CasADi.
    guards = {}
    extra_starts = [n for n in IP_STARTS if n != "S.2"]
    for k in range(0, 3):
        for extra in itertools.combinations(extra_starts, k):
            names = ("S.2",) + extra
            bad = []
            for r in solved:
                js = [r[n]["objective"] for n in names if r[n]["objective"] is not None]
                best = min(js) if js else None
                if above(best, r["casadi_objective"]):
                    bad.append([r["seed"], r["move"], None if best is None else (best - r["casadi_objective"]) /
                                r["casadi_objective"]])
            guards["+".join(names)] = {"above_casadi": len(bad), "moves": bad,
                                       "cpu_vs_ipopt": sum(r[n]["cpu_ms"] for r in solved for n in names) /
                                       max(1e-12, sum(r["ipopt"]["cpu_ms"] for r in solved))}
    guards["S.2+ipopt (the planner's pair)"] = {
        "above_casadi": sum(above(min([j for j in (r["S.2"]["objective"], r["ipopt"]["objective"]) if j is not None],
                                      default=None), r["casadi_objective"]) for r in solved)}
    s["guards"] = guards
    # Agreement rules: skip Ipopt when these interior-point starts agree; how often was something lower?
    rules = {}
    shapes = ("S.2", "S.5", "S.05", "S.1/.4", "cubic", "quintic")
    for k in (2, 3):
        for names in itertools.combinations(shapes, k):
            if "S.2" not in names:
                continue
            acc, bad = 0, []
            for r in solved:
                js = [r[n]["objective"] for n in names]
                if None in js or max(js) - min(js) > REL * abs(min(js)):
                    continue
                acc += 1
                lower = min(x for x in (r["casadi_objective"], r["ipopt"]["objective"]) if x is not None)
                if above(min(js), lower):
                    bad.append([r["seed"], r["move"], (min(js) - lower) / lower])
            rules["+".join(names)] = {"accepted": acc, "accepted_but_lower_exists": len(bad), "moves": bad}
    s["agreement_rules"] = rules
    return s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tool", default=os.environ.get("DDSCARA_START_STUDY",
                                                     "build/check/tests/bench/planner/planner_start_study"))
    ap.add_argument("--robot", choices=("ddscara", "reducer"), default="ddscara")
    ap.add_argument("--seeds", type=int, nargs="+", default=[14, 15, 16, 17])
    ap.add_argument("--moves", type=int, default=30)
    ap.add_argument("--segments", type=int, default=50)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    if not os.access(args.tool, os.X_OK):
        print(f"skipped: no tool at {args.tool} (build the planner_start_study target)", file=sys.stderr)
        return 77
    robot = dd.Robot.paper_ddscara() if args.robot == "ddscara" else dd.Robot.paper_reducer(100.0)
    rows = []
    for seed in args.seeds:
        moves = random_moves(robot, args.moves, seed)
        for k, (row, (a, b, tm)) in enumerate(zip(run_tool(args.tool, args.robot, args.segments, moves), moves)):
            prob = ref.build(robot, a, b, tm, args.segments, width=0.1, tol=1e-9)
            c0 = time.process_time()
            c = ref.run(prob)
            row["casadi_cpu_ms"] = 1e3 * (time.process_time() - c0)
            ok = c["status"] == "Solve_Succeeded"  # as random_moves_bench.py counts CasADi's solved moves
            row["casadi_objective"] = c["objective"] if ok else None
            row.update(seed=seed, move=k, tm=float(tm))
            rows.append(row)
            fmt = " ".join(f"{n}={'-' if row[n]['objective'] is None else format(row[n]['objective'], '.5g')}"
                           for n in IP_STARTS + ("ipopt", "default"))
            print(f"{seed} {k:2d} casadi={'-' if not ok else format(c['objective'], '.5g')} {fmt}", flush=True)
    s = summary(rows)
    print(json.dumps({k: v for k, v in s.items() if k not in ("guards", "agreement_rules")}, indent=1))
    for title in ("guards", "agreement_rules"):
        print(title)
        for name, g in s[title].items():
            print("  ", name, {k: (round(v, 3) if isinstance(v, float) else v) for k, v in g.items() if k != "moves"},
                  g.get("moves", "")[:6] if g.get("moves") else "")
    if args.out:
        d = os.path.dirname(os.path.abspath(args.out))
        os.makedirs(d, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=d, suffix=".tmp")
        with os.fdopen(fd, "w") as f:
            json.dump({"robot": args.robot, "seeds": args.seeds, "summary": s, "rows": rows}, f, indent=1)
        os.replace(tmp, args.out)
    return 0


if __name__ == "__main__":
    warnings.simplefilter("ignore", FutureWarning)
    sys.exit(main())
