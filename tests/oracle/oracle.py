"""Independent reference implementation (test oracle) of slipbench's model.

Everything here follows docs/MODEL.md (cited as "MODEL n") and the study keys
of docs/INTERFACE.md; it shares no code with the C++ implementation.

Layers, bottom up:

* ``Dual``            forward-mode automatic differentiation (one direction).
* ``Robot``           S(theta), A(theta), the pseudo-slip plant (MODEL 1-3)
                      with the friction-limited contact laws (MODEL 3b) and
                      the controller's model M-hat (MODEL 6b).
* paths               circle, rhombus (fillet >= 0, sharp vertices), explicit
                      periodic cubic spline re-parameterised by arc length,
                      line (MODEL 4); each path is a list of *pieces* (segment,
                      arc, vertex, spline knot interval), every piece smoothly
                      extendable beyond its ends.
* projection          the rules of MODEL 4 (warm start, 1 m window, nearest,
                      tie keeps the branch, global fall-back, unwrapped s).
* laws                ``pena2014`` (MODEL 5), ``samson``, ``kanayama`` (MODEL 5b).
* ``ClosedLoop``      saturation, computed torque with d/dt v_c by forward AD
                      along the actual motion (MODEL 6), the plant right-hand
                      side, and ``simulate``: scipy's Radau, restarted at
                      every branch switch of the projection (located as an
                      event) and, for kanayama, at the scheduled times where
                      the reference crosses a piece start (MODEL 5b, 6a).
                      With controller.rate set: sampled-data control with
                      held torques, delay and measurement noise, restarted
                      at every sample time (MODEL 6c).
* metrics             the docs/INTERFACE.md run metrics on the output grid.

The code favours plainness over speed: it is a test oracle.
"""

import math

import numpy as np
from scipy.integrate import Radau
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

PI = math.pi
TWO_PI = 2.0 * math.pi
# rho = W0(1/e) solves rho = exp(-(rho + 1)) (MODEL 5, Lemma 1).
RHO_LEMMA1 = 0.2784645427610738


# =========================================================================
# Forward-mode automatic differentiation
# =========================================================================
class Dual:
    """A number v + d*eps with eps^2 = 0 (one derivative direction)."""

    __slots__ = ("v", "d")

    def __init__(self, v, d=0.0):
        self.v = v
        self.d = d

    def __add__(self, o):
        if isinstance(o, Dual):
            return Dual(self.v + o.v, self.d + o.d)
        return Dual(self.v + o, self.d)

    __radd__ = __add__

    def __sub__(self, o):
        if isinstance(o, Dual):
            return Dual(self.v - o.v, self.d - o.d)
        return Dual(self.v - o, self.d)

    def __rsub__(self, o):
        return Dual(o - self.v, -self.d)

    def __mul__(self, o):
        if isinstance(o, Dual):
            return Dual(self.v * o.v, self.d * o.v + self.v * o.d)
        return Dual(self.v * o, self.d * o)

    __rmul__ = __mul__

    def __truediv__(self, o):
        if isinstance(o, Dual):
            return Dual(self.v / o.v, (self.d * o.v - self.v * o.d) / (o.v * o.v))
        return Dual(self.v / o, self.d / o)

    def __rtruediv__(self, o):
        return Dual(o / self.v, -o * self.d / (self.v * self.v))

    def __neg__(self):
        return Dual(-self.v, -self.d)

    def __pow__(self, n):
        if not isinstance(n, int):
            raise TypeError("Dual ** only for integer exponents")
        return Dual(self.v ** n, n * self.v ** (n - 1) * self.d)

    def __repr__(self):
        return f"Dual({self.v!r}, {self.d!r})"


def val(x):
    """The value part of a Dual, or x itself."""
    return x.v if isinstance(x, Dual) else x


def der(x):
    """The derivative part of a Dual (0 for a plain number)."""
    return x.d if isinstance(x, Dual) else 0.0


def sin(x):
    if isinstance(x, Dual):
        return Dual(math.sin(x.v), math.cos(x.v) * x.d)
    return math.sin(x)


def cos(x):
    if isinstance(x, Dual):
        return Dual(math.cos(x.v), -math.sin(x.v) * x.d)
    return math.cos(x)


def tan(x):
    if isinstance(x, Dual):
        t = math.tan(x.v)
        return Dual(t, (1.0 + t * t) * x.d)
    return math.tan(x)


def tanh(x):
    if isinstance(x, Dual):
        t = math.tanh(x.v)
        return Dual(t, (1.0 - t * t) * x.d)
    return math.tanh(x)


def sqrt(x):
    if isinstance(x, Dual):
        r = math.sqrt(x.v)
        return Dual(r, 0.5 * x.d / r)
    return math.sqrt(x)


def atan2(y, x):
    value = math.atan2(val(y), val(x))
    if isinstance(y, Dual) or isinstance(x, Dual):
        xv, yv = val(x), val(y)
        return Dual(value, (xv * der(y) - yv * der(x)) / (xv * xv + yv * yv))
    return value


def sinc(x):
    """sin(x)/x with sinc(0) = 1 and derivative 0 at 0 (MODEL 5b)."""
    xv = val(x)
    if abs(xv) < 1e-2:
        x2 = xv * xv
        value = 1.0 - x2 / 6.0 + x2 * x2 / 120.0 - x2 * x2 * x2 / 5040.0
        slope = xv * (-1.0 / 3.0 + x2 / 30.0 - x2 * x2 / 840.0)
    else:
        value = math.sin(xv) / xv
        slope = (xv * math.cos(xv) - math.sin(xv)) / (xv * xv)
    if isinstance(x, Dual):
        return Dual(value, slope * x.d)
    return value


def wrap(x):
    """Map an angle to [-pi, pi) (the shift does not change derivatives)."""
    shift = TWO_PI * math.floor((val(x) + PI) / TWO_PI)
    return x - shift


def wrap_float(x):
    return x - TWO_PI * math.floor((x + PI) / TWO_PI)


# =========================================================================
# Study keys (docs/INTERFACE.md)
# =========================================================================
DEFAULTS = {
    "robot.m": 1000.0, "robot.Ic": 500.0, "robot.Iw": 1.6,
    "robot.b": 1.0, "robot.r": 0.35, "robot.L": 1.0,
    "contact.eps": 0.0, "contact.D0": 1.0, "contact.G0": 1.0,
    "contact.D": None, "contact.G": None, "contact.delta": 1e-3,
    "controller.v_star": 0.0234, "controller.k2": 1.0, "controller.k3": 1.0,
    "controller.delta1": 0.01, "controller.R": 1e5, "controller.xi": 1e-3,
    "controller.kv": 1.0, "controller.vn_max": None, "controller.omega_max": 2.0,
    "controller.rho_uses_slip": True, "controller.law": "pena2014",
    "controller.k_d": 1.0, "controller.k_alpha": 2.0,
    "controller.k_x": 1.0, "controller.k_y": 1.0, "controller.k_psi": 2.0,
    "path.kind": "rhombus", "path.diag1": 6.28, "path.diag2": 6.28,
    "path.fillet": 0.0, "path.radius": 3.0, "path.waypoints": None,
    "initial.d0": 0.0, "initial.alpha0": 0.0,
    "sim.t_end": 60.0, "sim.laps": 0.0, "sim.rtol": 1e-6, "sim.atol": 1e-9,
    "sim.output_dt": 0.1, "sim.max_steps": 2000000, "sim.ult_fraction": 0.5,
    "sim.d_limit": 5.0, "sim.corner_window": 1.0, "sim.projection_window": 1.0,
    # MODEL 3b: friction-limited contact.
    "contact.model": "linear", "contact.mu": 1.0, "contact.C": 1.9, "contact.axle_load": 1.0,
    # MODEL 6b: the controller's model (None: the robot's true value).
    "controller.m_hat": None, "controller.Ic_hat": None, "controller.Iw_hat": None,
    # MODEL 6c: sampled-data control (rate None: continuous), delay, sensor noise.
    "controller.rate": None, "controller.delay": 0,
    "sensor.position_sigma": 0.0, "sensor.heading_sigma": 0.0,
}

_STRING_KEYS = {"controller.law", "path.kind", "path.waypoints", "contact.model"}
G_ACCEL = 9.81                     # m/s^2 (MODEL 3b)
CONTACT_MODELS = ("linear", "tanh", "magic")


def make_params(keys):
    """Study keys ('section.key' -> value) merged over the defaults."""
    p = dict(DEFAULTS)
    for k, v in keys.items():
        if k not in DEFAULTS:
            raise KeyError(f"unknown study key {k}")
        if k == "controller.rho_uses_slip":
            v = v if isinstance(v, bool) else str(v).lower() == "true"
        elif k == "controller.delay":
            v = float(v)
            if v != math.floor(v) or v < 0:
                raise ValueError(f"controller.delay = {v}: expected an integer >= 0 (MODEL 6c)")
            v = int(v)
        elif k not in _STRING_KEYS and v is not None:
            v = float(v)
        p[k] = v
    # MODEL 3b: the contact law and its parameters.
    if p["contact.model"] not in CONTACT_MODELS:
        raise ValueError(f"contact.model = {p['contact.model']}: expected one of {CONTACT_MODELS}")
    if not p["contact.mu"] > 0:
        raise ValueError("contact.mu must be > 0 (MODEL 3b)")
    if not 1.0 < p["contact.C"] <= 2.0:
        raise ValueError("contact.C must be in (1, 2] (MODEL 3b)")
    if not 0.0 < p["contact.axle_load"] <= 1.0:
        raise ValueError("contact.axle_load must be in (0, 1] (MODEL 3b)")
    # MODEL 6b: unset hats are the robot's true values.
    for hat, true in (("controller.m_hat", "robot.m"), ("controller.Ic_hat", "robot.Ic"),
                      ("controller.Iw_hat", "robot.Iw")):
        if p[hat] is None:
            p[hat] = p[true]
        elif not p[hat] > 0:
            raise ValueError(f"{hat} must be > 0 (MODEL 6b)")
    # MODEL 6c: sampled-data control. sensor.* and controller.delay without
    # controller.rate are refused (read literally: given at all, whatever the value).
    if p["controller.rate"] is None:
        given = [k for k in ("controller.delay", "sensor.position_sigma", "sensor.heading_sigma") if k in keys]
        if given:
            raise ValueError(f"{', '.join(given)} without controller.rate (MODEL 6c: continuous "
                             "white noise is not an ODE)")
    elif not p["controller.rate"] > 0:
        raise ValueError("controller.rate must be > 0 (MODEL 6c)")
    if not (p["sensor.position_sigma"] >= 0 and p["sensor.heading_sigma"] >= 0):
        raise ValueError("sensor sigmas must be >= 0 (MODEL 6c)")
    if p["controller.vn_max"] is None:
        p["controller.vn_max"] = 5.0 * p["controller.v_star"]
    # (D, G) instead of (eps, D0, G0): eps = min(1/D, 1/G), D0 = eps D (MODEL 3).
    if p["contact.D"] is not None or p["contact.G"] is not None:
        D, G = p["contact.D"], p["contact.G"]
        eps = min(1.0 / D, 1.0 / G)
        p["contact.eps"], p["contact.D0"], p["contact.G0"] = eps, eps * D, eps * G
    if p["contact.model"] != "linear" and p["contact.eps"] == 0.0:
        # MODEL 3b: the rigid limit of a friction-limited contact is not this model.
        raise ValueError(f"contact.eps = 0 with contact.model = {p['contact.model']} is refused (MODEL 3b)")
    return p


