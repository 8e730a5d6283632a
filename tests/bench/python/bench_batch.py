#!/usr/bin/env python3
"""Benchmark of ddscara.batch: serial vs a LocalCluster of worker processes (issue 15).

Plans the same set of moves (the square task's four moves at several motion times, repeated to
--plans) serially in this process and with ``plan_many(client=...)`` on a LocalCluster of
--workers worker processes (one thread each), in interleaved repeats (serial, cluster, serial,
cluster, ...) so that the load of a shared machine hits both alike. The cluster is started once,
before the timing (its start-up is reported separately). Also measures the per-task overhead of
the scheduler: ``client.submit`` of tasks that do nothing, round trip per task.

Prints medians and the speed-up of the medians, and checks that the cluster's losses equal the
serial ones (max relative difference). Not a unit test: run it by hand on a quiet machine:

    PYTHONPATH=python DDSCARA_EXT_DIR=build/dev/python/ddscara_ext \\
        .venv/bin/python tests/bench/python/bench_batch.py --plans 64 --repeats 5 --workers 2
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("DDSCARA_NO_PROGRESS", "1")

import numpy as np  # noqa: E402

import ddscara as dd  # noqa: E402
from ddscara import batch  # noqa: E402


def _noop(shared: object, chunk: list) -> list:
    return chunk


def _cpu() -> tuple[float, float]:
    """(busy, total) CPU seconds of the whole machine so far, from /proc/stat."""
    with open("/proc/stat", encoding="ascii") as f:
        v = [float(x) for x in f.readline().split()[1:]]
    hz = os.sysconf("SC_CLK_TCK")
    idle = v[3] + v[4]
    return (sum(v) - idle) / hz, sum(v) / hz


def _busy_now(dt: float = 1.0) -> float:
    """Busy CPUs (0 .. nproc) of the machine over the next dt seconds."""
    b0, _ = _cpu()
    time.sleep(dt)
    return (_cpu()[0] - b0) / dt


def _wait_quiet(threshold: float, timeout: float) -> float:
    """Waits (at most timeout s) until the machine's busy CPUs drop below threshold; returns the last reading."""
    t_end = time.monotonic() + timeout
    busy = _busy_now()
    while busy > threshold and time.monotonic() < t_end:
        busy = _busy_now()
    return busy


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plans", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--segments", type=int, default=50)
    ap.add_argument("--overhead-tasks", type=int, default=400)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--chunk-size", type=int, default=None, metavar="N", help="plans per task (default: automatic)")
    ap.add_argument("--quiet-threshold", type=float, default=0.0, metavar="CPUS",
                    help="before each repeat wait until the machine uses fewer busy CPUs than this (0: do not wait)")
    ap.add_argument("--quiet-timeout", type=float, default=60.0, metavar="S", help="longest wait per repeat")
    ap.add_argument("--separate-sessions", action="store_true",
                    help="diagnostic: start each worker (`dask worker`, no nanny) in its own session, so that with "
                         "the kernel's autogroup scheduling each worker gets a CPU share like a separate job (the "
                         "default LocalCluster keeps all workers in this session, which shares ONE fair share of "
                         "a busy machine among them)")
    a = ap.parse_args()

    robot = dd.Robot.paper_ddscara()
    opts = dd.PlanOptions()
    opts.segments = a.segments
    sq = batch.square_moves(robot)
    tms = np.linspace(0.3, 0.6, max(1, a.plans // 4))
    moves = [(q0, q1, float(tm)) for tm in tms for q0, q1 in sq][: a.plans]
    while len(moves) < a.plans:
        moves += moves[: a.plans - len(moves)]

    t0 = time.perf_counter()
    procs = []
    if a.separate_sessions:
        import dask.distributed as distributed  # noqa: PLC0415

        cluster = distributed.LocalCluster(n_workers=0, processes=True, dashboard_address=":0", silence_logs=40)
        client = distributed.Client(cluster)
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
        for _ in range(a.workers):
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "distributed.cli.dask_worker", cluster.scheduler_address, "--nthreads", "1",
                 "--no-nanny", "--no-dashboard"], start_new_session=True, env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        client.wait_for_workers(a.workers, timeout=120)
    else:
        client = batch.local_client(a.workers)
    client.run(lambda: __import__("ddscara"))  # import the extension on every worker before timing
    start_up = time.perf_counter() - t0

    # per-task overhead: empty tasks, submitted and gathered
    futs = [client.submit(_noop, None, [k], pure=False) for k in range(20)]
    client.gather(futs)
    t0 = time.perf_counter()
    futs = [client.submit(_noop, None, [k], pure=False) for k in range(a.overhead_tasks)]
    client.gather(futs)
    overhead_ms = (time.perf_counter() - t0) / a.overhead_tasks * 1e3

    serial_t, dist_t = [], []
    max_rel = 0.0
    solve_sum = []
    others = []  # CPUs used by other processes of the machine during each timed run (serial, cluster)
    busy_before = []
    own_cpu = []  # CPU seconds of this benchmark's own processes per repeat (serial, cluster: client + workers)

    def worker_cpu() -> float:
        return sum(client.run(time.process_time).values())

    for _ in range(a.repeats):
        if a.quiet_threshold > 0:
            busy_before.append(_wait_quiet(a.quiet_threshold, a.quiet_timeout))
        b0, c0 = _cpu()[0], time.process_time()
        t0 = time.perf_counter()
        s = batch.plan_many(robot, moves, options=opts, progress=False)
        serial_t.append(time.perf_counter() - t0)
        own_serial = time.process_time() - c0
        o_serial = ((_cpu()[0] - b0) - own_serial) / serial_t[-1]
        solve_sum.append(sum(p.solve_time for p in s))
        w0 = worker_cpu()
        b0, c0 = _cpu()[0], time.process_time()
        t0 = time.perf_counter()
        d = batch.plan_many(robot, moves, options=opts, client=client, progress=False, chunk_size=a.chunk_size)
        dist_t.append(time.perf_counter() - t0)
        b1, c1 = _cpu()[0], time.process_time()
        own = (c1 - c0) + (worker_cpu() - w0)
        own_cpu.append((round(own_serial, 3), round(own, 3)))
        others.append((round(o_serial, 2), round(((b1 - b0) - own) / dist_t[-1], 2)))
        for x, y in zip(s, d):
            max_rel = max(max_rel, abs(x.loss - y.loss) / abs(x.loss))
        assert all(p.ok for p in d)
    load = os.getloadavg()
    if procs:
        client.retire_workers(close_workers=True)
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.terminate()
    client.close()
    client.cluster.close()

    ms, md = statistics.median(serial_t), statistics.median(dist_t)
    res = {
        "plans": a.plans, "workers": a.workers, "separate_sessions": a.separate_sessions, "segments": a.segments, "repeats": a.repeats,
        "chunk_size": a.chunk_size or batch.chunk_size_for(a.plans, a.workers),
        "serial_s": serial_t, "cluster_s": dist_t, "serial_median_s": ms, "cluster_median_s": md,
        "speed_up": ms / md, "per_plan_ms_serial": ms / a.plans * 1e3,
        "solve_time_sum_median_s": statistics.median(solve_sum),
        "per_task_overhead_ms": overhead_ms, "cluster_start_s": start_up,
        "max_rel_loss_difference": max_rel, "loadavg_end": load,
        "other_processes_busy_cpus_per_repeat_serial_cluster": others, "busy_cpus_before_repeat": busy_before,
        "own_cpu_s_per_repeat_serial_cluster": own_cpu,
        "speed_up_per_repeat": [round(x / y, 3) for x, y in zip(serial_t, dist_t)],
    }
    print(json.dumps(res, indent=2))
    if a.json:
        with open(a.json, "w", encoding="utf-8") as f:
            json.dump(res, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
