"""Simulate a control loop calling the real-time solver on a recorded-looking trajectory.

A 0.5 Hz abduction (20°→100°→20° in the scapular plane) with sensor noise on the joint rotations, as
quaternions the way an IMU fusion would report them, 1 kg in the hand, at ``--rate`` Hz for ``--ticks``
ticks. Each tick has ``1/rate`` seconds; a tick that takes longer is a missed deadline. The loop keeps
going after a miss (a controller would hold the last command), and prints p50/p99 latency and misses.

The quaternions go to the solver packed as the Pinocchio configuration ``q`` (14,) — SC, AC, GH
quaternions (x, y, z, w), elbow flexion, pronation [rad] — the fastest input (``--input q``, default);
``--input dict`` passes them as ``{"sc": quat, "ac": quat, "gh": quat}`` (validated and converted
through a Posture, ~0.1 ms more). One tick before the loop sets the solver up (a controller's init).

    python examples/control_loop.py --rate 500 --ticks 2000
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial.transform import Rotation

from shoulder_pin import load_model
from shoulder_pin.realtime.solver import RealtimeSolver
from shoulder_pin.statics.loads import HandLoad


def recorded_trajectory(model, ticks: int, rate: float, seed: int = 0) -> list[dict]:
    """Quaternion 'sensor' frames: rhythm postures of a 0.5 Hz abduction, each rotation jittered by 0.2°."""
    rng = np.random.default_rng(seed)
    t = np.arange(ticks) / rate
    elevation = 60.0 - 40.0 * np.cos(2 * np.pi * 0.5 * t)
    frames = []
    for e in elevation:
        p = model.rhythm_posture(float(e), 30.0)
        frame = {}
        for joint in ("sc", "ac", "gh"):
            noise = Rotation.from_rotvec(np.radians(0.2) * rng.normal(size=3))
            frame[joint] = (Rotation.from_matrix(p.rotation(joint)) * noise).as_quat()  # x, y, z, w
        frames.append(frame)
    return frames


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rate", type=float, default=500.0, help="loop rate [Hz]")
    parser.add_argument("--ticks", type=int, default=2000, help="number of ticks")
    parser.add_argument("--input", choices=("q", "dict"), default="q", help="how the quaternions are passed")
    args = parser.parse_args(argv)
    model = load_model()
    frames = recorded_trajectory(model, args.ticks, args.rate)
    if args.input == "q":
        elbow, pro_sup = 0.0, model.coordinates["pro_sup"]["default"]
        frames = [np.concatenate([f["sc"], f["ac"], f["gh"], [elbow, pro_sup]]) for f in frames]
    solver = RealtimeSolver(model, max_iter=200)
    load = [HandLoad(1.0)]
    solver.solve(frames[0], load)  # set-up tick (ProxSuite's first factorization), before the loop starts
    budget = 1.0 / args.rate
    latencies, missed, statuses = [], 0, {}
    for frame in frames:
        t0 = time.perf_counter()
        result = solver.solve(frame, load)
        dt = time.perf_counter() - t0
        latencies.append(dt)
        missed += dt > budget
        statuses[result.status] = statuses.get(result.status, 0) + 1
    lat = np.array(latencies) * 1e3
    print(f"{args.ticks} ticks at {args.rate:g} Hz (budget {1e3 * budget:.2f} ms): latency p50 {np.percentile(lat, 50):.2f} ms, "
          f"p99 {np.percentile(lat, 99):.2f} ms, max {lat.max():.2f} ms; missed deadlines {missed} "
          f"({100 * missed / args.ticks:.1f} %); statuses {statuses}; {solver.n_active_set_ticks} ticks solved on "
          "the previous active set")
    top = np.argsort(-solver.result.activations)[:3]
    print("last tick: " + ", ".join(f"{model.muscle_names[i]} {solver.result.activations[i]:.2f}" for i in top)
          + f"; GH force {np.linalg.norm(solver.result.gh_force):.0f} N")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