def contact_law(x, model, Fmax, C):
    """F = law(x) componentwise (MODEL 3b); x = K0 A^T A mu / (delta + V_w), the
    force magnitude (N) that the linear law (10) would give."""
    if model == "linear":
        return -x
    if model == "tanh":
        return -Fmax * np.tanh(x / Fmax)
    # Pacejka's Magic Formula with E = 0, D = F_max, B = 1/(C F_max).
    return -Fmax * np.sin(C * np.arctan(x / (C * Fmax)))


def magic_peak(C):
    """x / F_max at the peak of the magic law: C tan(pi / (2C)) (MODEL 3b)."""
    return C * math.tan(PI / (2.0 * C))


# =========================================================================
# Robot and plant (MODEL 1-3)
# =========================================================================
class Robot:
    """The differential-drive robot: constraint matrices and the plant."""

    def __init__(self, p):
        self.m, self.Ic, self.Iw = p["robot.m"], p["robot.Ic"], p["robot.Iw"]
        self.b, self.r, self.L = p["robot.b"], p["robot.r"], p["robot.L"]
        self.eps = p["contact.eps"]
        self.K0 = np.diag([p["contact.D0"], p["contact.G0"], p["contact.G0"]])
        self.delta = p["contact.delta"]
        self.M = np.diag([self.m, self.m, self.Ic, self.Iw, self.Iw])
        self.Minv = np.diag(1.0 / np.diag(self.M))
        self.B = np.vstack([np.zeros((3, 2)), np.eye(2)])
        # MODEL 6b: the controller's belief M-hat (used only in (30)).
        mh, ich, iwh = p["controller.m_hat"], p["controller.Ic_hat"], p["controller.Iw_hat"]
        self.Mhat = np.diag([mh, mh, ich, iwh, iwh])
        # MODEL 3b: F_max = mu_f W (1, 1/2, 1/2), W = lambda m g (true mass).
        self.contact_model = p["contact.model"]
        self.C = p["contact.C"]
        W = p["contact.axle_load"] * self.m * G_ACCEL
        self.Fmax = p["contact.mu"] * W * np.array([1.0, 0.5, 0.5])

    def S(self, th):
        b, r = self.b, self.r
        s, c = math.sin(th), math.cos(th)
        return np.array([[-s, 0.0], [c, 0.0], [0.0, 1.0],
                         [-1.0 / r, -b / r], [1.0 / r, -b / r]])

    def dS(self, th):
        """dS/dtheta."""
        s, c = math.sin(th), math.cos(th)
        return np.array([[-c, 0.0], [-s, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])

    def A(self, th):
        b, r = self.b, self.r
        s, c = math.sin(th), math.cos(th)
        return np.array([[c, -s, s], [s, c, -c], [0.0, b, b],
                         [0.0, r, 0.0], [0.0, 0.0, r]])

    def dA(self, th):
        """dA/dtheta."""
        s, c = math.sin(th), math.cos(th)
        z = [0.0, 0.0, 0.0]
        return np.array([[-s, -c, c], [c, -s, s], z, z, z])

    def qdot(self, th, v, mu):
        """q' = S v + eps A mu (MODEL 2)."""
        qd = self.S(th) @ v
        if self.eps > 0.0:
            qd = qd + self.eps * (self.A(th) @ mu)
        return qd

    def computed_torque(self, th, v, rho):
        """u = (S^T B)^-1 [S^T M^ S rho + S^T M^ Sdot v], Sdot with theta' = omega (MODEL 6);
        M^ = M-hat, the controller's model, in both occurrences (MODEL 6b)."""
        S = self.S(th)
        Sdot = self.dS(th) * v[1]
        rhs = S.T @ self.Mhat @ S @ rho + S.T @ self.Mhat @ Sdot @ v
        return np.linalg.solve(S.T @ self.B, rhs)

    def _contact_force(self, A, mu, qd):
        Vw = math.sqrt(qd[0] ** 2 + qd[1] ** 2 + qd[2] ** 2)
        if self.contact_model == "linear":
            return -(self.K0 @ (A.T @ A) @ mu) / (self.delta + Vw)
        # MODEL 3b: x = K0 A^T A mu / (delta + V_w) (N), F_i = -law(x_i).
        x = (self.K0 @ (A.T @ A) @ mu) / (self.delta + Vw)
        return contact_law(x, self.contact_model, self.Fmax, self.C)

    def contact_terms(self, th, v, mu):
        """(x, F) of MODEL 3b at a state (eps > 0; at eps = 0 from mu-bar, linear law)."""
        A = self.A(th)
        qd = self.S(th) @ v + (self.eps * (A @ mu) if self.eps > 0 else 0.0)
        Vw = math.sqrt(qd[0] ** 2 + qd[1] ** 2 + qd[2] ** 2)
        x = (self.K0 @ (A.T @ A) @ mu) / (self.delta + Vw)
        return x, contact_law(x, self.contact_model, self.Fmax, self.C)

    def quasi_steady_mu(self, th, v, u):
        """mu-bar: the slip of the rigid constraint force at eps = 0 (MODEL 3)."""
        S, A = self.S(th), self.A(th)
        qd = S @ v
        Vw = math.sqrt(qd[0] ** 2 + qd[1] ** 2 + qd[2] ** 2)
        Sdot = self.dS(th) * qd[2]
        w = self.Minv @ (self.B @ u) - Sdot @ v
        AtMA = A.T @ self.Minv @ A
        x = np.linalg.solve(AtMA, A.T @ w)              # = K0 A^T A mu / (delta + Vw)
        return (self.delta + Vw) * np.linalg.solve(A.T @ A, np.linalg.solve(self.K0, x))

    def accelerations(self, th, v, mu, u):
        """(v', mu') of the plant; mu' is None for the rigid model (MODEL 3)."""
        S, A = self.S(th), self.A(th)
        if self.eps == 0.0:
            Sdot = self.dS(th) * v[1]
            StM = S.T @ self.M
            vdot = np.linalg.solve(StM @ S, S.T @ self.B @ u - StM @ Sdot @ v)
            return vdot, None
        qd = S @ v + self.eps * (A @ mu)
        thdot = qd[2]
        F = self._contact_force(A, mu, qd)
        w = (self.Minv @ (self.B @ u + A @ F) - (self.dS(th) * thdot) @ v
             - self.eps * (self.dA(th) * thdot) @ mu)
        vdot = np.linalg.solve(S.T @ S, S.T @ w)
        mudot = np.linalg.solve(A.T @ A, A.T @ w) / self.eps
        return vdot, mudot


# =========================================================================
# Path pieces (MODEL 4). Every piece can be evaluated (frame) and projected
# on (foot) beyond its ends, as its smooth continuation (MODEL 5b).
# A piece's s is its one-lap arc length; the path adds lap * length.
# =========================================================================
class Segment:
    kind = "segment"

    def __init__(self, s_a, s_b, P0, gamma, s0=None):
        self.s_a, self.s_b = s_a, s_b
        self.s0 = s_a if s0 is None else s0        # arc length of the point P0
        self.P0 = P0
        self.gamma = gamma
        self.T = (math.cos(gamma), math.sin(gamma))
        self.N = (-math.sin(gamma), math.cos(gamma))

    def frame(self, s):
        """(P, gamma, kappa, kappa') at arc length s (extended straight)."""
        ds = s - self.s0
        return (self.P0[0] + ds * self.T[0], self.P0[1] + ds * self.T[1]), self.gamma, 0.0, 0.0

    def foot(self, px, py, anchor=None):
        """(s, d, gamma, kappa, kappa') of the foot point on the extended piece."""
        rx, ry = px - self.P0[0], py - self.P0[1]
        s = self.s0 + rx * self.T[0] + ry * self.T[1]
        d = rx * self.N[0] + ry * self.N[1]
        return s, d, self.gamma, 0.0, 0.0

    def candidates(self, px, py):
        """Foot points lying on the piece itself: [(s, distance)]."""
        s, d, _, _, _ = self.foot(px, py)
        tol = 1e-12 * max(1.0, abs(s))
        if self.s_a - tol <= s <= self.s_b + tol:
            return [(min(max(s, self.s_a), self.s_b), abs(d))]
        return []

    def exit_values(self, px, py):
        s = self.foot(px, py)[0]
        return {"end": s - self.s_b, "start": s - self.s_a}


class Arc:
    """Circular arc, counter-clockwise (kappa = 1/rc > 0); with full=True a whole circle."""

    kind = "arc"

    def __init__(self, s_a, rc, center, gamma_a, beta, full=False):
        self.s_a, self.s_b = s_a, s_a + rc * beta
        self.rc, self.C, self.gamma_a, self.beta = rc, center, gamma_a, beta
        self.full = full

    def frame(self, s):
        g = self.gamma_a + (s - self.s_a) / self.rc
        return ((self.C[0] + self.rc * sin(g), self.C[1] - self.rc * cos(g)),
                g, 1.0 / self.rc, 0.0)

    def _foot_gamma(self, px, py, gamma_ref):
        # The foot's tangent angle: N(gamma) points from p towards the centre.
        phi = atan2(px - self.C[0], -(py - self.C[1]))
        return phi - TWO_PI * math.floor((val(phi) - gamma_ref + PI) / TWO_PI)

    def foot(self, px, py, anchor=None):
        """Foot on the circle; the angle is unwrapped next to the arc's middle,
        or, for a full circle, next to the anchor (last accepted s)."""
        if self.full:
            gamma_ref = self.gamma_a + ((anchor if anchor is not None else self.s_a) - self.s_a) / self.rc
        else:
            gamma_ref = self.gamma_a + 0.5 * self.beta
        g = self._foot_gamma(px, py, gamma_ref)
        s = self.s_a + self.rc * (g - self.gamma_a)
        d = self.rc - sqrt((px - self.C[0]) ** 2 + (py - self.C[1]) ** 2)
        return s, d, g, 1.0 / self.rc, 0.0

    def candidates(self, px, py):
        if math.hypot(px - self.C[0], py - self.C[1]) == 0.0:
            return []
        s, d, _, _, _ = self.foot(px, py)
        if self.full:
            s = self.s_a + (s - self.s_a) % (self.s_b - self.s_a)
            return [(s, abs(d))]
        tol = 1e-12 * max(1.0, abs(s))
        if self.s_a - tol <= s <= self.s_b + tol:
            return [(min(max(s, self.s_a), self.s_b), abs(d))]
        return []

    def exit_values(self, px, py):
        if self.full:
            return {}
        s = self.foot(px, py)[0]
        return {"end": s - self.s_b, "start": s - self.s_a}


class Vertex:
    """A sharp corner, a zero-radius arc: in its outer wedge the nearest point
    is the vertex, d = -|p - V|, gamma perpendicular to p - V, kappa = 0 (MODEL 4)."""

    kind = "vertex"

    def __init__(self, s_v, V, gamma_in, gamma_out):
        self.s_a = self.s_b = s_v
        self.V = V
        self.gamma_in, self.gamma_out = gamma_in, gamma_out
        self.T_in = (math.cos(gamma_in), math.sin(gamma_in))
        self.T_out = (math.cos(gamma_out), math.sin(gamma_out))

    def frame(self, s):
        # Only reached by a reference point exactly at the vertex: take the outgoing side.
        return self.V, self.gamma_out, 0.0, 0.0

    def foot(self, px, py, anchor=None):
        rx, ry = px - self.V[0], py - self.V[1]
        dist = sqrt(rx * rx + ry * ry)
        nx, ny = -rx / dist, -ry / dist           # N points from p to the vertex
        gamma = atan2(-nx, ny)                    # T = (N_y, -N_x)
        return self.s_a, -dist, gamma, 0.0, 0.0

    def candidates(self, px, py):
        return [(self.s_a, math.hypot(px - self.V[0], py - self.V[1]))]

    def exit_values(self, px, py):
        rx, ry = px - self.V[0], py - self.V[1]
        return {"out": rx * self.T_out[0] + ry * self.T_out[1],
                "back": rx * self.T_in[0] + ry * self.T_in[1]}


# Gauss-Legendre rule for the spline's arc length: composite, 16 sub-intervals
# of 12 nodes; speed = |r'| is analytic on each knot interval, so this is at
# machine accuracy (checked against a finer rule in selftest()).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(12)
_GL_SUB = 16


class SplinePiece:
    """One knot interval [u_a, u_b] of the periodic cubic spline (x(u), y(u)),
    in the local variable w = u - u_a, re-parameterised by arc length."""

    kind = "spline"

    def __init__(self, s_a, h, cx, cy):
        self.h = h
        self.cx, self.cy = cx, cy          # [c3, c2, c1, c0] of w^3 .. w^0
        self.s_a = s_a
        self.length = self.arc_length(h)
        self.s_b = s_a + self.length
        self.w_cache = 0.5 * h

    # --- the polynomial and its derivatives (generic in Dual) ---------------
    def r(self, w):
        cx, cy = self.cx, self.cy
        return (((cx[0] * w + cx[1]) * w + cx[2]) * w + cx[3],
                ((cy[0] * w + cy[1]) * w + cy[2]) * w + cy[3])

    def r1(self, w):
        cx, cy = self.cx, self.cy
        return ((3.0 * cx[0] * w + 2.0 * cx[1]) * w + cx[2],
                (3.0 * cy[0] * w + 2.0 * cy[1]) * w + cy[2])

    def r2(self, w):
        return (6.0 * self.cx[0] * w + 2.0 * self.cx[1], 6.0 * self.cy[0] * w + 2.0 * self.cy[1])

    def r3(self):
        return (6.0 * self.cx[0], 6.0 * self.cy[0])

    def speed(self, w):
        x1, y1 = self.r1(w)
        return sqrt(x1 * x1 + y1 * y1)

    def arc_length(self, w):
        """Integral of |r'| from 0 to w (float w, any sign)."""
        if w == 0.0:
            return 0.0
        edges = np.linspace(0.0, w, _GL_SUB + 1)
        half = 0.5 * (edges[1:] - edges[:-1])
        mid = 0.5 * (edges[1:] + edges[:-1])
        nodes = (mid[:, None] + half[:, None] * _GL_X[None, :]).ravel()
        x1 = (3.0 * self.cx[0] * nodes + 2.0 * self.cx[1]) * nodes + self.cx[2]
        y1 = (3.0 * self.cy[0] * nodes + 2.0 * self.cy[1]) * nodes + self.cy[2]
        sp = np.sqrt(x1 * x1 + y1 * y1).reshape(_GL_SUB, -1)
        return float(np.sum(half * (sp @ _GL_W)))

    def s_of_w(self, w):
        """s(w) = s_a + arc length; Dual w gets derivative |r'(w)|."""
        wv = val(w)
        s = self.s_a + self.arc_length(wv)
        if isinstance(w, Dual):
            return Dual(s, self.speed(wv) * w.d)
        return s

    def w_of_s(self, s):
        """Inverse of s_of_w by Newton; one more Newton step in Dual arithmetic
        gives the exact first derivative."""
        sv = val(s)
        w = self.h * (sv - self.s_a) / self.length
        for _ in range(100):
            step = (self.s_of_w(w) - sv) / self.speed(w)
            w -= step
            if abs(step) <= 1e-15 * max(1.0, abs(w)):
                break
        if isinstance(s, Dual):
            return Dual(w, s.d / self.speed(w))
        return w

    def geometry_at(self, w):
        """(P, gamma, kappa, dkappa/ds) at the local parameter w (generic in Dual)."""
        P = self.r(w)
        x1, y1 = self.r1(w)
        x2, y2 = self.r2(w)
        x3, y3 = self.r3()
        sp2 = x1 * x1 + y1 * y1
        sp = sqrt(sp2)
        cross = x1 * y2 - y1 * x2
        kappa = cross / (sp2 * sp)
        dkappa_du = (x1 * y3 - y1 * x3) / (sp2 * sp) - 3.0 * cross * (x1 * x2 + y1 * y2) / (sp2 * sp2 * sp)
        return P, atan2(y1, x1), kappa, dkappa_du / sp

    def frame(self, s):
        P, g, k, dk = self.geometry_at(self.w_of_s(s))
        return P, g, k, dk

    def _foot_w(self, px, py, w0):
        """Newton on f(w) = (r(w) - p).r'(w) = 0 (floats)."""
        w = w0
        for _ in range(60):
            x, y = self.r(w)
            x1, y1 = self.r1(w)
            x2, y2 = self.r2(w)
            f = (x - px) * x1 + (y - py) * y1
            fp = x1 * x1 + y1 * y1 + (x - px) * x2 + (y - py) * y2
            step = f / fp
            w -= step
            if abs(step) <= 1e-15 * max(1.0, abs(w)):
                return w
        return None

    def foot(self, px, py, anchor=None):
        pxv, pyv = val(px), val(py)
        w = self._foot_w(pxv, pyv, self.w_cache)
        if w is None:
            w = self._foot_w(pxv, pyv, 0.5 * self.h)
        self.w_cache = w
        if isinstance(px, Dual) or isinstance(py, Dual):
            # One Newton step with dual p from the converged w: exact dw.
            x, y = self.r(w)
            x1, y1 = self.r1(w)
            x2, y2 = self.r2(w)
            fp = x1 * x1 + y1 * y1 + (x - pxv) * x2 + (y - pyv) * y2
            f = (x - px) * x1 + (y - py) * y1
            w = w - f / fp
        P, g, k, dk = self.geometry_at(w)
        x1, y1 = self.r1(w)
        sp = sqrt(x1 * x1 + y1 * y1)
        d = ((px - P[0]) * (-y1) + (py - P[1]) * x1) / sp
        return self.s_of_w(w), d, g, k, dk

    def candidates(self, px, py):
        """All foot points (local distance minima) on [0, h]: roots of a quintic."""
        cx, cy = self.cx, self.cy
        ax = np.array([cx[0], cx[1], cx[2], cx[3] - px])
        ay = np.array([cy[0], cy[1], cy[2], cy[3] - py])
        f = np.polyadd(np.polymul(ax, np.polyder(ax)), np.polymul(ay, np.polyder(ay)))
        out = []
        for root in np.roots(f):
            if abs(root.imag) > 1e-7 * self.h:
                continue
            w = self._foot_w(px, py, float(root.real))
            if w is None or not (-1e-12 <= w <= self.h * (1 + 1e-12)):
                continue
            w = min(max(w, 0.0), self.h)
            x, y = self.r(w)
            x1, y1 = self.r1(w)
            x2, y2 = self.r2(w)
            if x1 * x1 + y1 * y1 + (x - px) * x2 + (y - py) * y2 <= 0.0:
                continue                        # a distance maximum
            out.append((self.s_of_w(w), math.hypot(px - x, py - y)))
        return out

    def exit_values(self, px, py):
        w = self._foot_w(px, py, self.w_cache)
        if w is None:
            w = self._foot_w(px, py, 0.5 * self.h)
        return {"end": w - self.h, "start": w}


# =========================================================================
# Paths
# =========================================================================
class Path:
    """A chain of pieces in the order of increasing s. For a closed path the
    pieces cover one lap [s_first, s_first + length) and s is unwrapped:
    branch (i, lap) means piece i shifted by lap * length."""

    def __init__(self, kind, pieces, length, closed, corner_s=None, piece_starts=None):
        self.kind = kind
        self.pieces = pieces
        self.length = length
        self.closed = closed
        self.corner_s = corner_s                  # first corner, for corner_dev
        # Arc lengths (one lap) where kappa or kappa' jumps: the kanayama events.
        self.piece_starts = piece_starts if piece_starts is not None else [pc.s_a for pc in pieces]
        self.fallbacks = 0                        # global searches (nothing in the window)

    # --- pieces and laps ------------------------------------------------
    def locate(self, s):
        """The branch (i, lap) whose piece contains the (unwrapped) arc length s.
        Zero-length pieces (vertices) are never returned."""
        lap = 0
        if self.closed:
            s0 = self.pieces[0].s_a
            lap = math.floor((s - s0) / self.length)
            s = s - lap * self.length
        for i, pc in enumerate(self.pieces):
            if pc.s_b > pc.s_a and pc.s_a <= s < pc.s_b:
                return (i, lap)
        # s at the very end of the lap (rounding): the last non-empty piece.
        for i in range(len(self.pieces) - 1, -1, -1):
            if self.pieces[i].s_b > self.pieces[i].s_a:
                return (i, lap)
        raise ValueError("empty path")

    def neighbour(self, branch, step):
        i, lap = branch
        i += step
        if self.closed:
            n = len(self.pieces)
            while i >= n:
                i -= n
                lap += 1
            while i < 0:
                i += n
                lap -= 1
        return (i, lap)

    def lap_offset(self, branch):
        return branch[1] * self.length if self.closed else 0.0

    def frame(self, s, branch):
        """(P, gamma, kappa, kappa') at unwrapped s on the given (extended) branch."""
        return self.pieces[branch[0]].frame(s - self.lap_offset(branch))

    def locked(self, px, py, branch, anchor=None):
        """Projection on one branch, smoothly extended: (s, d, gamma, kappa, kappa')."""
        off = self.lap_offset(branch)
        pc = self.pieces[branch[0]]
        s, d, g, k, dk = pc.foot(px, py, None if anchor is None else anchor - off)
        return s + off, d, g, k, dk

    # --- the projection rules of MODEL 4 ----------------------------------
    def all_candidates(self, px, py, s_prev):
        """Every foot point as (distance, s unwrapped next to s_prev, branch)."""
        out = []
        for i, pc in enumerate(self.pieces):
            for s_loc, dist in pc.candidates(px, py):
                if self.closed:
                    if getattr(pc, "full", False):
                        # A whole circle is one branch; unwrap s next to s_prev.
                        n = round((s_prev - s_loc) / self.length)
                        s_loc = s_loc + n * self.length
                        out.append((dist, s_loc, (i, 0), s_loc))
                        continue
                    n0 = math.floor((s_prev - s_loc) / self.length)
                    for n in (n0 - 1, n0, n0 + 1, n0 + 2):
                        out.append((dist, s_loc + n * self.length, (i, n), None))
                else:
                    out.append((dist, s_loc, (i, 0), None))
        return out

    def project(self, px, py, s_prev, branch_prev, window=1.0):
        """Nearest foot point within |s - s_prev| <= window; on a tie the previous
        branch; with nothing in the window, the global nearest (s unwrapped next
        to s_prev). Returns (branch, anchor) for locked()."""
        cands = self.all_candidates(px, py, s_prev)
        inside = [c for c in cands if abs(c[1] - s_prev) <= window]
        if not inside:
            # Global search: per branch kind keep the lap next to s_prev.
            best = {}
            for c in cands:
                key = c[2][0]
                if key not in best or abs(c[1] - s_prev) < abs(best[key][1] - s_prev):
                    best[key] = c
            inside = list(best.values())
            self.fallbacks += 1
        dmin = min(c[0] for c in inside)
        ties = [c for c in inside if c[0] <= dmin + 1e-12]
        chosen = None
        for c in ties:
            if self._same_branch(c[2], branch_prev):
                chosen = c
        if chosen is None:
            ties.sort(key=lambda c: (abs(c[1] - s_prev), c[2]))
            chosen = ties[0]
        branch = chosen[2]
        anchor = chosen[1]
        return branch, anchor

    def _same_branch(self, a, b):
        if b is None:
            return False
        if getattr(self.pieces[a[0]], "full", False):
            return a[0] == b[0]
        return a == b

    # --- branch switches (MODEL 6a) ---------------------------------------
    def exit_events(self, branch):
        """Events that end the branch: list of (name, direction, next branch).
        g = value of exit_values()[name]; direction +1 fires on g rising
        through 0, -1 on g falling through 0."""
        i, _ = branch
        pc = self.pieces[i]
        n = len(self.pieces)
        ev = []
        if pc.kind == "vertex":
            ev.append(("out", +1, self.neighbour(branch, +1)))
            ev.append(("back", -1, self.neighbour(branch, -1)))
            return ev
        if pc.kind == "arc" and pc.full:
            return ev
        if not self.closed and n == 1:
            return ev
        ev.append(("end", +1, self.neighbour(branch, +1)))
        ev.append(("start", -1, self.neighbour(branch, -1)))
        if pc.kind == "segment" and self.closed:
            nxt = self.pieces[(i + 1) % n]
            prv = self.pieces[(i - 1) % n]
            if nxt.kind == "vertex":
                ev.append(("bisector_next", +1, self.neighbour(branch, +2)))
            if prv.kind == "vertex":
                ev.append(("bisector_prev", +1, self.neighbour(branch, -2)))
        return ev

    def exit_values(self, px, py, branch):
        i, _ = branch
        pc = self.pieces[i]
        vals = dict(pc.exit_values(px, py))
        if pc.kind == "segment" and self.closed:
            n = len(self.pieces)
            d_this = pc.foot(px, py)[1]
            for name, j in (("bisector_next", (i + 2) % n), ("bisector_prev", (i - 2) % n)):
                if self.pieces[(i + (1 if name == "bisector_next" else -1)) % n].kind == "vertex":
                    # Inside a sharp corner the nearer side changes on the bisector.
                    vals[name] = d_this - self.pieces[j].foot(px, py)[1]
        return vals


def make_circle(radius):
    arc = Arc(0.0, radius, (0.0, 0.0), PI / 2, TWO_PI, full=True)
    return Path("circle", [arc], TWO_PI * radius, True, corner_s=None, piece_starts=[0.0])


def make_line():
    seg = Segment(-math.inf, math.inf, (0.0, 0.0), 0.0, s0=0.0)
    return Path("line", [seg], None, False, piece_starts=[])


def make_rhombus(diag1, diag2, fillet):
    """Counter-clockwise rhombus, s = 0 at the middle of the straight part of
    side V0->V1, corners filleted with radius fillet (0: sharp vertices)."""
    V = [(diag1 / 2, 0.0), (0.0, diag2 / 2), (-diag1 / 2, 0.0), (0.0, -diag2 / 2)]
    gam = [math.atan2(V[(i + 1) % 4][1] - V[i][1], V[(i + 1) % 4][0] - V[i][0]) for i in range(4)]
    side = [math.hypot(V[(i + 1) % 4][0] - V[i][0], V[(i + 1) % 4][1] - V[i][1]) for i in range(4)]
    beta = [wrap_float(gam[i] - gam[i - 1]) for i in range(4)]      # turn at vertex i
    tcut = [fillet * math.tan(b / 2) for b in beta]                 # tangent offsets
    straight = [side[i] - tcut[i] - tcut[(i + 1) % 4] for i in range(4)]
    if min(straight) < 0:
        raise ValueError("fillet too large for the rhombus")
    pieces, starts = [], []
    s = -straight[0] / 2
    corner_s = None
    for k in range(4):
        i = k                                       # side i, then corner i+1
        T = (math.cos(gam[i]), math.sin(gam[i]))
        P_start = (V[i][0] + tcut[i] * T[0], V[i][1] + tcut[i] * T[1])
        pieces.append(Segment(s, s + straight[i], P_start, gam[i]))
        starts.append(s)
        s += straight[i]
        j = (i + 1) % 4
        if fillet > 0:
            A = (V[j][0] - tcut[j] * T[0], V[j][1] - tcut[j] * T[1])
            C = (A[0] - fillet * T[1], A[1] + fillet * T[0])
            arc = Arc(s, fillet, C, gam[i], beta[j])
            pieces.append(arc)
            starts.append(s)
            if k == 0:
                corner_s = s + 0.5 * fillet * beta[j]
            s = arc.s_b
        else:
            pieces.append(Vertex(s, V[j], gam[i], gam[j]))
            if k == 0:
                corner_s = s
    length = s + straight[0] / 2
    starts = [x % length for x in starts]
    return Path("rhombus", pieces, length, True, corner_s=corner_s, piece_starts=sorted(starts))


def parse_waypoints(text):
    pts = []
    for item in text.split(";"):
        item = item.strip()
        if item:
            x, y = item.split()
            pts.append((float(x), float(y)))
    return np.array(pts)


def make_spline(waypoints):
    """Periodic C2 cubic spline through the waypoints against cumulative chord
    length, re-parameterised by arc length, s = 0 at P_0 (MODEL 4)."""
    P = parse_waypoints(waypoints) if isinstance(waypoints, str) else np.asarray(waypoints, float)
    closed = np.vstack([P, P[:1]])
    u = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(closed, axis=0).T))])
    cs = CubicSpline(u, closed, bc_type="periodic")
    pieces, s = [], 0.0
    for k in range(len(P)):
        cx = [float(c) for c in cs.c[:, k, 0]]
        cy = [float(c) for c in cs.c[:, k, 1]]
        pc = SplinePiece(s, float(u[k + 1] - u[k]), cx, cy)
        pieces.append(pc)
        s = pc.s_b
    return Path("spline", pieces, s, True, corner_s=None, piece_starts=[pc.s_a for pc in pieces])


