"""The estimator on a realistic mix: every link of lwr7, panda and planar4, clean and 20 dB.

    python -m benchmarks.mix              # 100 contacts and 10 tracks per robot and noise
    python -m benchmarks.mix --n 300

Prints, per robot, for all links and for links 4-7 (lwr7, panda): the median and p95 time
of ``estimate()`` with default options, the share of contacts where it found the global
minimum of the profile (its cost no worse than that of a dense scan every 0.1 mm, exact in
phi; normal model only), and the median and p95 time of ``update()`` on slowly sliding
contacts while the arm moves slowly (every step counted, global fallbacks included; each
estimate() and update() computes the kinematics of a new q, as on a moving arm;
``--static-arm`` holds q still, which lets the model reuse its last state) with the share
of local steps and the share of local answers that agree with a global ``estimate()`` of the
same sample (the same ambiguity kind, the best within the rival tolerance of the global
best's cost, the global best inside the reported set: near the best or a candidate, or
inside a valley or interval).
``--force-model cone`` runs the friction-cone model on pushes tilted within its cone instead.

Truth: MuJoCo's mj_applyFT of a force at a random point of a random cylinder's surface at a
random pose (contacts that make no torque, on the base link, are skipped). 20 dB: white noise
of sigma = rms(tau) / 10 per joint, and the estimator told that sigma (``noise_std``).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from app.robots import ROBOTS
from estimator import ContactEstimator, RobotModel
from estimator.ambiguity import rival_tolerance
from estimator.options import FORCE_MODELS
from testsupport.contacts import (  # noqa: F401 (the mix's inputs, used from here too)
    make_contacts,
    noisy,
    sliding_track,
)


def time_estimates(robot, contacts, snr_db, rng, opts, dense):
    """Median/p95 [ms] of estimate() and the share that found the dense scan's minimum."""
    times, found = [], []
    ContactEstimator(robot, **opts).estimate(*contacts[0][:2])  # the robot's own caches
    for i, (q, tau, _) in enumerate(contacts):
        tau_in, sigma = noisy(tau, rng, snr_db) if snr_db else (tau, 0.0)
        est = ContactEstimator(robot, noise_std=sigma, **opts)
        # Warm this instance's caches on another contact (another q): the timed call computes
        # the kinematics of a new configuration, as on an arm that moves.
        q_w, tau_w, _ = contacts[i - 1]
        est.estimate(q_w, tau_w)
        t0 = time.perf_counter()
        e = est.estimate(q, tau_in)
        times.append(time.perf_counter() - t0)
        if dense is not None:
            brute = float(np.min(dense.profile(q, tau_in).cost))
            found.append(e is not None and e.cost <= brute + 1e-9)
    return np.array(times) * 1e3, (np.mean(found) if found else float("nan"))


def agrees(local, glob, options) -> bool:
    """Whether a local update() answer is as honest as the global estimate() of the same
    sample: the same ambiguity kind, a best cost within the global answer's rival tolerance
    of the global best's, and the global best inside the reported set (within
    ``ambiguity_distance`` of the best or of a candidate, or inside a valley or the
    interval)."""
    tol = rival_tolerance(glob.tau_norm, glob.noise_std, options.confidence, options.cost_tol,
                          options.model_error)[0]
    distance = options.ambiguity_distance
    if local.ambiguity != glob.ambiguity or local.cost > glob.cost + tol:
        return False
    near = [local.point, *(c.point for c in local.candidates)]
    spans = [local.interval, *local.valleys]
    return (any(np.linalg.norm(p - glob.point) < distance for p in near)
            or any(lo - 1e-9 <= glob.s <= hi + 1e-9 for lo, hi in spans))


def time_tracks(robot, twin, contacts, snr_db, rng, opts, steps, static=False):
    """update() on contacts sliding 1 mm and 0.5 deg a step, each from a random point of the
    contact's link (the model's own torques: the tracks time the estimator, not MuJoCo),
    while the arm moves slowly (every joint by up to 2e-4 rad a step, about 0.2 rad/s at
    1 kHz), or holds still with ``static`` (the same q every step: the kinematics are
    reused). ``twin``: another model of the same robot for the torques and the reference
    estimates, so that the timed estimator's model sees only its own calls. Returns (times
    [ms], local share, share of the local answers that agree with estimate() where that
    finds a contact)."""
    times, local, judged, agree = checked_tracks(robot, twin, contacts, snr_db, rng, opts,
                                                 steps, agrees, static)
    return times, local / max(len(times), 1), agree / max(judged, 1)


