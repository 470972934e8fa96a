// Reference paths and the curvilinear coordinates (s, d, α) of docs/MODEL.md
// section 4.
//
// A Path is a closed (or, for `line`, infinite) planar curve parameterized by
// arc length s and traversed towards increasing s. It is stored as a sequence
// of pieces (segments, circular arcs, cubic spline pieces); a sharp rhombus
// vertex is an arc of radius 0 (docs/MODEL.md section 4: its outer wedge projects
// onto the vertex, d = −|p − V|, γ ⟂ p − V, κ = 0 for the controller).
//
// Two operations matter to the simulator:
//  * `project`: the projection rules of docs/MODEL.md section 4 (warm start from
//    the last accepted s, window |s − s_prev| ≤ W, nearest wins, ties keep
//    the previous branch, global fallback). It returns the *branch* (piece and
//    lap) the point belongs to.
//  * `foot`: the foot point on one fixed branch, with that piece extended
//    smoothly beyond its ends. It is a template over the scalar so that the
//    controller can differentiate through it (dual numbers, docs/MODEL.md section 6):
//    the closed loop evaluates its right-hand side on a frozen branch and the
//    integrator restarts where `project` changes branch (docs/MODEL.md section 6a).
//
// s is unwrapped: on closed paths it keeps increasing from lap to lap, and a
// branch id is `lap · piece_count + piece`. Paths are immutable values;
// every method is const and thread-safe.
//
// Units: lengths (s, d, coordinates, radii) in m, angles in rad, κ in 1/m,
// κ' in 1/m². Any int is a valid branch (laps may be negative). A
// default-constructed Path has no pieces and must not be queried: only the
// factories (line, circle, rhombus, spline) make a usable one.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "slipbench/model/dual.hpp"