def make_path(p):
    kind = p["path.kind"]
    if kind == "circle":
        return make_circle(p["path.radius"])
    if kind == "rhombus":
        return make_rhombus(p["path.diag1"], p["path.diag2"], p["path.fillet"])
    if kind == "spline":
        if not p["path.waypoints"]:
            raise NotImplementedError("random splines are not part of the oracle")
        return make_spline(p["path.waypoints"])
    if kind == "line":
        return make_line()
    raise ValueError(f"unknown path.kind {kind}")


# =========================================================================
# Kinematic laws (MODEL 5, 5b); generic in Dual
# =========================================================================
def pena_h(d, alpha, kappa, dkappa, p):
    """e2, e3 = h(s, d, alpha) and the gradient of h over (s, d, alpha) (MODEL 5)."""
    R, xi, d1 = p["controller.R"], p["controller.xi"], p["controller.delta1"]
    k2, vs = p["controller.k2"], p["controller.v_star"]
    a = PI / (2.0 * R)
    c = 1.0 - kappa * d
    t = tan(alpha)
    e2 = tan(a * d) / a
    e2p = 1.0 + (a * e2) * (a * e2)
    e2pp = 2.0 * a * a * e2 * e2p
    z = xi * e2 * e2p / d1
    th = tanh(z)
    phi1 = xi * e2p * th
    e3 = e2p * c * t + k2 * e2 + phi1 / vs
    z_d = xi * (e2p * e2p + e2 * e2pp) / d1
    phi1_d = xi * (e2pp * th + e2p * (1.0 - th * th) * z_d)
    h_s = -e2p * t * dkappa * d                      # dc/ds = -kappa' d
    h_d = e2pp * c * t - e2p * kappa * t + k2 * e2p + phi1_d / vs
    h_a = e2p * c * (1.0 + t * t)
    return e2, e3, (h_s, h_d, h_a), c


