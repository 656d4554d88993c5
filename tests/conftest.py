"""Shared test helpers: an independent ground truth from MuJoCo, and tolerance checks."""

from __future__ import annotations

import os
import random
import threading
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pytest

from testsupport.chromium import CHROMIUM as CHROMIUM  # (one definition)
from testsupport.chromium import MISSING as CHROMIUM_MISSING
from testsupport.chromium import usable as chromium_usable

REPO = Path(__file__).resolve().parents[1]
LWR7 = REPO / "assets" / "lwr7" / "lwr7.xml"
PLANAR4 = REPO / "assets" / "planar4" / "planar4.xml"
PANDA = REPO / "assets" / "panda" / "panda.xml"
CYLINDRICAL = (int(mujoco.mjtGeom.mjGEOM_CYLINDER), int(mujoco.mjtGeom.mjGEOM_CAPSULE))


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    """Tests marked `browser` need a real Chromium: skipped where it is missing (pytest's -ra
    summary then gives the reason once), or failed when TORQUE_CONTACT_REQUIRE_BROWSER=1
    (CI), so that a machine without it cannot pass them silently."""
    if item.get_closest_marker("browser") is None or chromium_usable():
        return
    if os.environ.get("TORQUE_CONTACT_REQUIRE_BROWSER") == "1":
        pytest.fail(CHROMIUM_MISSING + " (TORQUE_CONTACT_REQUIRE_BROWSER=1)", pytrace=False)
    pytest.skip(CHROMIUM_MISSING)


def assert_close(actual, expected, atol, what=""):
    """np.testing-style check that also rejects NaN/inf in `actual`."""
    actual = np.asarray(actual, dtype=float)
    assert np.all(np.isfinite(actual)), f"{what}: non-finite values {actual}"
    err = np.max(np.abs(actual - np.asarray(expected, dtype=float)))
    assert err <= atol, f"{what}: max error {err:.3e} > {atol:.1e}"


@dataclass(frozen=True)
class TrueContact:
    body: str
    geom: str
    t: float  # [m] offset along the geom axis from its base end
    axis_point: np.ndarray  # [m] (3,)
    surface_point: np.ndarray  # [m] (3,)
    force: np.ndarray  # [N] (3,) on the robot
    tau: np.ndarray  # [N m] (nv,) J^T F from mj_applyFT


class MujocoTruth:
    """Ground truth made by MuJoCo alone: geom frames from mj_kinematics, torques from
    mj_applyFT. Shares no code with the estimator."""

    def __init__(self, path: Path):
        self.m = mujoco.MjModel.from_xml_path(str(path))
        self.d = mujoco.MjData(self.m)
        self.cyl = [
            g for g in range(self.m.ngeom)
            if int(self.m.geom_type[g]) in CYLINDRICAL
            and self.m.body_jntnum[self.m.geom_bodyid[g]] > 0
        ]

    def geom_name(self, g):
        return mujoco.mj_id2name(self.m, mujoco.mjtObj.mjOBJ_GEOM, g)

    def contact(self, q, g: int, frac: float, phi: float, f: float, radial=None,
                direction=None) -> TrueContact:
        """A force of f [N] on geom g at fraction frac of its axis, entering the surface where
        the inward normal is u = cos(phi) x + sin(phi) y (or the unit vector `radial`): along
        u, or along the unit vector `direction` if given (a push off the normal)."""
        m, d = self.m, self.d
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        R = d.geom_xmat[g].reshape(3, 3)
        radius, half = m.geom_size[g][0], m.geom_size[g][1]
        t = frac * 2 * half
        axis = d.geom_xpos[g] + (t - half) * R[:, 2]
        u = radial if radial is not None else np.cos(phi) * R[:, 0] + np.sin(phi) * R[:, 1]
        surface = axis - radius * u
        F = f * (u if direction is None else np.asarray(direction, dtype=float))
        qfrc = np.zeros(m.nv)
        body = m.geom_bodyid[g]
        mujoco.mj_applyFT(m, d, F, np.zeros(3), surface, body, qfrc)
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body)
        return TrueContact(name, self.geom_name(g), t, axis, surface, F, qfrc.copy())

    def exact_rivals(self, q, tau, step: float = 2e-4, rel: float = 1e-6):
        """Every place on the cylinder axes where a force through the axis (any direction
        across it) makes tau exactly: per geom, the linear least squares of tau over the two
        force components on a dense axis grid (the point Jacobian is affine along the axis,
        so two mj_jac calls per geom give it), each grid minimum refined by a bounded scalar
        minimization. Returns [(geom, t [m], axis point (3,) [m], relative residual)] with
        |tau - J^T F| / |tau| <= rel."""
        from scipy.optimize import minimize_scalar

        m, d = self.m, self.d
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        tau = np.asarray(tau, dtype=float)
        out = []
        for g in self.cyl:
            R = d.geom_xmat[g].reshape(3, 3)
            half = m.geom_size[g][1]
            base = d.geom_xpos[g] - half * R[:, 2]
            J = []
            for t in (0.0, 2 * half):
                jacp = np.zeros((3, m.nv))
                mujoco.mj_jac(m, d, jacp, None, base + t * R[:, 2], m.geom_bodyid[g])
                J.append(jacp.T @ R[:, :2])  # (nv, 2) torque per unit force along x, y

            def resids(t, J=J, half=half):
                A = J[0] + (np.atleast_1d(t)[:, None, None] / (2 * half)) * (J[1] - J[0])
                w = np.linalg.pinv(A, rcond=1e-12) @ tau  # (K, 2)
                res = np.einsum("kij,kj->ki", A, w) - tau
                return np.linalg.norm(res, axis=1) / np.linalg.norm(tau)

            def resid(t, resids=resids):
                return float(resids(t)[0])

            ts = np.linspace(0.0, 2 * half, max(3, int(2 * half / step) + 1))
            r = resids(ts)
            for i in np.flatnonzero((r <= np.roll(r, 1)) & (r <= np.roll(r, -1)) & (r < 1e-2)):
                if r[i] <= rel:  # exact on the grid already (a flat valley has many)
                    out.append((g, float(ts[i]), base + ts[i] * R[:, 2], float(r[i])))
                    continue
                lo, hi = ts[max(i - 1, 0)], ts[min(i + 1, len(ts) - 1)]
                res = minimize_scalar(resid, bounds=(lo, hi), method="bounded",
                                      options={"xatol": 1e-9})
                t, rr = (res.x, res.fun) if res.fun < r[i] else (ts[i], r[i])
                if rr <= rel:
                    out.append((g, float(t), base + t * R[:, 2], float(rr)))
        return out

    def random_q(self, rng, shrink=0.8):
        lo, hi = self.m.jnt_range[:, 0], self.m.jnt_range[:, 1]
        mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
        return mid + shrink * half * rng.uniform(-1, 1, self.m.nq)