namespace slipbench {

inline constexpr double kPi = 3.14159265358979323846;

/// Maps an angle to [−π, π).
inline double wrap_angle(double a) {
  // The controller wraps α at every evaluation, nearly always already in
  // range: there fmod(b, 2π) is b exactly (fmod is exact), so skipping the
  // libm call gives the same result.
  const double b = a + kPi;
  if (b >= 0.0 && b < 2.0 * kPi) return b - kPi;
  // One turn out (a heading that has gone once round): fmod(b, 2π) is
  // b − 2π, exact by Sterbenz's lemma (2π ≤ b < 4π), and for −2π < b < 0
  // it is b, which the branch below then shifts by the same + 2π (at
  // b = −2π fmod gives −0 and no shift: −π all the same).
  if (b >= 2.0 * kPi && b < 4.0 * kPi) return (b - 2.0 * kPi) - kPi;
  if (b >= -2.0 * kPi && b < 0.0) return (b + 2.0 * kPi) - kPi;
  a = std::fmod(b, 2.0 * kPi);
  if (a < 0) a += 2.0 * kPi;
  return a - kPi;
}

/// The foot of a point on one branch: curvilinear coordinates and the local
/// geometry there. `gamma` is the tangent angle (not wrapped), `kappa` and
/// `dkappa` = κ, κ' as the controller must use them.
template <class T>
struct Foot {
  T s, d, gamma, kappa, dkappa;
  bool interior = true;  ///< the foot lies inside the piece (not on its extension)
};

/// Result of the projection rules.
struct Projection {
  int branch = 0;  ///< lap · piece_count + piece
  double s = 0, d = 0, gamma = 0, kappa = 0, dkappa = 0;
  bool fallback = false;  ///< nothing in the window: global search was used
};

/// One piece of a path. Arcs turn left (counter-clockwise); radius 0 is a
/// sharp vertex.
struct Piece {
  enum class Kind { kSegment, kArc, kCubic };
  Kind kind = Kind::kSegment;
  double s0 = 0;   ///< arc length at the start of the piece (first lap)
  double len = 0;  ///< arc length of the piece (∞ for the line; 0 for a vertex)
  // Segment: start point and tangent angle, with cos γ and sin γ: the foot
  // point needs them at every evaluation of the law, and computing them
  // there was one of four sincos calls per closed-loop right-hand side.
  double px = 0, py = 0, gamma = 0, cos_gamma = 1, sin_gamma = 0;
  // Arc: centre, radius, polar angle of the start point, swept angle (∞ for
  // a full circle, which then has no ends).
  double cx = 0, cy = 0, radius = 0, phi0 = 0, sweep = 0;
  // Cubic: P(t) = a0 + a1 t + a2 t² + a3 t³ for t ∈ [0, h] (chord-length
  // parameter, docs/MODEL.md section 4).
  double ax[4] = {0, 0, 0, 0}, ay[4] = {0, 0, 0, 0}, h = 0;
  /// Cubic: arc length from t = 0 to t = k·h/kArcPanels, k = 0..kArcPanels
  /// (Path::cubic_arclength integrates only from the nearest node).
  static constexpr int kArcPanels = 16;
  double arc[kArcPanels + 1] = {};
};

/// Position, tangent angle and curvature at an arc length.
struct PathPoint {
  double x, y, gamma, kappa;
};

/// The same over a scalar T (Dual: differentiated along s's tangent), for a
/// reference point moving along the path (docs/MODEL.md 5b, `kanayama`).
template <class T>
struct PathPointT {
  T x, y, gamma, kappa;
};

/// The path shapes of docs/MODEL.md section 4 (the study key path.kind, parsed
/// once into this enum: nothing downstream compares kind strings).
enum class PathKind { kRhombus, kCircle, kSpline, kLine };
/// "rhombus", "circle", "spline", "line".
const char* path_kind_name(PathKind k);

/// How smooth a path's curvature is, a property of its pieces (Path
/// computes it; nothing else decides it). It decides which Lemma 1
/// statistics a run enters (report.cpp): Lemma 1 assumes a continuous κ
/// (Assumptions 4 and 6); where κ jumps, ω_c jumps and the velocity loop
/// must absorb it (docs/MODEL.md 6); a sharp vertex breaks the law's hypotheses.
enum class Smoothness {
  kSmooth,      ///< κ continuous (circle, line, periodic C² spline: κ' may jump)
  kKappaJumps,  ///< κ jumps between pieces (a filleted rhombus's tangent points)
  kSharp,       ///< a zero-radius corner (κ is a Dirac there)
};
/// "smooth", "kappa_jumps", "sharp" (the /runs field path_smoothness).
const char* smoothness_name(Smoothness s);
/// The inverse of smoothness_name, decoding a stored field; an unknown name
/// is kSharp (left out of every Lemma 1 statistic, never guessed smooth).
Smoothness smoothness_from_name(const std::string& name);

/// A reference path: its pieces, the projection rules and the foot point
/// (see the top of this file). Built by the factories below; copyable value.
class Path {
 public:
  /// The x1 axis, κ = 0 (for tests).
  static Path line();
  /// Circle of radius Rc about the origin, P(0) = (Rc, 0), counter-clockwise.
  static Path circle(double Rc);
  /// Rhombus with diagonals diag1 (x) and diag2 (y), corner fillets of radius
  /// `fillet` ≥ 0, counter-clockwise, s = 0 at the middle of the straight
  /// part of side V0→V1. Throws std::invalid_argument if the fillet does not
  /// fit.
  static Path rhombus(double diag1, double diag2, double fillet);
  /// Closed C² cubic spline through the waypoints (periodic interpolant
  /// against cumulative chord length), s = 0 at the first waypoint. Throws
  /// std::invalid_argument for fewer than 3 points or coincident neighbours.
  static Path spline(const std::vector<std::pair<double, double>>& waypoints);

  PathKind kind() const { return kind_; }
  /// The smoothness class of the curvature (see Smoothness), from the pieces.
  Smoothness smoothness() const { return smoothness_; }
  bool closed() const { return closed_; }
  /// Length of one lap (∞ for the line).
  double length() const { return length_; }
  const std::vector<Piece>& pieces() const { return pieces_; }
  int piece_count() const { return static_cast<int>(pieces_.size()); }
  /// Arc length of the first corner (vertex V1 or the middle of its fillet),
  /// NaN for paths without corners.
  double first_corner_s() const { return first_corner_s_; }