def law_pena2014(g, p):
    """(vn_c, omega_c) of MODEL 5 from the projection g = (s, d, alpha, kappa, kappa')."""
    _, d, alpha, kappa, dkappa = g
    xi, d1 = p["controller.xi"], p["controller.delta1"]
    k3, vs = p["controller.k3"], p["controller.v_star"]
    e2, e3, (h_s, h_d, h_a), c = pena_h(d, alpha, kappa, dkappa, p)
    sa, ca = sin(alpha), cos(alpha)
    t = tan(alpha)
    Lg1h = h_s + c * t * h_d - kappa * h_a
    Lg2h = h_a
    Lg3h = (sa / c) * h_s - ca * h_d - (kappa * sa / c) * h_a
    phi2 = Lg3h
    eta2 = -xi * phi2 * tanh(e3 * xi * phi2 / d1) - k3 * e3 * vs - e2 * vs
    vn_c = vs * c / ca
    omega_c = (eta2 - vs * Lg1h) / Lg2h
    return vn_c, omega_c


def law_samson(g, p):
    """Micaelli & Samson path following (MODEL 5b)."""
    _, d, alpha, kappa, _ = g
    vs, kd, ka = p["controller.v_star"], p["controller.k_d"], p["controller.k_alpha"]
    c = 1.0 - kappa * d
    return vs, vs * (kappa * cos(alpha) / c - kd * d * sinc(alpha) - ka * alpha)