LOOPBACK_DDS = (  # as in shared/reference/live-dds.md: 127.0.0.1 only, no multicast
    '<General><Interfaces><NetworkInterface address="127.0.0.1"/></Interfaces>'
    "<AllowMulticast>false</AllowMulticast></General>"
    '<Discovery><Peers><Peer address="127.0.0.1"/></Peers>'
    "<ParticipantIndex>auto</ParticipantIndex></Discovery>"
)


@pytest.fixture
def domain(monkeypatch) -> int:
    """A DDS domain of the test's own, on loopback only (for this process and its children:
    every DDS participant a test starts uses LOOPBACK_DDS)."""
    monkeypatch.setenv("CYCLONEDDS_URI", LOOPBACK_DDS)
    monkeypatch.delenv("ROS_DOMAIN_ID", raising=False)
    return random.SystemRandom().randrange(1, 230)


@pytest.fixture(scope="session")
def touches():
    """The bundled Franka touches (app.franka.data.load_touches), or the test skipped
    saying why when the extract is not there. A module may define its own (another path)."""
    from app.franka.data import FrankaDataError, load_touches

    try:
        return load_touches()
    except FrankaDataError as exc:
        pytest.skip(f"Franka extract not available: {exc}")


@pytest.fixture
def running():
    """Start apps whose loop runs in a thread; stop them all afterwards."""
    apps = []

    def start(**kwargs):
        from app.live.server import ContactApp  # viser only where an app test runs

        app = ContactApp("lwr7", port=0, seed=0, **kwargs)
        th = threading.Thread(target=app.run, daemon=True)
        th.start()
        apps.append((app, th))
        return app

    yield start
    for app, th in apps:
        app.stop()
        th.join(5)
        app.close()


@pytest.fixture(scope="module")
def browser():
    """One headless Chromium per test module (testsupport.chromium.launch: Debian's binary)."""
    from playwright.sync_api import sync_playwright

    from testsupport.chromium import launch

    with sync_playwright() as p:
        b = launch(p)
        yield b
        b.close()


@pytest.fixture(scope="session")
def lwr7_truth():
    return MujocoTruth(LWR7)


@pytest.fixture(scope="session")
def planar4_truth():
    return MujocoTruth(PLANAR4)


@pytest.fixture(scope="session")
def panda_truth():
    return MujocoTruth(PANDA)


def angle_deg(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    c = a @ b / (np.linalg.norm(a) * np.linalg.norm(b))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def snr_noise(tau, snr_db, rng):
    """White noise at an SNR in dB: sigma = rms(tau) / 10^(dB/20) (MATLAB awgn 'measured')."""
    sigma = np.sqrt(np.mean(tau**2)) / 10 ** (snr_db / 20)
    return tau + rng.normal(0.0, sigma, tau.shape), sigma
