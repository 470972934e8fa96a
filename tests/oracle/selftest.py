"""Internal consistency checks of the oracle (independent of any reference data).

Run: python3 selftest.py   (prints one line per check, exits 1 on a failure)
"""

import math
import sys

import numpy as np
from scipy.integrate import quad

import oracle
from oracle import Dual, ClosedLoop

WAYPOINTS = "2.5 0; 0.8 2.1; -1.9 1.7; -2.4 -0.6; -0.5 -2.3; 1.9 -1.6"
PATHS = {
    "circle": {"path.kind": "circle", "path.radius": 2.5, "controller.R": 2.0},
    "rhombus_fillet": {"path.kind": "rhombus", "path.fillet": 0.5, "controller.R": 0.45},
    "spline": {"path.kind": "spline", "path.waypoints": WAYPOINTS, "controller.R": 0.5},
    "line": {"path.kind": "line"},
}
FAILED = []


def report(name, value, limit):
    ok = value <= limit
    print(f"{'ok  ' if ok else 'FAIL'} {name}: {value:.3e} (limit {limit:.0e})")
    if not ok:
        FAILED.append(name)


def check_spline_arc_length():
    path = oracle.make_spline(WAYPOINTS)
    worst = 0.0
    for pc in path.pieces:
        exact, _ = quad(lambda w: float(pc.speed(w)), 0.0, pc.h, epsabs=0.0, epsrel=1e-13, limit=200)
        worst = max(worst, abs(exact - pc.length))
        half, _ = quad(lambda w: float(pc.speed(w)), 0.0, 0.37 * pc.h, epsabs=0.0, epsrel=1e-13, limit=200)
        worst = max(worst, abs(half - pc.arc_length(0.37 * pc.h)))
    report("spline arc length vs adaptive quadrature", worst, 1e-13)
    # s -> w -> s round trip
    rt = 0.0
    for pc in path.pieces:
        for f in (0.0, 0.3, 0.77, 1.0):
            s = pc.s_a + f * pc.length
            rt = max(rt, abs(pc.s_of_w(pc.w_of_s(s)) - s))
    report("spline s(w(s)) round trip", rt, 1e-14)


def check_path_continuity():
    for name in ("rhombus_fillet", "spline"):
        path = oracle.make_path(oracle.make_params(PATHS[name]))
        worst = 0.0
        for i, pc in enumerate(path.pieces):
            nxt = path.neighbour((i, 0), +1)
            (P1, g1, _, _) = path.frame(pc.s_b, (i, 0))
            (P2, g2, _, _) = path.frame(pc.s_b, nxt)
            worst = max(worst, math.hypot(P1[0] - P2[0], P1[1] - P2[1]),
                        abs(oracle.wrap_float(g1 - g2)))
        report(f"{name}: position and tangent continuous at piece joints", worst, 1e-12)
    # Spline: kappa continuous (C2), kappa' jumps.
    path = oracle.make_spline(WAYPOINTS)
    kj = 0.0
    for i, pc in enumerate(path.pieces):
        k1 = path.frame(pc.s_b, (i, 0))[2]
        k2 = path.frame(pc.s_b, path.neighbour((i, 0), 1))[2]
        kj = max(kj, abs(k1 - k2))
    report("spline curvature continuous at waypoints", kj, 1e-9)
    # Curvature = d gamma / ds and kappa' = d kappa / ds by AD through w(s).
    worst = 0.0
    for pc in path.pieces:
        s = Dual(pc.s_a + 0.4 * pc.length, 1.0)
        _, g, k, dk = pc.frame(s)
        worst = max(worst, abs(g.d - k.v), abs(k.d - dk.v))
    report("spline d(gamma)/ds = kappa, d(kappa)/ds = kappa'", worst, 1e-10)


def random_state(cl, rng, t=0.0, soft=True):
    """A state near the path (or near kanayama's reference point)."""
    path = cl.path
    s_r = cl.p["controller.v_star"] * t
    L = path.length or 10.0
    s = s_r + rng.uniform(-0.1, 0.1) if cl.law == "kanayama" else rng.uniform(0, L)
    br = path.locate(s)
    (Px, Py), g, _, _ = path.frame(s, br)
    d, a = rng.uniform(-0.15, 0.15), rng.uniform(-0.3, 0.3)
    x1, x2 = Px - d * math.sin(g), Py + d * math.cos(g)
    th = g + a - math.pi / 2
    vs = cl.p["controller.v_star"]
    y = np.array([x1, x2, th, 0.3, -0.2, vs * rng.uniform(0.8, 1.2), rng.uniform(-0.03, 0.03),
                  *(rng.uniform(-1e-3, 1e-3, 3) if soft else np.zeros(3))])
    return y


def locked_command(cl, y, t):
    """Unsaturated-or-saturated command with everything locked (branch, piece)."""
    vc, _, _, _ = cl.command(y[:5], t)
    return vc


def check_time_derivatives():
    """d/dt v_c by AD against 4th-order central differences along the motion
    (q' actual, plus the explicit time for kanayama), branch locked."""
    rng = np.random.default_rng(7)
    for law in ("pena2014", "samson", "kanayama"):
        for pname, keys in PATHS.items():
            if law == "kanayama" and pname == "line":
                continue
            worst = 0.0
            for trial in range(6):
                k = dict(keys, **{"controller.law": law, "contact.eps": 1e-3, "controller.v_star": 0.05})
                cl = ClosedLoop(k)
                t = rng.uniform(0, 60) if law == "kanayama" else 0.0
                y = random_state(cl, rng, t)
                cl.branch, cl.anchor = cl.path.project(y[0], y[1], 0.0, None, 1e9)
                if cl.path.closed:
                    cl.anchor = cl.path.locked(y[0], y[1], cl.branch, None)[0]
                cl.ref_branch = cl.path.locate(cl.p["controller.v_star"] * t)
                u, vc, dvc, qd, mu, raw, sat = cl.controls(t, y)
                if sat[0] or sat[1]:
                    continue
                h = 1e-3
                f = lambda k_: locked_command(cl, np.concatenate([y[:5] + k_ * h * qd, y[5:]]), t + k_ * h)
                fd = (-f(2) + 8 * f(1) - 8 * f(-1) + f(-2)) / (12 * h)
                worst = max(worst, float(np.max(np.abs(fd - dvc) / np.maximum(np.abs(dvc), 1e-4))))
            report(f"{law}/{pname}: AD d/dt v_c vs finite differences (rel)", worst, 1e-7)