def kanayama_errors(x1, x2, th, ref):
    """(e_x, e_y, e_psi) of MODEL 5b; ref = (P_r, psi_r, kappa_r)."""
    (prx, pry), psi_r, _ = ref
    psi = th + PI / 2
    dx, dy = prx - x1, pry - x2
    cp, sp = cos(psi), sin(psi)
    return cp * dx + sp * dy, -sp * dx + cp * dy, wrap(psi_r - psi)


def law_kanayama(x1, x2, th, ref, p):
    vs = p["controller.v_star"]
    kx, ky, kpsi = p["controller.k_x"], p["controller.k_y"], p["controller.k_psi"]
    ex, ey, epsi = kanayama_errors(x1, x2, th, ref)
    omega_r = vs * ref[2]
    return vs * cos(epsi) + kx * ex, omega_r + vs * (ky * ey + kpsi * sin(epsi))


def saturate(x, limit):
    """Clamp to +-limit (derivative 0 when clamped); NaN passes through."""
    xv = val(x)
    if xv != xv:
        return x, True
    if xv > limit:
        return limit, True
    if xv < -limit:
        return -limit, True
    return x, False


# =========================================================================
# The closed loop
# =========================================================================
class SingularCommand(Exception):
    pass


class ClosedLoop:
    """One scenario: plant, path, law; right-hand side on a fixed *mode*
    (projection branch for pena2014/samson, reference piece for kanayama)."""

    def __init__(self, keys):
        self.keys = dict(keys)
        self.p = make_params(keys)
        self.robot = Robot(self.p)
        self.path = make_path(self.p)
        self.law = self.p["controller.law"]
        if self.law not in ("pena2014", "samson", "kanayama"):
            raise ValueError(f"unknown controller.law {self.law}")
        self.eps = self.p["contact.eps"]
        self.n = 10 if self.eps > 0 else 7
        self.s_ref0 = 0.0                 # kanayama: s(0), the start's arc length
        # Mode: the active projection branch (+ anchor) or the reference piece.
        self.branch = self.path.locate(0.0)
        self.anchor = 0.0
        self.ref_branch = self.path.locate(0.0)
        self.rhs_evals = 0
        # MODEL 6c: sampled-data control when controller.rate is set.
        self.sampled = self.p["controller.rate"] is not None
        self.u_held = np.zeros(2)
        self.sample_log = None

    # --- geometry -------------------------------------------------------
    def projection(self, x1, x2, th, branch=None):
        """(s, d, alpha, kappa, kappa') on the branch (default: the active one)."""
        br = self.branch if branch is None else branch
        s, d, gamma, kappa, dkappa = self.path.locked(x1, x2, br, self.anchor)
        alpha = wrap(th + PI / 2 - gamma)
        return s, d, alpha, kappa, dkappa

    def reference(self, t, piece=None):
        """Kanayama's reference point at time t on the interval's piece:
        (P_r, psi_r, kappa_r)."""
        s_r = self.s_ref0 + self.p["controller.v_star"] * t
        P, g, k, _ = self.path.frame(s_r, self.ref_branch if piece is None else piece)
        return P, g, k

    # --- commands -------------------------------------------------------
    def raw_command(self, x1, x2, th, t):
        if self.law == "kanayama":
            return law_kanayama(x1, x2, th, self.reference(t), self.p)
        g = self.projection(x1, x2, th)
        if self.law == "pena2014":
            return law_pena2014(g, self.p)
        return law_samson(g, self.p)

    def command(self, q, t, qdot=None):
        """Saturated command v_c and, given q', its time derivative along the
        motion (+ the explicit time part for kanayama), by forward AD.
        Returns (v_c, dv_c/dt or None, raw, saturated flags)."""
        if qdot is None:
            x1, x2, th, tt = q[0], q[1], q[2], t
        else:
            x1, x2, th = Dual(q[0], qdot[0]), Dual(q[1], qdot[1]), Dual(q[2], qdot[2])
            tt = Dual(t, 1.0)
        try:
            vn, om = self.raw_command(x1, x2, th, tt)
        except ZeroDivisionError:
            vn, om = math.nan, math.nan
        raw = (val(vn), val(om))
        vn_s, sat_v = saturate(vn, self.p["controller.vn_max"])
        om_s, sat_w = saturate(om, self.p["controller.omega_max"])
        if val(vn_s) != val(vn_s) or val(om_s) != val(om_s):
            raise SingularCommand(f"NaN command at t={t}")
        vc = np.array([val(vn_s), val(om_s)])
        dvc = None if qdot is None else np.array([der(vn_s), der(om_s)])
        return vc, dvc, raw, (sat_v, sat_w)

    def controls(self, t, y):
        """(u, v_c, dv_c/dt, qdot, mu) at state y on the active mode."""
        q, v = y[0:5], y[5:7]
        mu = y[7:10] if self.eps > 0 else np.zeros(3)
        th = q[2]
        qd = self.robot.qdot(th, v, mu)
        qd_c = qd if self.p["controller.rho_uses_slip"] else self.robot.S(th) @ v
        vc, dvc, raw, sat = self.command(q, t, qd_c)
        rho = dvc - self.p["controller.kv"] * (v - vc)
        u = self.robot.computed_torque(th, v, rho)
        return u, vc, dvc, qd, mu, raw, sat

    def rhs(self, t, y):
        """y' of the closed loop (rigid: (q', v'); soft: (q', v', mu'))."""
        self.rhs_evals += 1
        u, vc, dvc, qd, mu, _, _ = self.controls(t, y)
        vdot, mudot = self.robot.accelerations(y[2], y[5:7], mu, u)
        if self.eps > 0:
            return np.concatenate([qd, vdot, mudot])
        return np.concatenate([qd, vdot])

    # --- start (MODEL 4) ------------------------------------------------
    def initial_state(self):
        p = self.p
        br0 = self.path.locate(0.0)
        (P0x, P0y), g0, _, _ = self.path.frame(0.0, br0)
        d0, a0 = p["initial.d0"], p["initial.alpha0"]
        x1 = P0x - d0 * math.sin(g0)
        x2 = P0y + d0 * math.cos(g0)
        th = g0 + a0 - PI / 2
        # Projection starts from s = 0.
        self.branch, self.anchor = self.path.project(x1, x2, 0.0, br0, p["sim.projection_window"])
        self.ref_branch = br0
        q = np.array([x1, x2, th, 0.0, 0.0])
        vc, _, _, _ = self.command(q, 0.0)
        y = np.concatenate([q, vc, np.zeros(3)]) if self.eps > 0 else np.concatenate([q, vc])
        return y

    # --- scheduled events of kanayama (MODEL 5b) ------------------------
    def kanayama_schedule(self, t_end):
        """Event times t_k in (0, t_end) where s_r crosses a piece start."""
        vs = self.p["controller.v_star"]
        L = self.path.length
        times = []
        for sk in self.path.piece_starts:
            n = math.ceil((self.s_ref0 - sk) / L) if L else 0
            while True:
                t = (sk + n * L - self.s_ref0) / vs
                if t >= t_end:
                    break
                if t > 0:
                    times.append(t)
                n += 1
        return sorted(set(times))

    def ref_piece_for_interval(self, ta, tb):
        """The piece containing s_r at the interval's midpoint (MODEL 5b)."""
        s_mid = self.s_ref0 + self.p["controller.v_star"] * 0.5 * (ta + tb)
        return self.path.locate(s_mid)

    # --- per-sample outputs ---------------------------------------------
    def sample(self, t, y, proj_state, held=None):
        """The docs/INTERFACE.md trajectory columns at one instant; proj_state
        carries the metric projection's warm start (s, branch). held (sampled
        mode, MODEL 6c): {"u": torque applied at t (the left limit at a sample
        time), "meas": last measured (x1, x2, theta), "ref_branch": kanayama's
        reference piece at t (left limit)}; v_c is then evaluated at the true state."""
        p = self.p
        q, v = y[0:5], y[5:7]
        x1, x2, th = q[0], q[1], q[2]
        if held is None:
            u, vc, dvc, qd, mu, raw, sat = self.controls(t, y)
            meas = (x1, x2, th)           # continuous mode: the controller sees the exact state
        else:
            u, meas = held["u"], held["meas"]
            mu = y[7:10] if self.eps > 0 else np.zeros(3)
            qd = self.robot.qdot(th, v, mu)
            qd_c = qd if p["controller.rho_uses_slip"] else self.robot.S(th) @ v
            saved = (self.branch, self.anchor, self.ref_branch)
            if self.law == "kanayama":
                self.ref_branch = held["ref_branch"]
            else:
                # The metric projection of the true pose (same warm start as below).
                self.branch, self.anchor = self.path.project(x1, x2, proj_state["s"], proj_state["branch"],
                                                             p["sim.projection_window"])
            try:
                vc, dvc, raw, sat = self.command(q, t, qd_c)
            except SingularCommand:
                # The controller acts on its measurement; v_c at the true state
                # is only recorded: NaN there is a column value, not an outcome.
                vc = dvc = np.array([math.nan, math.nan])
                raw, sat = (math.nan, math.nan), (False, False)
            if self.law != "kanayama":
                s_, d_, gamma_, kappa_, dkappa_ = self.path.locked(x1, x2, self.branch, self.anchor)
                alpha_ = wrap(th + PI / 2 - gamma_)
                proj_state["s"], proj_state["branch"] = s_, self.branch
            self.branch, self.anchor, self.ref_branch = saved
        if self.eps == 0:
            mu = self.robot.quasi_steady_mu(th, v, u)
        if held is not None and self.law != "kanayama":
            s, d, alpha, kappa, dkappa = s_, d_, alpha_, kappa_, dkappa_
        elif self.law == "kanayama":
            br, anchor = self.path.project(x1, x2, proj_state["s"], proj_state["branch"],
                                           p["sim.projection_window"])
            s, d, gamma, kappa, dkappa = self.path.locked(x1, x2, br, anchor)
            alpha = wrap(th + PI / 2 - gamma)
            proj_state["s"], proj_state["branch"] = s, br
        else:
            s, d, alpha, kappa, dkappa = self.projection(x1, x2, th)
        try:
            e2, e3, _, _ = pena_h(d, alpha, kappa, dkappa, p)
        except ZeroDivisionError:
            e2 = e3 = math.nan
        out = {
            "t": t, "x1": x1, "x2": x2, "theta": th, "phi1": q[3], "phi2": q[4],
            "vn": v[0], "omega": v[1], "mu1": mu[0], "mu2": mu[1], "mu3": mu[2],
            "s": s, "d": d, "alpha": alpha, "kappa": kappa, "e2": e2, "e3": e3,
            "V": 0.5 * (e2 * e2 + e3 * e3), "vn_c": vc[0], "omega_c": vc[1],
            "dvn_c": dvc[0], "domega_c": dvc[1],
            "u1": u[0], "u2": u[1],
            "y1": x1 - self.robot.L * math.sin(th), "y2": x2 + self.robot.L * math.cos(th),
            "saturated": bool(sat[0] or sat[1]),
            "sigma": (self.eps * (self.robot.A(th).T @ self.robot.A(th)) @ mu) if self.eps > 0 else np.zeros(3),
            # MODEL 6c: the last measurement.
            "x1_meas": meas[0], "x2_meas": meas[1], "theta_meas": meas[2],
        }
        # MODEL 3b: x (the linear law's force) and F (the applied force).
        out["xF"], out["F"] = self.robot.contact_terms(th, v, mu)
        if self.law == "kanayama":
            if held is not None:
                saved = self.ref_branch
                self.ref_branch = held["ref_branch"]
            ref = self.reference(t)
            if held is not None:
                self.ref_branch = saved
            ex, ey, epsi = kanayama_errors(x1, x2, th, ref)
            out.update({"e_x": ex, "e_y": ey, "e_psi": epsi, "x_r": ref[0][0], "y_r": ref[0][1],
                        "psi_r": ref[1], "omega_r": p["controller.v_star"] * ref[2]})
        return out

    # --- mode handling for the driver -------------------------------------
    def _exit_g(self, y, branch):
        return self.path.exit_values(y[0], y[1], branch)

    def _switch_due(self, y_old, y_new, branch):
        """Exit events of the active branch that fire between two states."""
        if self.law == "kanayama":
            return []
        g0 = self._exit_g(y_old, branch)
        g1 = self._exit_g(y_new, branch)
        fired = []
        for name, direction, nxt in self.path.exit_events(branch):
            a, b = g0[name], g1[name]
            if (direction > 0 and a < 0 <= b) or (direction < 0 and a > 0 >= b):
                fired.append((name, nxt))
        return fired

    # --- the driver ---------------------------------------------------------
    def simulate(self, *args, **kwargs):
        """Integrate the closed loop; returns (trajectory columns, summary).
        See _simulate. scipy's numerical Jacobian grows its step without bound
        for the wheel angles (nothing depends on them) and may overflow there
        harmlessly: that warning is silenced."""
        with np.errstate(over="ignore"):
            if self.sampled:
                return self._simulate_sampled(*args, **kwargs)
            return self._simulate(*args, **kwargs)

    def _simulate(self, t_end=None, output_dt=None, rtol=None, atol=None, verbose=False):
        """Radau (scipy) on each smooth piece of the right-hand side; a piece
        ends at t_end, at a kanayama reference event (scheduled) or at a
        branch switch of the projection, located on the dense output by
        brentq, and re-integrated exactly to the switch from the last accepted
        step so that the restart state has step-end accuracy (MODEL 6a)."""
        p = self.p
        if t_end is None:
            t_end = p["sim.t_end"]
            if p["sim.laps"] > 0:
                t_end = p["sim.laps"] * self.path.length / p["controller.v_star"]
        output_dt = p["sim.output_dt"] if output_dt is None else output_dt
        rtol = p["sim.rtol"] if rtol is None else rtol
        atol = p["sim.atol"] if atol is None else atol
        self.rhs_evals = 0
        y = self.initial_state()
        t = 0.0
        n_out = int(math.floor(t_end / output_dt + 1e-9))
        grid = [k * output_dt for k in range(n_out + 1)]
        proj_state = {"s": 0.0, "branch": self.path.locate(0.0)}
        samples = [self.sample(0.0, y, proj_state)]
        next_k = 1
        schedule = self.kanayama_schedule(t_end) if self.law == "kanayama" else []
        stats = {"steps": 0, "rejected": 0, "segments": 0, "switches": [], "check_mismatch": 0}
        outcome, message = "ok", ""
        tube = min(p["controller.R"], p["sim.d_limit"])
        sched_i = 0

        def emit_until(t_hi, dense):
            nonlocal next_k
            while next_k <= n_out and grid[next_k] <= t_hi + 1e-12 * max(1.0, t_hi):
                tk = grid[next_k]
                samples.append(self.sample(tk, dense(tk), proj_state))
                next_k += 1

        while t < t_end and outcome == "ok":
            if self.law == "kanayama":
                while sched_i < len(schedule) and schedule[sched_i] <= t:
                    sched_i += 1
                t_bound = schedule[sched_i] if sched_i < len(schedule) else t_end
                self.ref_branch = self.ref_piece_for_interval(t, t_bound)
            else:
                t_bound = t_end
                self._settle_branch(y)
            stats["segments"] += 1
            solver = Radau(self.rhs, t, y, t_bound, rtol=rtol, atol=atol)
            switched = False
            while solver.status == "running":
                t_old, y_old = solver.t, solver.y.copy()
                try:
                    msg = solver.step()
                except SingularCommand as exc:
                    outcome, message = "singular_command", str(exc)
                    break
                if solver.status == "failed":
                    outcome, message = "integrator_failure", str(msg)
                    break
                stats["steps"] += 1
                if stats["steps"] > p["sim.max_steps"]:
                    outcome = "step_limit"
                    break
                fired = self._switch_due(y_old, solver.y, self.branch)
                if fired:
                    t_sw, y_sw, nxt, dense_sw = self._locate_switch(solver, t_old, y_old, fired, rtol, atol)
                    emit_until(t_sw, dense_sw)
                    stats["switches"].append((t_sw, self.branch, nxt))
                    if verbose:
                        print(f"switch at t={t_sw:.9f}: {self.branch} -> {nxt}")
                    self.branch = nxt
                    self.anchor = self.path.locked(y_sw[0], y_sw[1], nxt, self.anchor)[0]
                    t, y = t_sw, y_sw
                    switched = True
                    break
                emit_until(solver.t, solver.dense_output())
                t, y = solver.t, solver.y.copy()
                outcome, message = self._check_step(t, y, tube, stats)
                if outcome != "ok":
                    break
            if not switched and outcome == "ok":
                t, y = solver.t, solver.y.copy()
        self.t_reached = t
        traj = self._columns(samples)
        summary = self.metrics(traj, t_end, outcome)
        summary.update({"message": message, "t_reached": t, "steps": stats["steps"],
                        "segments": stats["segments"], "rhs_evals": self.rhs_evals,
                        "branch_switches": len(stats["switches"]),
                        "projection_check_mismatches": stats["check_mismatch"]})
        self.stats = stats
        return traj, summary

    @staticmethod
    def _columns(samples):
        """Samples (list of dicts) -> columns; sigma, xF, F are (n, 3) arrays."""
        vec = ("sigma", "xF", "F")
        traj = {k: np.array([smp[k] for smp in samples]) for k in samples[0] if k not in vec}
        for k in vec:
            traj[k] = np.array([smp[k] for smp in samples])
        return traj

    # --- sampled-data control (MODEL 6c) ------------------------------------
    def rhs_held(self, t, y):
        """y' of the plant with the torque held between samples (MODEL 6c)."""
        self.rhs_evals += 1
        mu = y[7:10] if self.eps > 0 else np.zeros(3)
        qd = self.robot.qdot(y[2], y[5:7], mu)
        vdot, mudot = self.robot.accelerations(y[2], y[5:7], mu, self.u_held)
        if self.eps > 0:
            return np.concatenate([qd, vdot, mudot])
        return np.concatenate([qd, vdot])

    def _noise_source(self, zeta, noise, noise_seed):
        """k -> n_k = (n1, n2, n3) in (m, m, rad) (MODEL 6c step 1). noise: the
        n_k themselves (callable k -> 3 values, or an array (K, 3)); zeta: the
        standard normal zeta_k (same forms), scaled by sensor.position_sigma and
        sensor.heading_sigma. With neither and a sigma > 0, zeta is drawn from
        numpy's default_rng(noise_seed) (not the C++ stream). None: noise-free."""
        p = self.p
        sig = np.array([p["sensor.position_sigma"], p["sensor.position_sigma"], p["sensor.heading_sigma"]])

        def as_fn(src):
            if callable(src):
                return lambda k: np.asarray(src(k), dtype=float).reshape(3)
            arr = np.asarray(src, dtype=float).reshape(-1, 3)
            return lambda k: arr[k]
        if noise is not None:
            return as_fn(noise)
        if not np.any(sig > 0):
            return None
        if zeta is None:
            rng = np.random.default_rng(noise_seed)
            drawn = []

            def zeta_fn(k):
                while len(drawn) <= k:
                    drawn.append(rng.standard_normal(3))
                return drawn[k]
        else:
            zeta_fn = as_fn(zeta)
        return lambda k: sig * zeta_fn(k)

    def _ref_piece_at(self, t, taus, left):
        """Kanayama's reference piece at t for the sampled mode: the piece of
        the reference interval [tau_j, tau_j+1] containing t (MODEL 5b), taken
        from the right at a sample (u_k acts after t_k) and from the left at an
        output time (the left limit, as at kanayama's events)."""
        import bisect
        j = (bisect.bisect_left(taus, t) if left else bisect.bisect_right(taus, t)) - 1
        j = min(max(j, 0), len(taus) - 2)
        return self.ref_piece_for_interval(taus[j], taus[j + 1])

    def _sampled_control(self, t_k, y, q_meas, v_meas, ctrl, taus):
        """u_k of MODEL 6c step 2: (30)-(32) at (t_k, q~_k, v~_k). The projection
        of the measured pose follows MODEL 4's rules, warm-started from the
        controller's previous sample (ctrl = its s and branch); d/dt v_c along
        the true q'(t_k) (rho_uses_slip) or S(theta~_k) v~_k."""
        p = self.p
        if self.law == "kanayama":
            self.ref_branch = self._ref_piece_at(t_k, taus, left=False)
        else:
            self.branch, self.anchor = self.path.project(q_meas[0], q_meas[1], ctrl["s"], ctrl["branch"],
                                                         p["sim.projection_window"])
            ctrl["s"] = self.path.locked(q_meas[0], q_meas[1], self.branch, self.anchor)[0]
            ctrl["branch"] = self.branch
        mu = y[7:10] if self.eps > 0 else np.zeros(3)
        if p["controller.rho_uses_slip"]:
            qd_c = self.robot.qdot(y[2], y[5:7], mu)
        else:
            qd_c = self.robot.S(q_meas[2]) @ v_meas
        vc, dvc, raw, sat = self.command(q_meas, t_k, qd_c)
        rho = dvc - p["controller.kv"] * (v_meas - vc)
        return self.robot.computed_torque(q_meas[2], v_meas, rho)

    def _check_step_sampled(self, t, y, tube):
        """After an accepted step (sampled mode): the true pose's projection
        (warm start from the last accepted step) and the run-ending outcomes."""
        if not np.all(np.isfinite(y)):
            return "nonfinite", f"t={t}"
        br, anchor = self.path.project(y[0], y[1], self.true_proj[1], self.true_proj[0],
                                       self.p["sim.projection_window"])
        s, d = self.path.locked(y[0], y[1], br, anchor)[:2]
        self.true_proj = (br, s)
        if abs(d) >= tube:
            return "left_tube", f"|d|={abs(d)} at t={t}"
        vmax, wmax = self.p["controller.vn_max"], self.p["controller.omega_max"]
        if abs(y[5]) > 10 * vmax or abs(y[6]) > 10 * wmax:
            return "diverged", f"t={t}"
        return "ok", ""

    def _simulate_sampled(self, t_end=None, output_dt=None, rtol=None, atol=None, verbose=False,
                          zeta=None, noise=None, noise_seed=0):
        """MODEL 6c: the controller acts at t_k = k/f only; the plant gets
        u_(k-n) (u_0 while k < n) on [t_k, t_k+1), integrated by Radau restarted
        at every t_k. Output samples in (t_k, t_k+1] come from that interval, so
        a sample at t_k records the left limit of u and of the measurement
        (t = 0: u_0 and the measurement at 0). Noise: see _noise_source.
        self.sample_log: per sample k: t, q_meas, v_meas, u (computed), u_applied."""
        p = self.p
        if t_end is None:
            t_end = p["sim.t_end"]
            if p["sim.laps"] > 0:
                t_end = p["sim.laps"] * self.path.length / p["controller.v_star"]
        output_dt = p["sim.output_dt"] if output_dt is None else output_dt
        rtol = p["sim.rtol"] if rtol is None else rtol
        atol = p["sim.atol"] if atol is None else atol
        f, n_delay = p["controller.rate"], p["controller.delay"]
        noise_fn = self._noise_source(zeta, noise, noise_seed)
        self.rhs_evals = 0
        y = self.initial_state()                      # v(0) = v_c at the true q(0) (MODEL 4)
        self.true_proj = (self.branch, self.anchor)
        ctrl = {"s": 0.0, "branch": self.path.locate(0.0)}   # controller's projection, from s = 0
        taus = ([0.0] + self.kanayama_schedule(t_end) + [t_end]) if self.law == "kanayama" else None
        n_out = int(math.floor(t_end / output_dt + 1e-9))
        grid = [j * output_dt for j in range(n_out + 1)]
        proj_state = {"s": 0.0, "branch": self.path.locate(0.0)}
        samples = []
        next_j = 1
        log = {"t": [], "q_meas": [], "v_meas": [], "u": [], "u_applied": []}
        stats = {"steps": 0, "rejected": 0, "segments": 0, "switches": [], "check_mismatch": 0}
        outcome, message = "ok", ""
        tube = min(p["controller.R"], p["sim.d_limit"])
        t, k = 0.0, 0
        end_tol = 1e-12 * max(1.0, t_end)

        def held_at(tt, u_app, meas):
            h = {"u": u_app, "meas": meas}
            if taus is not None:
                h["ref_branch"] = self._ref_piece_at(tt, taus, left=True)
            return h

        def emit_until(t_hi, dense, u_app, meas):
            nonlocal next_j
            while next_j <= n_out and grid[next_j] <= t_hi + 1e-12 * max(1.0, t_hi):
                tj = grid[next_j]
                samples.append(self.sample(tj, dense(tj), proj_state, held_at(tj, u_app, meas)))
                next_j += 1

        while outcome == "ok":
            t_k = k / f                                # computed as k/f, not by accumulation
            # 1. measure
            q_meas = y[0:5].copy()
            if noise_fn is not None:
                n_k = noise_fn(k)
                q_meas[0:3] = q_meas[0:3] + n_k
            v_meas = y[5:7].copy()
            # 2. compute u_k
            try:
                u_k = self._sampled_control(t_k, y, q_meas, v_meas, ctrl, taus)
            except SingularCommand as exc:
                outcome, message = "singular_command", str(exc)
                break
            # 3. apply u_(k-n), u_0 while k < n
            log["t"].append(t_k)
            log["q_meas"].append(q_meas.copy())
            log["v_meas"].append(v_meas)
            log["u"].append(u_k)
            u_app = log["u"][k - n_delay] if k >= n_delay else log["u"][0]
            log["u_applied"].append(u_app)
            meas = (q_meas[0], q_meas[1], q_meas[2])
            if k == 0:
                samples.append(self.sample(0.0, y, proj_state, held_at(0.0, u_app, meas)))
            t_next = (k + 1) / f
            last = t_next >= t_end - end_tol
            if last:
                t_next = t_end
            self.u_held = u_app
            stats["segments"] += 1
            solver = Radau(self.rhs_held, t, y, t_next, rtol=rtol, atol=atol)
            while solver.status == "running":
                msg = solver.step()
                if solver.status == "failed":
                    outcome, message = "integrator_failure", str(msg)
                    break
                stats["steps"] += 1
                if stats["steps"] > p["sim.max_steps"]:
                    outcome = "step_limit"
                    break
                emit_until(solver.t, solver.dense_output(), u_app, meas)
                t, y = solver.t, solver.y.copy()
                outcome, message = self._check_step_sampled(t, y, tube)
                if outcome != "ok":
                    break
            if outcome != "ok" or last:
                break
            t, k = t_next, k + 1
        self.t_reached = t
        self.sample_log = {kk: np.array(vv) for kk, vv in log.items()}
        traj = self._columns(samples)
        summary = self.metrics(traj, t_end, outcome)
        summary.update({"message": message, "t_reached": t, "steps": stats["steps"],
                        "segments": stats["segments"], "rhs_evals": self.rhs_evals,
                        "branch_switches": 0, "projection_check_mismatches": 0,
                        "samples": len(log["t"])})
        self.stats = stats
        return traj, summary

    def _settle_branch(self, y, tol=1e-12):
        """Before a segment: if the state already lies beyond an exit of the
        active branch (by more than rounding), move on to the next branch."""
        for _ in range(len(self.path.pieces) + 2):
            g = self._exit_g(y, self.branch)
            for name, direction, nxt in self.path.exit_events(self.branch):
                if direction * g[name] > tol:
                    self.branch = nxt
                    self.anchor = self.path.locked(y[0], y[1], nxt, self.anchor)[0]
                    break
            else:
                return

    def _check_step(self, t, y, tube, stats):
        """After an accepted step: warm start, the projection rules as a check
        on the active branch, and the run-ending outcomes."""
        if not np.all(np.isfinite(y)):
            return "nonfinite", f"t={t}"
        if self.law == "kanayama":
            br, anchor = self.path.project(y[0], y[1], self.anchor, self.branch,
                                           self.p["sim.projection_window"])
            self.branch = br
            s, d = self.path.locked(y[0], y[1], br, anchor)[:2]
        else:
            s, d = self.path.locked(y[0], y[1], self.branch, self.anchor)[:2]
            br, _ = self.path.project(y[0], y[1], self.anchor, self.branch,
                                      self.p["sim.projection_window"])
            if not self.path._same_branch(br, self.branch):
                stats["check_mismatch"] += 1
        self.anchor = s
        if abs(d) >= tube:
            return "left_tube", f"|d|={abs(d)} at t={t}"
        vmax, wmax = self.p["controller.vn_max"], self.p["controller.omega_max"]
        if abs(y[5]) > 10 * vmax or abs(y[6]) > 10 * wmax:
            return "diverged", f"t={t}"
        return "ok", ""

    def _locate_switch(self, solver, t_old, y_old, fired, rtol, atol):
        """Earliest exit event in (t_old, solver.t]. Located by brentq on the
        step's dense output, then the step is re-integrated from t_old exactly
        to the switch (and the time refined by Newton on the re-integrated
        state), so that the restart state has step-end accuracy.
        Returns (t_switch, y_switch, next branch, dense output on [t_old, t_switch])."""
        dense = solver.dense_output()
        best = None
        for name, nxt in fired:
            def g(tt, name=name):
                return self._exit_g(dense(tt), self.branch)[name]
            ga, gb = g(t_old), g(solver.t)
            if ga == 0.0:
                tr = t_old
            elif ga * gb > 0:
                tr = solver.t          # rounding on the dense output: take the step end
            else:
                tr = brentq(g, t_old, solver.t, xtol=1e-13, rtol=1e-15)
            if best is None or tr < best[0]:
                best = (tr, name, nxt)
        t_sw, name, nxt = best
        for _ in range(4):
            y_sw, pieces = self._integrate_to(t_old, y_old, t_sw, rtol, atol)
            gv = self._exit_g(y_sw, self.branch)[name]
            if abs(gv) < 1e-13 or not pieces:
                break
            h = 1e-3
            g_plus = self._exit_g(y_sw + h * self.rhs(t_sw, y_sw), self.branch)[name]
            t_sw = t_sw - gv * h / (g_plus - gv)
        self.last_switch_residual = gv

        def dense_sw(tt):
            for ta, tb, dn in pieces:
                if ta <= tt <= tb:
                    return dn(tt)
            return pieces[-1][2](tt) if pieces else y_old
        return t_sw, y_sw, nxt, dense_sw

    def _integrate_to(self, t0, y0, t1, rtol, atol):
        """Radau from (t0, y0) exactly to t1: (y(t1), [(ta, tb, dense)])."""
        if t1 <= t0:
            return y0.copy(), []
        sub = Radau(self.rhs, t0, y0, t1, rtol=rtol, atol=atol)
        pieces = []
        while sub.status == "running":
            ta = sub.t
            sub.step()
            if sub.status == "failed":
                raise RuntimeError("re-integration to a switch failed")
            pieces.append((ta, sub.t, sub.dense_output()))
        return sub.y.copy(), pieces

    # --- metrics (docs/INTERFACE.md) --------------------------------------
    def metrics(self, tr, t_end, outcome):
        p = self.p
        vs, k2, k3, d1, R = (p["controller.v_star"], p["controller.k2"], p["controller.k3"],
                             p["controller.delta1"], p["controller.R"])
        c0 = min(k2, k3) * vs
        r_star = math.sqrt(2 * RHO_LEMMA1 * d1 / c0)
        d_star = (2 * R / PI) * math.atan(PI * r_star / (2 * R))
        t = tr["t"]
        ult = t >= p["sim.ult_fraction"] * t_end - 1e-9
        reached = self.t_reached >= t_end - 1e-9
        enorm = np.hypot(tr["e2"], tr["e3"])
        V0 = tr["V"][0]
        pos = t > 0
        env = V0 * np.exp(-2 * c0 * t[pos]) + (RHO_LEMMA1 * d1 / c0) * (1 - np.exp(-2 * c0 * t[pos]))
        e_ult = float(np.max(enorm[ult])) if reached and ult.any() else math.nan
        d_ult = float(np.max(np.abs(tr["d"][ult]))) if reached and ult.any() else math.nan
        summary = {
            "outcome": outcome,
            "r_star": r_star, "d_star": d_star,
            "e_ult": e_ult, "bound_ratio": e_ult / r_star,
            "envelope_ratio": float(np.max(tr["V"][pos] / env)) if pos.any() else math.nan,
            "d_max": float(np.max(np.abs(tr["d"]))),
            "d_ult": d_ult, "d_bound_ratio": d_ult / d_star,
            "alpha_ult": float(np.max(np.abs(tr["alpha"][ult]))) if reached else math.nan,
            "speed_err_ult": float(np.max(np.abs(tr["vn"][ult] - vs))) if reached else math.nan,
            "slip_lat_max": float(np.max(np.abs(tr["sigma"][:, 0]))),
            "slip_max": float(np.max(np.linalg.norm(tr["sigma"], axis=1))),
            "sat_fraction": float(np.mean(tr["saturated"])),
            "u_max": float(max(np.max(np.abs(tr["u1"])), np.max(np.abs(tr["u2"])))),
        }
        summary["assumption1_held"] = bool(summary["slip_lat_max"] <= p["controller.xi"])
        # MODEL 3b: friction use and the share of samples beyond the magic peak.
        model = p["contact.model"]
        Fmax = self.robot.Fmax
        summary["friction_use_max"] = (float(np.max(np.abs(tr["F"]) / Fmax)) if model != "linear"
                                       else math.nan)
        if model == "magic":
            beyond = np.any(np.abs(tr["xF"]) > magic_peak(p["contact.C"]) * Fmax, axis=1)
            summary["beyond_peak_fraction"] = float(np.mean(beyond))
        else:
            summary["beyond_peak_fraction"] = math.nan
        # MODEL 6c: the per-run record of the sampling set-up, as used.
        summary["controller.rate"] = p["controller.rate"] if self.sampled else math.nan
        summary["controller.delay"] = p["controller.delay"]
        summary["sensor.position_sigma"] = p["sensor.position_sigma"]
        summary["sensor.heading_sigma"] = p["sensor.heading_sigma"]
        if self.path.corner_s is not None:
            first = (tr["s"] < self.path.length) & (np.abs(tr["s"] - self.path.corner_s) <= p["sim.corner_window"])
            summary["corner_dev"] = float(np.max(np.abs(tr["d"][first]))) if first.any() else math.nan
        else:
            summary["corner_dev"] = math.nan
        return summary


