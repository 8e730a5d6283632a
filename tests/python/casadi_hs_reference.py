"""Independent CasADi formulation of the planner's transcription (test/benchmark helper only).

The SAME problem as ddscara::planner (docs/planner.md): separated Hermite-Simpson collocation
(Kelly 2017) on N uniform segments, decision vector z = 2N+1 points (knot, midpoint, knot, ...),
each (θ1, θ2, θ̇1, θ̇2, τ1, τ2); objective eq. (29) by Simpson's rule; rest-to-rest boundary (30),
state box (31) ∩ joint limits, torque box (32); initial guess eq. (33).

The dynamics are written here from the robot's raw parameters (links folded with the elbow body
and the payload by the parallel-axis theorem, eqs. 11-16 and 21-22), NOT through ddscara's C++
dynamics, so agreement is a real cross-check. Derivatives come from CasADi's own AD.
"""
from __future__ import annotations

import time

import casadi as ca
import numpy as np


def _fold(m, lc, inertia, length, body):
    """Effective link: bare link plus a lumped body at its far end (parallel-axis theorem)."""
    mt = m + body.mass
    if mt <= 0.0:
        return 0.0, lc, inertia
    c = (m * lc + body.mass * length) / mt
    it = inertia + m * (lc - c) ** 2 + body.inertia + body.mass * (length - c) ** 2
    return mt, c, it


def model_constants(params):
    """(a, b, c) of M(θ) and per-joint motor constants from RobotParams (independent of the C++ core)."""
    j = params.joints
    m0, c0, i0 = _fold(j[0].link_mass, j[0].com_distance, j[0].link_inertia, j[0].link_length, params.elbow_body)
    m1, c1, i1 = _fold(j[1].link_mass, j[1].com_distance, j[1].link_inertia, j[1].link_length, params.payload)
    L1 = j[0].link_length
    a = m0 * c0**2 + i0 + m1 * (L1**2 + c1**2) + i1
    b = m1 * L1 * c1
    c = m1 * c1**2 + i1
    per = {k: np.array([getattr(j[0], k), getattr(j[1], k)]) for k in (
        "rotor_inertia", "ratio", "viscous", "coulomb", "torque_constant", "resistance", "torque_limit",
        "position_min", "position_max")}
    return a, b, c, per


def accelerations(a, b, c, per, x, u, width):
    """θ̈ from eqs. (21)-(22) solved for θ̈: (M + diag(J N²)) θ̈ = N (τ - Bv N θ̇ - Fc tanh(N θ̇ / w)) - c(θ, θ̇)."""
    th2, w1, w2 = x[1], x[2], x[3]
    J, N, Bv, Fc = per["rotor_inertia"], per["ratio"], per["viscous"], per["coulomb"]
    cq, sq = ca.cos(th2), ca.sin(th2)
    A11 = a + 2 * b * cq + J[0] * N[0] ** 2
    A12 = c + b * cq
    A22 = c + J[1] * N[1] ** 2
    h = -b * sq
    cor1 = h * (2 * w1 * w2 + w2**2)
    cor2 = -h * w1**2
    fr1 = Bv[0] * N[0] * w1 + Fc[0] * ca.tanh(N[0] * w1 / width)
    fr2 = Bv[1] * N[1] * w2 + Fc[1] * ca.tanh(N[1] * w2 / width)
    r1 = N[0] * (u[0] - fr1) - cor1
    r2 = N[1] * (u[1] - fr2) - cor2
    det = A11 * A22 - A12 * A12
    return (A22 * r1 - A12 * r2) / det, (A11 * r2 - A12 * r1) / det


