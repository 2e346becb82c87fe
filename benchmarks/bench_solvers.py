"""Timing of the QP fast path on a QP shaped like the shoulder's (not a test; run by hand).

    python benchmarks/bench_solvers.py            # full run, ~1 min
    python benchmarks/bench_solvers.py --quick    # fewer samples

The QP: n = 35 (33 activations in [0, 1], 2 contact forces ≥ 0), 9 equality rows, 8 or 16 two-sided
inequality rows, diagonal positive H, random but feasible data (b = A x(φ) for an interior x(φ)).
The load sweep moves b along a circle in 1° steps, like the OLO study (one posture, 360 orientations).

Printed per configuration: p50 / p99 wall time [µs] of

* ``cold (new solver)``: build a ProxQPSolver, setup, solve — what a one-shot ``solve_qp`` costs;
* ``cold (reused)``: ``update(b)`` then ``solve(warm_start=False)`` on an existing solver;
* ``warm``: ``update(b)`` then ``solve()`` along the sweep (the fast path; target ≤ 30 µs);
* ``raw proxsuite warm``: the same two calls on the bare ProxSuite object (wrapper overhead =
  warm − raw), and ProxSuite's own C++ solve time (``compute_timings``) to show the Python share.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from proxsuite import proxqp

from shoulder_pin.solvers import ProxQPSolver, QPProblem

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from qp_problems import shoulder_shaped_problem  # noqa: E402  (the suite's known-answer problems)


def shoulder_like(seed: int, n_in: int, n_eq: int = 9) -> tuple[QPProblem, list[np.ndarray]]:
    """The test suite's shoulder-shaped QP and a 360-step sweep of right-hand sides that stay feasible."""
    problem, x0, d = shoulder_shaped_problem(seed=seed, n_eq=n_eq, n_in=n_in)
    phis = np.deg2rad(np.arange(360))
    sweep = [problem.A @ (x0 + np.cos(p) * d[0] + np.sin(p) * d[1]) for p in phis]
    return problem.replace(b=sweep[0]), sweep


def pct(samples_ns: list[int]) -> str:
    t = np.asarray(samples_ns) / 1e3
    return f"p50 {np.percentile(t, 50):7.1f}  p99 {np.percentile(t, 99):7.1f} µs"


def bench_config(label: str, problem: QPProblem, sweep: list[np.ndarray], rounds: int, **options) -> None:
    n, n_eq, n_in = problem.n, problem.n_eq, problem.n_in
    # cold, new solver each time
    cold_new, cold_new_it = [], []
    for b in sweep[: max(50, len(sweep) // 4)]:
        p = problem.replace(b=b)
        t0 = time.perf_counter_ns()
        s = ProxQPSolver(n, n_eq, n_in, **options)
        s.setup(p)
        r = s.solve(warm_start=False)
        cold_new.append(time.perf_counter_ns() - t0)
        cold_new_it.append(r.iterations)
    # cold on a reused solver
    s = ProxQPSolver(n, n_eq, n_in, **options)
    s.setup(problem)
    s.solve()
    cold_re = []
    for b in sweep[: max(50, len(sweep) // 4)]:
        t0 = time.perf_counter_ns()
        s.update(b=b)
        s.solve(warm_start=False)
        cold_re.append(time.perf_counter_ns() - t0)
    # warm along the sweep
    s = ProxQPSolver(n, n_eq, n_in, **options)
    s.setup(problem)
    s.solve()
    warm, warm_it, bad = [], [], 0
    for _ in range(rounds):
        for b in sweep:
            t0 = time.perf_counter_ns()
            s.update(b=b)
            r = s.solve()
            warm.append(time.perf_counter_ns() - t0)
            warm_it.append(r.iterations)
            bad += not r.ok
    print(f"{label}")
    print(f"  cold (new solver) {pct(cold_new)}   iterations mean {np.mean(cold_new_it):5.1f}")
    print(f"  cold (reused)     {pct(cold_re)}")
    print(f"  warm              {pct(warm)}   iterations mean {np.mean(warm_it):5.1f} max {max(warm_it)}"
          f"{'' if not bad else f'   NOT OPTIMAL: {bad}'}")


def bench_raw(problem: QPProblem, sweep: list[np.ndarray], rounds: int, eps_abs: float = 1e-9) -> None:
    """Bare ProxSuite with the same settings, and its own C++ solve time."""
    for timings in (False, True):
        qp = proxqp.dense.QP(problem.n, problem.n_eq, problem.n_in, True)
        st = qp.settings
        st.eps_abs, st.eps_rel = eps_abs, 0.0
        st.check_duality_gap, st.eps_duality_gap_abs, st.eps_duality_gap_rel = True, eps_abs, 0.0
        st.compute_timings = timings
        st.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        p = problem
        qp.init(p.H, p.g, p.A, p.b, p.C, p.l, p.u, p.lb, p.ub)
        qp.solve()
        wall, cpp = [], []
        for _ in range(rounds):
            for b in sweep:
                t0 = time.perf_counter_ns()
                qp.update(b=b)
                qp.solve()
                wall.append(time.perf_counter_ns() - t0)
                cpp.append(int(qp.results.info.solve_time * 1e3))  # µs → ns
        if timings:
            print(f"  raw proxsuite, compute_timings on : wall {pct(wall)};  C++ solve_time {pct(cpp)}")
        else:
            print(f"  raw proxsuite warm                : wall {pct(wall)}")
    # the bare cost of the two Python calls when nothing needs solving
    t = []
    for _ in range(2000):
        t0 = time.perf_counter_ns()
        qp.update(b=sweep[0])
        t.append(time.perf_counter_ns() - t0)
    t2 = []
    for _ in range(2000):
        t0 = time.perf_counter_ns()
        qp.solve()
        t2.append(time.perf_counter_ns() - t0)
    print(f"  python call overhead: qp.update(b=...) {pct(t)};  qp.solve() at the solution {pct(t2)}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer samples")
    args = parser.parse_args()
    rounds = 1 if args.quick else 3
    print(f"proxsuite {proxqp.__name__} / numpy {np.__version__}; sweep of 360 right-hand sides × {rounds}")
    for n_in in (8, 16):
        problem, sweep = shoulder_like(seed=0, n_in=n_in)
        print(f"\n=== n = 35, n_eq = 9, n_in = {n_in} ===")
        bench_config("defaults (eps_abs 1e-9, eps_rel 0, duality gap on, automatic backend)", problem, sweep, rounds)
        bench_raw(problem, sweep, rounds)
        if args.quick:
            continue
        bench_config("eps_abs 1e-6", problem, sweep, rounds, eps_abs=1e-6)
        bench_config("duality gap off (unsafe for warm starts, see proxqp.py)", problem, sweep, rounds,
                     check_duality_gap=False)
        bench_config("dense_backend primal_ldlt", problem, sweep, rounds, dense_backend="primal_ldlt")
        bench_config("hessian_type diagonal", problem, sweep, rounds, hessian_type="diagonal")
        bench_config("compute_timings on", problem, sweep, rounds, compute_timings=True)


if __name__ == "__main__":
    main()