# =========================================================================
# Single-state evaluation (for reference vectors)
# =========================================================================
def evaluate_state(keys, state, t=0.0, s_prev=None, branch=None):
    """Everything at one state: projection (global search unless s_prev is
    given), commands, their time derivatives, torques, y'. state: dict with
    x1..mu3 or a 10-vector."""
    cl = ClosedLoop(keys)
    names = ["x1", "x2", "theta", "phi1", "phi2", "vn", "omega", "mu1", "mu2", "mu3"]
    y10 = np.array([state[k] for k in names]) if isinstance(state, dict) else np.asarray(state, float)
    x1, x2, th = y10[0], y10[1], y10[2]
    if s_prev is None:
        # No history: the global nearest foot point, s in the first lap.
        cands = cl.path.all_candidates(x1, x2, 0.0)
        if cl.path.closed:
            cands = [c for c in cands if c[2][1] == 0 or getattr(cl.path.pieces[c[2][0]], "full", False)]
        cands.sort(key=lambda c: c[0])
        cl.branch, cl.anchor = cands[0][2], cands[0][1]
        if cl.path.closed:                                   # report s in [0, length)
            if getattr(cl.path.pieces[cl.branch[0]], "full", False):
                cl.anchor = cl.anchor % cl.path.length
            elif cl.anchor < 0.0:
                cl.branch = (cl.branch[0], cl.branch[1] + 1)
                cl.anchor += cl.path.length
    else:
        cl.branch, cl.anchor = cl.path.project(x1, x2, s_prev, branch, cl.p["sim.projection_window"])
    if cl.law == "kanayama":
        # The reference piece: the one containing s_r(t) (t not at an event).
        cl.ref_branch = cl.path.locate(cl.s_ref0 + cl.p["controller.v_star"] * t)
    y = y10 if cl.eps > 0 else y10[:7]
    ydot = cl.rhs(t, y)
    smp = cl.sample(t, y, {"s": cl.anchor, "branch": cl.branch})
    out = {k: smp[k] for k in ("s", "d", "alpha", "kappa", "e2", "e3", "vn_c", "omega_c",
                               "dvn_c", "domega_c", "u1", "u2")}
    u, vc, dvc, qd, mu, raw, sat = cl.controls(t, y)
    out["vn_c_raw"], out["omega_c_raw"] = raw
    out["saturated"] = [bool(sat[0]), bool(sat[1])]
    out["ydot"] = [float(x) for x in ydot]
    if cl.eps == 0:
        out["mu_bar"] = [float(smp["mu1"]), float(smp["mu2"]), float(smp["mu3"])]
    if cl.law == "kanayama":
        for k in ("e_x", "e_y", "e_psi", "x_r", "y_r", "psi_r", "omega_r"):
            out[k] = smp[k]
        out["s_r"] = cl.s_ref0 + cl.p["controller.v_star"] * t
    return {k: (float(v) if isinstance(v, (float, np.floating)) else v) for k, v in out.items()}


TRAJ_COLUMNS = ["t", "x1", "x2", "theta", "phi1", "phi2", "vn", "omega", "mu1", "mu2", "mu3",
                "s", "d", "alpha", "e2", "e3", "V", "vn_c", "omega_c", "u1", "u2", "y1", "y2"]
# MODEL 6c: the last measurement (continuous mode: the exact state).
MEAS_COLUMNS = ["x1_meas", "x2_meas", "theta_meas"]