  /// Position, γ and κ at arc length s (any lap).
  PathPoint at(double s) const;

  /// Position, γ (unwrapped on the piece) and κ at arc length s on one fixed
  /// branch, the piece extended smoothly beyond its ends (a segment
  /// continued straight, an arc as its circle, a spline piece's cubic as the
  /// same polynomial): docs/MODEL.md 5b's moving reference, which must not
  /// straddle a curvature jump within an interval. κ = 0 on a vertex. For
  /// T = Dual the tangent parts are the exact derivatives along s's tangent.
  template <class T>
  PathPointT<T> point_on(int branch, const T& s) const;
  /// The branch (lap · piece_count + piece) of a positive-length piece that
  /// contains s; on a joint, the piece that starts there.
  int branch_at(double s) const;
  /// Arc lengths of the pieces' starts on the first lap (every curvature
  /// jump is one; vertices included), ascending, in [s_begin, s_begin + length).
  std::vector<double> piece_starts() const;
  /// Projection rules of docs/MODEL.md section 4.3: the point (x, y), warm
  /// started from the last accepted (s_prev, branch_prev), searching
  /// |s − s_prev| ≤ window [m] (sim.projection_window) before the global
  /// fallback.
  Projection project(double x, double y, double s_prev, int branch_prev, double window) const;

  /// Foot on a fixed branch (piece extended beyond its ends). `s_hint` is the
  /// last accepted s: it resolves the 2π ambiguity of arcs and starts the
  /// spline Newton iteration. Exact (to rounding) for segments and arcs,
  /// Newton-converged for spline pieces; for T = Dual the tangent parts are
  /// the exact derivatives of the implicit foot point.
  template <class T>
  Foot<T> foot(int branch, const T& x, const T& y, double s_hint) const;

  /// True if the branch is a sharp vertex (a zero-radius arc), where the
  /// tangent angle is undefined at the vertex itself.
  bool is_vertex(int branch) const {
    const Piece& pc = pieces_[piece_of(branch)];
    return pc.kind == Piece::Kind::kArc && pc.radius == 0;
  }

  /// Largest |κ| on ≥ n sample points (for random-spline acceptance). If
  /// keep_max_abs_kappa(n) was called with the same n, the value it kept.
  double max_abs_kappa(int n = 10000) const;
  /// Computes max_abs_kappa(n) and keeps it for later calls with that n:
  /// the random spline's acceptance test computes it and simulate records
  /// it (path_kappa_max), 10000 arc-length inversions each time. The same
  /// number either way.
  double keep_max_abs_kappa(int n = 10000);
  /// True if the curve (sampled at n points) crosses itself.
  bool self_intersects(int n = 2000) const;

  /// Arc length of a spline piece from t = 0 to t (t may be outside [0, h]).
  static double cubic_arclength(const Piece& pc, double t);
  /// The same from a to b by the whole-piece rule (two 20-point panels).
  static double arclength_between(const Piece& pc, double a, double b);

 private:
  int piece_of(int branch) const;
  int lap_of(int branch) const;
  double lap_offset(int branch) const;
  template <class T>
  Foot<T> piece_foot(const Piece& pc, const T& x, const T& y, double s_hint) const;
  double cubic_newton(const Piece& pc, double x, double y, double t0) const;
  /// The cubic's parameter t at arc length `ds` from its start (any real ds).
  static double cubic_param_at(const Piece& pc, double ds);
  void classify();