def build(robot, q0, q1, tm, segments=50, width=0.1, box_factor=2.0, joint_limits=True, tol=1e-10,
          print_level=0, z0=None, ipopt_options=None):
    """Builds the transcription as a CasADi nlpsol (SX graph, bundled Ipopt + MUMPS).

    Returns a dict with solver, lbx, ubx, x0, loss (a Function z -> loss per axis)."""
    params = robot.params
    a, b, c, per = model_constants(params)
    kphase = params.copper_loss_phase_factor
    q0 = np.asarray(q0, float)
    q1 = np.asarray(q1, float)
    n = segments
    npts = 2 * n + 1
    h = tm / n
    z = ca.SX.sym("z", 6 * npts)
    P = [z[6 * p: 6 * p + 6] for p in range(npts)]

    def f(p):
        acc = accelerations(a, b, c, per, p, p[4:6], width)
        return ca.vertcat(p[2], p[3], acc[0], acc[1])

    F = [f(p) for p in P]
    g = []
    for k in range(n):
        xk, xm, x1 = P[2 * k][:4], P[2 * k + 1][:4], P[2 * k + 2][:4]
        fk, fm, f1 = F[2 * k], F[2 * k + 1], F[2 * k + 2]
        g.append(xm - 0.5 * (xk + x1) - h / 8 * (fk - f1))            # interpolation
        g.append(x1 - xk - h / 6 * (fk + 4 * fm + f1))                 # collocation
    lc = kphase * per["resistance"] / per["torque_constant"] ** 2
    w = np.zeros(npts)
    for k in range(n):
        w[2 * k] += h / 6
        w[2 * k + 1] += 4 * h / 6
        w[2 * k + 2] += h / 6
    loss = [sum(w[p] * lc[i] * P[p][4 + i] ** 2 for p in range(npts)) for i in range(2)]
    J = loss[0] + loss[1]
    lbx = np.zeros(6 * npts)
    ubx = np.zeros(6 * npts)
    for p in range(npts):
        for i in range(2):
            D = abs(q1[i] - q0[i])
            lo, hi = q0[i] - box_factor * D, q0[i] + box_factor * D
            if joint_limits:
                lo = max(lo, per["position_min"][i])
                hi = min(hi, per["position_max"][i])
            lbx[6 * p + i] = min(lo, q0[i], q1[i])
            ubx[6 * p + i] = max(hi, q0[i], q1[i])
            lbx[6 * p + 2 + i], ubx[6 * p + 2 + i] = -np.inf, np.inf
            lbx[6 * p + 4 + i], ubx[6 * p + 4 + i] = -per["torque_limit"][i], per["torque_limit"][i]
    for i in range(2):
        lbx[i] = ubx[i] = q0[i]
        lbx[2 + i] = ubx[2 + i] = 0.0
        e = 6 * (npts - 1)
        lbx[e + i] = ubx[e + i] = q1[i]
        lbx[e + 2 + i] = ubx[e + 2 + i] = 0.0
    if z0 is None:  # eq. (33)
        z0 = np.zeros(6 * npts)
        for p in range(npts):
            s = (0.5 * h * p) / tm
            z0[6 * p: 6 * p + 2] = q0 + s * (q1 - q0)
    opts = {"ipopt.tol": tol, "ipopt.constr_viol_tol": tol, "ipopt.print_level": print_level,
            "print_time": False, "ipopt.sb": "yes", "ipopt.linear_solver": "mumps", "ipopt.mu_init": 0.1}
    for k, v in (ipopt_options or {}).items():
        opts["ipopt." + k] = v
    G = ca.vertcat(*g)
    solver = ca.nlpsol("hs", "ipopt", {"x": z, "f": J, "g": G}, opts)
    lossf = ca.Function("loss", [z], [ca.vertcat(*loss)])
    return {"solver": solver, "lbx": lbx, "ubx": ubx, "x0": z0, "loss": lossf}


def run(problem, x0=None, lam_x0=None, lam_g0=None):
    """Solves a built problem; returns objective, loss_per_axis, z, multipliers, iterations, status, t_solve."""
    args = {"x0": problem["x0"] if x0 is None else x0, "lbx": problem["lbx"], "ubx": problem["ubx"], "lbg": 0, "ubg": 0}
    if lam_x0 is not None:
        args["lam_x0"] = lam_x0
        args["lam_g0"] = lam_g0
    t0 = time.perf_counter()
    sol = problem["solver"](**args)
    t1 = time.perf_counter()
    stats = problem["solver"].stats()
    zs = np.array(sol["x"]).ravel()
    return {"objective": float(sol["f"]), "loss_per_axis": np.array(problem["loss"](zs)).ravel(), "z": zs,
            "lam_x": np.array(sol["lam_x"]).ravel(), "lam_g": np.array(sol["lam_g"]).ravel(),
            "iterations": int(stats["iter_count"]), "status": stats["return_status"], "t_solve": t1 - t0,
            "max_defect": float(np.max(np.abs(np.array(sol["g"]))))}


def solve(robot, q0, q1, tm, segments=50, **kw):
    """build + run; adds t_build [s] (graph construction and nlpsol creation)."""
    t0 = time.perf_counter()
    problem = build(robot, q0, q1, tm, segments, **kw)
    t1 = time.perf_counter()
    out = run(problem)
    out["t_build"] = t1 - t0
    return out