def checked_tracks(robot, twin, contacts, snr_db, rng, opts, steps, check, static=False):
    """time_tracks' timed update() calls, each local answer checked by ``check(local,
    global, options) -> bool`` against estimate() of the same sample on ``twin`` (outside
    the timing). Returns (times [ms], local steps, local answers checked (estimate() found a
    contact), those ``check`` passed)."""
    times, local, judged, passed = [], 0, 0, 0
    for q0, _, body in contacts:
        sigma, track = sliding_track(twin, q0, body, snr_db, rng, steps, static)
        est = ContactEstimator(robot, noise_std=sigma, **opts)
        ref = ContactEstimator(twin, noise_std=sigma, **opts)
        for q, tau in track:
            t0 = time.perf_counter()
            e = est.update(q, tau)
            times.append(time.perf_counter() - t0)
            if est.last_event == "local":
                local += 1
                g = ref.estimate(q, tau)  # None below the onset threshold (no hysteresis)
                judged += g is not None
                passed += g is not None and check(e, g, est.options)
    return np.array(times) * 1e3, local, judged, passed


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, default=100, help="contacts per robot, set and noise")
    ap.add_argument("--tracks", type=int, default=10, help="sliding tracks per robot and noise")
    ap.add_argument("--steps", type=int, default=100, help="update() steps per track")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--robots", default="lwr7,panda,planar4")
    ap.add_argument("--force-model", choices=FORCE_MODELS, default="normal")
    ap.add_argument("--no-brute", action="store_true", help="skip the dense global-minimum check")
    ap.add_argument("--static-arm", action="store_true",
                    help="hold the arm still during the update() tracks (default: it moves)")
    args = ap.parse_args(argv)
    opts = {} if args.force_model == "normal" else dict(force_model="cone")
    tilt = 0.0 if args.force_model == "normal" else np.radians(20.0)
    print(f"estimate(): {args.n} MuJoCo contacts per row, {np.degrees(tilt):.0f} deg off the "
          f"normal, 20 N; update(): {args.tracks} tracks x {args.steps} steps, the arm "
          f"{'still' if args.static_arm else 'moving'}; "
          f"force_model={args.force_model!r}, other options default")
    print(f"{'robot':8s} {'links':9s} {'noise':5s} | {'estimate ms':>11s} {'p95':>6s} "
          f"{'global':>6s} | {'update ms':>9s} {'p95':>6s} {'local':>6s} {'agree':>6s}")
    for name in args.robots.split(","):
        robot = RobotModel.from_mjcf(ROBOTS[name])
        twin = RobotModel.from_mjcf(ROBOTS[name])
        # The dense scan is of the normal model's profile: the cone model is checked against
        # its own brute force in tests/test_cone.py instead.
        brute = not args.no_brute and args.force_model == "normal"
        dense = ContactEstimator(twin, grid_spacing=1e-4) if brute else None
        sets = [("all", None)] + ([("4-7", (4, 5, 6, 7))] if robot.nv >= 7 else [])
        for label, links in sets:
            contacts = make_contacts(name, args.n, args.seed, links, tilt)
            for snr in (None, 20.0):
                rng = np.random.default_rng(args.seed + 1)
                t_e, share = time_estimates(robot, contacts, snr, rng, opts, dense)
                t_u, loc, agree = time_tracks(robot, twin, contacts[: args.tracks], snr, rng,
                                              opts, args.steps, args.static_arm)
                print(f"{name:8s} {label:9s} {'clean' if snr is None else '20 dB':5s} | "
                      f"{np.median(t_e):11.3f} {np.percentile(t_e, 95):6.3f} {100 * share:5.1f}% "
                      f"| {np.median(t_u):9.3f} {np.percentile(t_u, 95):6.3f} {100 * loc:5.1f}% "
                      f"{100 * agree:5.1f}%")


if __name__ == "__main__":
    main()