  PathKind kind_ = PathKind::kLine;
  Smoothness smoothness_ = Smoothness::kSmooth;
  bool closed_ = true;
  double length_ = 0;
  double first_corner_s_ = std::numeric_limits<double>::quiet_NaN();
  int kept_kappa_n_ = 0;  // keep_max_abs_kappa's n (0: none kept)
  double kept_kappa_ = 0;
  std::vector<Piece> pieces_;
};

// ---------------------------------------------------------------------------
// Template implementation.

/// Random-spline waypoints whose radial offsets may be study keys
/// (path.w1 ... path.w12).
inline constexpr int kSearchableWaypoints = 12;

/// The [path] keys (docs/INTERFACE.md 3.2; docs/MODEL.md 4.2).
struct PathSpec {
  PathKind kind = PathKind::kRhombus;               ///< path.kind (rhombus, circle, spline, line)
  double diag1 = 6.28, diag2 = 6.28, fillet = 0.0;  ///< rhombus [m]
  double radius = 3.0;                              ///< circle [m]
  std::string waypoints;                            ///< "x y; x y; ..." (spline); empty: random
  /// The waypoints parsed, once, when path.waypoints is set (the study
  /// layer's parse_waypoints): build_path never reads the text.
  std::vector<std::pair<double, double>> points;
  int spline_points = 8;
  double spline_radius = 3.0, spline_jitter = 0.2, kappa_max = 2.0;
  /// path.wK: waypoint K's radial offset in units of spline_jitter, in
  /// [−1, 1] (radius spline_radius·(1 + spline_jitter·wK)); NaN (unset): drawn
  /// from the run's stream. With them a spline's shape is a point of the
  /// study's parameter space, so search and sampling share it.
  std::array<double, kSearchableWaypoints> w{NAN, NAN, NAN, NAN, NAN, NAN,
                                             NAN, NAN, NAN, NAN, NAN, NAN};
};

/// The path of a run's [path] keys (docs/MODEL.md 4): line, circle,
/// rhombus, or a spline through the given waypoints or a random one drawn
/// from the run's stream `stream_seed` (waypoints at angles 2πk/n with
/// jittered radii, redrawn until |κ| ≤ kappa_max and the curve is simple;
/// a waypoint whose offset is a study key, path.wK, keeps it). nullopt, with
/// the reason in `why`, for a path that cannot be built (an invalid
/// scenario). Pure function.
std::optional<Path> build_path(const PathSpec& spec, std::uint64_t stream_seed, std::string& why);

namespace detail {
template <class T>
inline void cubic_eval(const Piece& pc, const T& t, T& x, T& y, T& dx, T& dy, T& ddx, T& ddy,
                       T& dddx, T& dddy) {
  x = pc.ax[0] + t * (pc.ax[1] + t * (pc.ax[2] + t * pc.ax[3]));
  y = pc.ay[0] + t * (pc.ay[1] + t * (pc.ay[2] + t * pc.ay[3]));
  dx = pc.ax[1] + t * (2.0 * pc.ax[2] + t * (3.0 * pc.ax[3]));
  dy = pc.ay[1] + t * (2.0 * pc.ay[2] + t * (3.0 * pc.ay[3]));
  ddx = 2.0 * pc.ax[2] + t * (6.0 * pc.ax[3]);
  ddy = 2.0 * pc.ay[2] + t * (6.0 * pc.ay[3]);
  dddx = T(6.0 * pc.ax[3]);
  dddy = T(6.0 * pc.ay[3]);
}
}  // namespace detail

template <class T>
Foot<T> Path::piece_foot(const Piece& pc, const T& x, const T& y, double s_hint) const {
  using std::atan2;
  using std::hypot;
  using std::sqrt;
  Foot<T> f;
  switch (pc.kind) {
    case Piece::Kind::kSegment: {
      const double c = pc.cos_gamma, sn = pc.sin_gamma;
      const T rx = x - pc.px, ry = y - pc.py;
      const T along = rx * c + ry * sn;
      f.s = pc.s0 + along;
      f.d = ry * c - rx * sn;
      f.gamma = T(pc.gamma);
      f.kappa = T(0.0);
      f.dkappa = T(0.0);
      const double a = value(along);
      // Ends are shared by two pieces: a relative tolerance keeps a point that
      // sits on a joint (up to rounding) interior to both, so the projection's
      // tie rule, not rounding noise, decides its branch.
      const double tol = 1e-12 * (1.0 + std::abs(pc.s0));
      f.interior = a >= -tol && a <= pc.len + tol;
      return f;
    }
    case Piece::Kind::kArc: {
      const T rx = x - pc.cx, ry = y - pc.cy;
      const T phi = atan2(ry, rx);
      // Unwrap the polar angle relative to the start angle: full circles
      // follow the hint (s is unwrapped), partial arcs centre on their middle.
      double centre;
      if (std::isinf(pc.sweep)) {
        centre = (s_hint - pc.s0) / pc.radius;
      } else {
        centre = 0.5 * pc.sweep;
      }
      double delta = value(phi) - pc.phi0;
      const double k = std::floor((delta - centre + kPi) / (2.0 * kPi));
      const double shift = -pc.phi0 - 2.0 * kPi * k;
      const T dphi = phi + shift;  // phi − phi0 − 2πk
      f.s = pc.s0 + pc.radius * dphi;
      f.d = pc.radius - hypot(rx, ry);
      f.gamma = phi + (0.5 * kPi - 2.0 * kPi * k);  // tangent of a CCW arc, unwrapped
      f.kappa = T(pc.radius > 0 ? 1.0 / pc.radius : 0.0);
      f.dkappa = T(0.0);
      const double dv = value(dphi);
      f.interior = std::isinf(pc.sweep) || (dv >= -1e-12 && dv <= pc.sweep + 1e-12);
      return f;
    }
    case Piece::Kind::kCubic: {
      double t0;
      if (s_hint >= pc.s0 && s_hint <= pc.s0 + pc.len)
        t0 = pc.h * (s_hint - pc.s0) / pc.len;
      else
        t0 = (s_hint < pc.s0) ? 0.0 : pc.h;
      const double ts = cubic_newton(pc, value(x), value(y), t0);
      // Newton steps in T at the converged root: the value part stays the
      // root, the derivative parts become the implicit-function derivatives.
      // Each step doubles the order of the derivatives it makes exact: one
      // for a Dual (first derivatives), two for a DualJet (its mixed second
      // derivatives).
      T t(ts);
      if constexpr (!kIsPlain<T>) {
        double px, py, dx, dy, ddx, ddy, d3x, d3y;
        detail::cubic_eval<double>(pc, ts, px, py, dx, dy, ddx, ddy, d3x, d3y);
        const double gprime = dx * dx + dy * dy + (px - value(x)) * ddx + (py - value(y)) * ddy;
        const T g = (px - x) * dx + (py - y) * dy;
        t = T(ts) - g / gprime;
        if constexpr (!std::is_same_v<T, Dual>) {
          T qx, qy, ex, ey, eex, eey, e3x, e3y;
          detail::cubic_eval<T>(pc, t, qx, qy, ex, ey, eex, eey, e3x, e3y);
          const T g2 = (qx - x) * ex + (qy - y) * ey;
          const T gp2 = ex * ex + ey * ey + (qx - x) * eex + (qy - y) * eey;
          // Its value and rate are the first step's residuals (rounding):
          // dropped, t's value and rate are a Dual's.
          T corr = g2 / gp2;
          drop_value_and_rate(corr);
          t = t - corr;
        }
      }
      T px, py, dx, dy, ddx, ddy, d3x, d3y;
      detail::cubic_eval<T>(pc, t, px, py, dx, dy, ddx, ddy, d3x, d3y);
      const T sp2 = dx * dx + dy * dy;
      const T sp = sqrt(sp2);
      const T cr = dx * ddy - dy * ddx;
      const T sp3 = sp2 * sp;
      f.gamma = atan2(dy, dx);
      f.d = ((y - py) * dx - (x - px) * dy) / sp;
      f.kappa = cr / sp3;
      // κ' = dκ/ds = (dκ/dt)/|P'|.
      const T dcr = dx * d3y - dy * d3x;
      const T dot = dx * ddx + dy * ddy;
      f.dkappa = (dcr / sp3 - 3.0 * cr * dot / (sp3 * sp2)) / sp;
      // s(t): value by quadrature, derivative |P'(t)|·ṫ.
      const double sv = pc.s0 + cubic_arclength(pc, ts);
      if constexpr (kIsPlain<T>) {
        f.s = sv;
      } else if constexpr (std::is_same_v<T, Dual>) {
        f.s = T(sv, value(sp) * tangent(t));
      } else {
        // s(ts + δ) to second order in δ = t − ts (a DualJet's δ³ = 0):
        // s' = |P'|, s'' = (P'·P'')/|P'|.
        const double sp0 = value(sp);
        const double sp1 = value(dot) / sp0;
        // δ's value is the first Newton step's (rounding) and is dropped:
        // f.s's value is then sv and its rate |P'|·ṫ, as a Dual's.
        T delta = t - ts;
        drop_value(delta);
        f.s = sv + delta * (sp0 + (0.5 * sp1) * delta);
      }
      f.interior = ts >= -1e-12 * pc.h && ts <= pc.h * (1.0 + 1e-12);
      return f;
    }
  }
  return f;
}

template <class T>
PathPointT<T> Path::point_on(int branch, const T& s) const {
  using std::atan2;
  using std::cos;
  using std::sin;
  using std::sqrt;
  const Piece& pc = pieces_[piece_of(branch)];
  const T ds = s - (lap_offset(branch) + pc.s0);
  switch (pc.kind) {
    case Piece::Kind::kSegment: {
      const double c = pc.cos_gamma, sn = pc.sin_gamma;
      return {pc.px + ds * c, pc.py + ds * sn, T(pc.gamma), T(0.0)};
    }
    case Piece::Kind::kArc: {
      if (pc.radius == 0) return {T(pc.cx), T(pc.cy), T(pc.phi0 + 0.5 * kPi), T(0.0)};
      const T phi = pc.phi0 + ds / pc.radius;
      return {pc.cx + pc.radius * cos(phi), pc.cy + pc.radius * sin(phi), phi + 0.5 * kPi,
              T(1.0 / pc.radius)};
    }
    case Piece::Kind::kCubic: {
      const double tv = cubic_param_at(pc, value(ds));
      T t(tv);
      if constexpr (!kIsPlain<T>) {
        // One Newton step in T at the root: dt/ds = 1/|P'(t)|.
        double px, py, dx, dy, ddx, ddy, d3x, d3y;
        detail::cubic_eval<double>(pc, tv, px, py, dx, dy, ddx, ddy, d3x, d3y);
        const double sp0 = std::hypot(dx, dy);
        t = T(tv) + (ds - value(ds)) / sp0;
        if constexpr (!std::is_same_v<T, Dual>) {
          // A second one for the mixed second derivatives, with the arc
          // length s(tv + δ) − s(tv) = δ(|P'| + ½ δ (P'·P'')/|P'|) (δ³ = 0).
          const double sp1 = (dx * ddx + dy * ddy) / sp0;
          const T delta = t - tv;
          const T resid = delta * (sp0 + (0.5 * sp1) * delta) - (ds - value(ds));
          T qx, qy, ex, ey, eex, eey, e3x, e3y;
          detail::cubic_eval<T>(pc, t, qx, qy, ex, ey, eex, eey, e3x, e3y);
          T corr = resid / sqrt(ex * ex + ey * ey);
          drop_value_and_rate(corr);  // as in piece_foot: t's value and rate are a Dual's
          t = t - corr;
        }
      }
      T px, py, dx, dy, ddx, ddy, d3x, d3y;
      detail::cubic_eval<T>(pc, t, px, py, dx, dy, ddx, ddy, d3x, d3y);
      const T sp2 = dx * dx + dy * dy;
      return {px, py, atan2(dy, dx), (dx * ddy - dy * ddx) / (sp2 * sqrt(sp2))};
    }
  }
  return {T(0.0), T(0.0), T(0.0), T(0.0)};
}

template <class T>
Foot<T> Path::foot(int branch, const T& x, const T& y, double s_hint) const {
  const double off = lap_offset(branch);
  Foot<T> f = piece_foot(pieces_[piece_of(branch)], x, y, s_hint - off);
  f.s = f.s + off;
  return f;
}

}  // namespace slipbench