def check_pena_gradient():
    p = oracle.make_params({"controller.R": 0.5, "controller.xi": 0.002, "controller.v_star": 0.05})
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(20):
        d, a, k, dk, ddk = rng.uniform(-0.2, 0.2), rng.uniform(-0.5, 0.5), rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1)
        _, _, (hs, hd, ha), _ = oracle.pena_h(d, a, k, dk, p)
        # s enters through kappa(s) = k + dk (s - s0) + ...: d/ds by AD on kappa.
        hsd = oracle.pena_h(d, a, Dual(k, dk), dk, p)[1].d
        hdd = oracle.pena_h(Dual(d, 1.0), a, k, dk, p)[1].d
        had = oracle.pena_h(d, Dual(a, 1.0), k, dk, p)[1].d
        worst = max(worst, abs(hs - hsd), abs(hd - hdd), abs(ha - had))
    report("pena2014: hand gradient of h vs AD", worst, 1e-12)


def check_lemma1_identity():
    """In the rigid kinematic loop, d/dt e3 = eta2 (MODEL 5: w2 = v* Lg1h + w Lg2h)."""
    rng = np.random.default_rng(5)
    worst = 0.0
    for pname in ("circle", "rhombus_fillet", "spline"):
        k = dict(PATHS[pname], **{"controller.v_star": 0.05, "controller.xi": 0.0})
        cl = ClosedLoop(k)
        for _ in range(4):
            y = random_state(cl, rng, soft=False)
            cl.branch, cl.anchor = cl.path.project(y[0], y[1], 0.0, None, 1e9)
            cl.anchor = cl.path.locked(y[0], y[1], cl.branch, None)[0]
            vc = cl.command(y[:5], 0.0)[0]
            qd = cl.robot.S(y[2]) @ vc
            x1, x2, th = Dual(y[0], qd[0]), Dual(y[1], qd[1]), Dual(y[2], qd[2])
            s, d, al, ka, dk = cl.projection(x1, x2, th)
            e2, e3, _, _ = oracle.pena_h(d, al, ka, dk, cl.p)
            vs, k3 = cl.p["controller.v_star"], cl.p["controller.k3"]
            eta2 = -k3 * e3.v * vs - e2.v * vs           # xi = 0
            worst = max(worst, abs(e3.d - eta2), abs(s.d - vs))
    report("pena2014 kinematic loop: de3/dt = eta2 and ds/dt = v*", worst, 1e-12)


def check_sharp_rhombus():
    path = oracle.make_rhombus(6.28, 6.28, 0.0)
    V1 = (0.0, 3.14)
    # Outer wedge beyond V1: nearest point is the vertex, d = -|p - V|.
    p = (0.05, 3.25)
    br, anchor = path.project(p[0], p[1], 2.2, (0, 0), 1.0)
    s, d, g, k, dk = path.locked(p[0], p[1], br, anchor)
    err = abs(d + math.hypot(p[0] - V1[0], p[1] - V1[1])) + abs(k)
    nearest_vertex = path.pieces[br[0]].kind == "vertex"
    # Inside the corner: nearest side changes at the bisector (x = 0 line).
    b1, _ = path.project(0.01, 2.9, 2.2, (0, 0), 1.0)
    b2, _ = path.project(-0.01, 2.9, 2.2, (0, 0), 1.0)
    ok = nearest_vertex and b1 == (0, 0) and b2 == (2, 0)
    report("sharp rhombus: vertex wedge d = -|p-V|, bisector switch", err + (0 if ok else 1), 1e-14)


def check_plant():
    cl = ClosedLoop({"contact.eps": 1e-3, "path.kind": "circle"})
    r = cl.robot
    th = 0.7
    report("A^T S = 0", float(np.max(np.abs(r.A(th).T @ r.S(th)))), 1e-15)
    # u = 0: kinetic energy 1/2 q'^T M q' does not increase.
    rng = np.random.default_rng(1)
    worst = -1.0
    for _ in range(20):
        v = rng.uniform(-0.1, 0.1, 2)
        mu = rng.uniform(-1e-2, 1e-2, 3)
        th = rng.uniform(-3, 3)
        S, A = r.S(th), r.A(th)
        vdot, mudot = r.accelerations(th, v, mu, np.zeros(2))
        qd = S @ v + r.eps * A @ mu
        qdd = r.dS(th) * qd[2] @ v + S @ vdot + r.eps * (r.dA(th) * qd[2] @ mu + A @ mudot)
        worst = max(worst, float(qd @ r.M @ qdd))
    report("u = 0: d/dt kinetic energy <= 0 (max value)", max(worst, 0.0), 0.0)


if __name__ == "__main__":
    check_spline_arc_length()
    check_path_continuity()
    check_pena_gradient()
    check_lemma1_identity()
    check_time_derivatives()
    check_sharp_rhombus()
    check_plant()
    print("FAILED: " + ", ".join(FAILED) if FAILED else "all checks passed")
    sys.exit(1 if FAILED else 0)
