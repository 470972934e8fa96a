#include "slipbench/model/path.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <boost/math/quadrature/gauss.hpp>
#include <stdexcept>

#include "slipbench/util/rng.hpp"

namespace slipbench {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
// Two candidates closer than this are a tie: the previous branch is kept.
constexpr double kTieTol = 1e-12;
}  // namespace

const char* path_kind_name(PathKind k) {
  switch (k) {
    case PathKind::kRhombus:
      return "rhombus";
    case PathKind::kCircle:
      return "circle";
    case PathKind::kSpline:
      return "spline";
    case PathKind::kLine:
      return "line";
  }
  return "?";
}

const char* smoothness_name(Smoothness s) {
  switch (s) {
    case Smoothness::kSmooth:
      return "smooth";
    case Smoothness::kKappaJumps:
      return "kappa_jumps";
    case Smoothness::kSharp:
      return "sharp";
  }
  return "?";
}

Smoothness smoothness_from_name(const std::string& name) {
  for (Smoothness s : {Smoothness::kSmooth, Smoothness::kKappaJumps})
    if (name == smoothness_name(s)) return s;
  return Smoothness::kSharp;
}

void Path::classify() {
  // From the pieces alone: a zero-radius arc is a sharp corner; otherwise κ
  // at each joint (end of a piece vs start of the next) decides.
  auto kappa_at = [](const Piece& pc, bool end) {
    switch (pc.kind) {
      case Piece::Kind::kSegment:
        return 0.0;
      case Piece::Kind::kArc:
        return pc.radius > 0 ? 1.0 / pc.radius : 0.0;
      case Piece::Kind::kCubic: {
        double px, py, dx, dy, ddx, ddy, d3x, d3y;
        detail::cubic_eval<double>(pc, end ? pc.h : 0.0, px, py, dx, dy, ddx, ddy, d3x, d3y);
        const double sp = std::hypot(dx, dy);
        return (dx * ddy - dy * ddx) / (sp * sp * sp);
      }
    }
    return 0.0;
  };
  smoothness_ = Smoothness::kSmooth;
  const int n = piece_count();
  for (int i = 0; i < n; ++i) {
    const Piece& a = pieces_[i];
    if (a.kind == Piece::Kind::kArc && a.radius == 0) {
      smoothness_ = Smoothness::kSharp;
      return;
    }
    if (!closed_ && i + 1 == n) break;
    const Piece& b = pieces_[(i + 1) % n];
    if (n == 1 && std::isinf(a.sweep)) break;  // a full circle has no joint
    const double ka = kappa_at(a, true), kb = kappa_at(b, false);
    if (std::abs(ka - kb) > 1e-9 * std::max({1.0, std::abs(ka), std::abs(kb)}))
      smoothness_ = Smoothness::kKappaJumps;
  }
}

int Path::branch_at(double s) const {
  const int n = piece_count();
  if (n == 1) return 0;
  const double s_begin = pieces_.front().s0;
  const double lapf = std::floor((s - s_begin) / length_);
  const double sl = s - lapf * length_;
  int piece = n - 1;
  for (int i = 0; i < n; ++i) {
    const Piece& q = pieces_[i];
    if (q.len > 0 && sl >= q.s0 && sl < q.s0 + q.len) {
      piece = i;
      break;
    }
  }
  return static_cast<int>(lapf) * n + piece;
}

std::vector<double> Path::piece_starts() const {
  std::vector<double> v;
  for (const Piece& q : pieces_) v.push_back(q.s0);
  return v;
}

double Path::cubic_param_at(const Piece& pc, double ds) {
  // Newton on s(t) = ds (s' = |P'| > 0); the start interpolates the arc
  // length table linearly (inside the piece) or is the linear guess.
  double t = pc.h * ds / pc.len;
  if (ds > 0 && ds < pc.len) {
    constexpr int P = Piece::kArcPanels;
    int k = static_cast<int>(std::upper_bound(pc.arc, pc.arc + P + 1, ds) - pc.arc) - 1;
    k = std::clamp(k, 0, P - 1);
    const double w = (ds - pc.arc[k]) / (pc.arc[k + 1] - pc.arc[k]);
    t = pc.h * (k + w) / P;
  }
  for (int it = 0; it < 50; ++it) {
    double px, py, dx, dy, ddx, ddy, d3x, d3y;
    detail::cubic_eval<double>(pc, t, px, py, dx, dy, ddx, ddy, d3x, d3y);
    const double step = (cubic_arclength(pc, t) - ds) / std::hypot(dx, dy);
    t -= step;
    if (std::abs(step) < 1e-15 * (1.0 + pc.h)) break;
  }
  return t;
}

Path Path::line() {
  Path p;
  p.kind_ = PathKind::kLine;
  p.closed_ = false;
  p.length_ = kInf;
  Piece pc;
  pc.kind = Piece::Kind::kSegment;
  pc.s0 = 0;
  pc.len = kInf;
  p.pieces_.push_back(pc);
  return p;
}

Path Path::circle(double Rc) {
  if (!(Rc > 0) || !std::isfinite(Rc)) throw std::invalid_argument("circle radius must be > 0");
  Path p;
  p.kind_ = PathKind::kCircle;
  p.length_ = 2.0 * kPi * Rc;
  Piece pc;
  pc.kind = Piece::Kind::kArc;
  pc.radius = Rc;
  pc.phi0 = 0;
  pc.sweep = kInf;
  pc.s0 = 0;
  pc.len = p.length_;
  p.pieces_.push_back(pc);
  return p;
}

Path Path::rhombus(double diag1, double diag2, double fillet) {
  if (!(diag1 > 0) || !(diag2 > 0) || !std::isfinite(diag1) || !std::isfinite(diag2))
    throw std::invalid_argument("rhombus diagonals must be > 0");
  if (!(fillet >= 0) || !std::isfinite(fillet))
    throw std::invalid_argument("rhombus fillet must be >= 0");
  const double V[4][2] = {{diag1 / 2, 0}, {0, diag2 / 2}, {-diag1 / 2, 0}, {0, -diag2 / 2}};
  double side_gamma[4], side_len[4], turn[4], tlen[4];
  for (int k = 0; k < 4; ++k) {
    const int n = (k + 1) % 4;
    side_gamma[k] = std::atan2(V[n][1] - V[k][1], V[n][0] - V[k][0]);
    side_len[k] = std::hypot(V[n][1] - V[k][1], V[n][0] - V[k][0]);
  }
  // turn[k]: the left turn at vertex V_k, from side k−1 to side k.
  for (int k = 0; k < 4; ++k) {
    turn[k] = wrap_angle(side_gamma[k] - side_gamma[(k + 3) % 4]);
    tlen[k] = fillet * std::tan(0.5 * turn[k]);
  }
  double straight[4];
  for (int k = 0; k < 4; ++k) {
    straight[k] = side_len[k] - tlen[k] - tlen[(k + 1) % 4];
    if (straight[k] < 0)
      throw std::invalid_argument("rhombus fillet radius too large for its sides");
  }
  Path p;
  p.kind_ = PathKind::kRhombus;
  double s = -0.5 * straight[0];
  for (int k = 0; k < 4; ++k) {
    const int n = (k + 1) % 4;
    const double c = std::cos(side_gamma[k]), sn = std::sin(side_gamma[k]);
    Piece seg;
    seg.kind = Piece::Kind::kSegment;
    seg.px = V[k][0] + tlen[k] * c;
    seg.py = V[k][1] + tlen[k] * sn;
    seg.gamma = side_gamma[k];
    seg.cos_gamma = c;
    seg.sin_gamma = sn;
    seg.s0 = s;
    seg.len = straight[k];
    p.pieces_.push_back(seg);
    s += straight[k];
    // Fillet (or zero-radius vertex) at V_n, from side k to side n.
    Piece arc;
    arc.kind = Piece::Kind::kArc;
    arc.radius = fillet;
    const double t1x = V[n][0] - tlen[n] * c, t1y = V[n][1] - tlen[n] * sn;
    arc.cx = t1x - fillet * sn;  // left normal of side k
    arc.cy = t1y + fillet * c;
    arc.phi0 = side_gamma[k] - 0.5 * kPi;
    arc.sweep = turn[n];
    arc.s0 = s;
    arc.len = fillet * turn[n];
    p.pieces_.push_back(arc);
    if (k == 0) p.first_corner_s_ = s + 0.5 * arc.len;
    s += arc.len;
  }
  p.length_ = s + 0.5 * straight[0];
  p.classify();
  return p;
}

Path Path::spline(const std::vector<std::pair<double, double>>& wp) {
  const int n = static_cast<int>(wp.size());
  if (n < 3) throw std::invalid_argument("spline needs at least 3 waypoints");
  std::vector<double> h(n);
  for (int k = 0; k < n; ++k) {
    const auto& a = wp[k];
    const auto& b = wp[(k + 1) % n];
    h[k] = std::hypot(b.first - a.first, b.second - a.second);
    if (!(h[k] > 1e-9)) throw std::invalid_argument("spline waypoints must be distinct");
  }
  // Periodic C² cubic spline: second derivatives M_k from the cyclic system
  // h_{k−1} M_{k−1} + 2(h_{k−1}+h_k) M_k + h_k M_{k+1} = 6(Δ_k − Δ_{k−1}).
  Eigen::MatrixXd Amat = Eigen::MatrixXd::Zero(n, n);
  Eigen::MatrixXd rhs(n, 2);
  for (int k = 0; k < n; ++k) {
    const int km = (k + n - 1) % n, kp = (k + 1) % n;
    Amat(k, km) += h[km];
    Amat(k, k) += 2.0 * (h[km] + h[k]);
    Amat(k, kp) += h[k];
    for (int c = 0; c < 2; ++c) {
      const double yk = c ? wp[k].second : wp[k].first;
      const double ykp = c ? wp[kp].second : wp[kp].first;
      const double ykm = c ? wp[km].second : wp[km].first;
      rhs(k, c) = 6.0 * ((ykp - yk) / h[k] - (yk - ykm) / h[km]);
    }
  }
  const Eigen::MatrixXd Msec = Amat.partialPivLu().solve(rhs);
  Path p;
  p.kind_ = PathKind::kSpline;
  double s = 0;
  for (int k = 0; k < n; ++k) {
    const int kp = (k + 1) % n;
    Piece pc;
    pc.kind = Piece::Kind::kCubic;
    pc.h = h[k];
    for (int c = 0; c < 2; ++c) {
      double* a = c ? pc.ay : pc.ax;
      const double yk = c ? wp[k].second : wp[k].first;
      const double ykp = c ? wp[kp].second : wp[kp].first;
      const double Mk = Msec(k, c), Mkp = Msec(kp, c);
      a[0] = yk;
      a[1] = (ykp - yk) / h[k] - h[k] * (2.0 * Mk + Mkp) / 6.0;
      a[2] = 0.5 * Mk;
      a[3] = (Mkp - Mk) / (6.0 * h[k]);
    }
    pc.s0 = s;
    // The arc length table: each panel by the whole-piece rule's accuracy
    // (two 20-point panels), accumulated.
    pc.arc[0] = 0.0;
    for (int q = 1; q <= Piece::kArcPanels; ++q)
      pc.arc[q] = pc.arc[q - 1] + arclength_between(pc, pc.h * (q - 1) / Piece::kArcPanels,
                                                    pc.h * q / Piece::kArcPanels);
    pc.len = pc.arc[Piece::kArcPanels];
    s += pc.len;
    p.pieces_.push_back(pc);
  }
  p.length_ = s;
  p.classify();
  return p;
}

namespace {
double cubic_speed(const Piece& pc, double u) {
  const double dx = pc.ax[1] + u * (2.0 * pc.ax[2] + u * (3.0 * pc.ax[3]));
  const double dy = pc.ay[1] + u * (2.0 * pc.ay[2] + u * (3.0 * pc.ay[3]));
  return std::sqrt(dx * dx + dy * dy);
}
}  // namespace

double Path::arclength_between(const Piece& pc, double a, double b) {
  // |P'(t)| is the square root of a positive quartic, analytic on the piece:
  // two 20-point Gauss–Legendre panels integrate it to rounding over the
  // whole piece (checked against adaptive Gauss–Kronrod in
  // tests/model/path_test.cpp), hence over any part of it.
  auto speed = [&pc](double u) { return cubic_speed(pc, u); };
  using G = boost::math::quadrature::gauss<double, 20>;
  const double m = 0.5 * (a + b);
  return G::integrate(speed, a, m) + G::integrate(speed, m, b);
}

double Path::cubic_arclength(const Piece& pc, double t) {
  constexpr int P = Piece::kArcPanels;
  if (!(t >= 0.0 && t <= pc.h) || pc.arc[P] == 0.0) return arclength_between(pc, 0.0, t);
  // From the table's node below t: one 10-point Gauss–Legendre panel on at
  // most h/16, an eighth of the whole-piece rule's panels (Gauss quadrature
  // converges geometrically in the ratio of the panel to the distance of the
  // integrand's complex singularities, so the shorter panel needs fewer
  // nodes; tests/model/path_test.cpp checks 1e-13 against adaptive
  // Gauss–Kronrod): 10 square roots instead of 40 per foot point.
  const int k = std::min(static_cast<int>(t / pc.h * P), P - 1);
  const double tk = pc.h * k / P;
  auto speed = [&pc](double u) { return cubic_speed(pc, u); };
  using G = boost::math::quadrature::gauss<double, 10>;
  return pc.arc[k] + G::integrate(speed, tk, t);
}

double Path::cubic_newton(const Piece& pc, double x, double y, double t0) const {
  auto run = [&](double t, double& tout) {
    for (int it = 0; it < 60; ++it) {
      double px, py, dx, dy, ddx, ddy, d3x, d3y;
      detail::cubic_eval<double>(pc, t, px, py, dx, dy, ddx, ddy, d3x, d3y);
      const double g = (px - x) * dx + (py - y) * dy;
      double gp = dx * dx + dy * dy + (px - x) * ddx + (py - y) * ddy;
      const double sp2 = dx * dx + dy * dy;
      if (!(gp > 0.1 * sp2)) gp = sp2;  // far from a minimum: damped (gradient) step
      double step = g / gp;
      const double cap = 0.5 * pc.h;
      step = std::clamp(step, -cap, cap);
      t -= step;
      if (std::abs(step) <= 1e-15 * (1.0 + pc.h)) {
        tout = t;
        return true;
      }
    }
    tout = t;
    return false;
  };
  double t;
  if (run(t0, t)) return t;
  // Restart from the best of a coarse sample over the extended piece.
  double best_t = 0, best_d = kInf;
  for (int i = 0; i <= 40; ++i) {
    const double u = pc.h * (-0.5 + 2.0 * i / 40.0);
    double px, py, dx, dy, ddx, ddy, d3x, d3y;
    detail::cubic_eval<double>(pc, u, px, py, dx, dy, ddx, ddy, d3x, d3y);
    const double dd = (px - x) * (px - x) + (py - y) * (py - y);
    if (dd < best_d) {
      best_d = dd;
      best_t = u;
    }
  }
  run(best_t, t);
  return t;
}

int Path::piece_of(int branch) const {
  const int n = piece_count();
  return ((branch % n) + n) % n;
}
int Path::lap_of(int branch) const {
  const int n = piece_count();
  return (branch - piece_of(branch)) / n;
}
double Path::lap_offset(int branch) const {
  if (piece_count() == 1) return 0.0;
  return lap_of(branch) * length_;
}

PathPoint Path::at(double s) const {
  if (kind_ == PathKind::kLine) return {s, 0.0, 0.0, 0.0};
  const double s_begin = pieces_.front().s0;
  const double lap = std::floor((s - s_begin) / length_);
  const double sl = s - lap * length_;
  const Piece* pc = &pieces_.back();
  for (const auto& q : pieces_)
    if (sl >= q.s0 && sl < q.s0 + q.len) {
      pc = &q;
      break;
    }
  const double ds = sl - pc->s0;
  switch (pc->kind) {
    case Piece::Kind::kSegment:
      return {pc->px + ds * pc->cos_gamma, pc->py + ds * pc->sin_gamma, pc->gamma, 0.0};
    case Piece::Kind::kArc: {
      const double phi = pc->phi0 + (pc->radius > 0 ? ds / pc->radius : 0.0);
      return {pc->cx + pc->radius * std::cos(phi), pc->cy + pc->radius * std::sin(phi),
              phi + 0.5 * kPi, pc->radius > 0 ? 1.0 / pc->radius : 0.0};
    }
    case Piece::Kind::kCubic: {
      const double t = cubic_param_at(*pc, ds);
      double px, py, dx, dy, ddx, ddy, d3x, d3y;
      detail::cubic_eval<double>(*pc, t, px, py, dx, dy, ddx, ddy, d3x, d3y);
      const double sp = std::hypot(dx, dy);
      return {px, py, std::atan2(dy, dx), (dx * ddy - dy * ddx) / (sp * sp * sp)};
    }
  }
  return {0, 0, 0, 0};
}

Projection Path::project(double x, double y, double s_prev, int branch_prev, double window) const {
  auto make = [](int b, const Foot<double>& f, bool fb) {
    Projection p;
    p.branch = b;
    p.s = f.s;
    p.d = f.d;
    p.gamma = f.gamma;
    p.kappa = f.kappa;
    p.dkappa = f.dkappa;
    p.fallback = fb;
    return p;
  };
  if (piece_count() == 1) return make(0, foot<double>(0, x, y, s_prev), false);

  const int n = piece_count();
  const double s_begin = pieces_.front().s0;
  const int lap_prev = static_cast<int>(std::floor((s_prev - s_begin) / length_));
  // Branch ids of earlier laps are negative: `found` says whether `best` is set.
  int best = 0;
  bool found = false;
  double best_dist = kInf, prev_dist = kInf;
  Foot<double> best_foot{}, prev_foot{};
  for (int lap = lap_prev - 1; lap <= lap_prev + 1; ++lap) {
    for (int i = 0; i < n; ++i) {
      const Piece& pc = pieces_[i];
      const double lo = pc.s0 + lap * length_, hi = lo + pc.len;
      if (hi < s_prev - window || lo > s_prev + window) continue;
      const int b = lap * n + i;
      const Foot<double> f = foot<double>(b, x, y, s_prev);
      if (!f.interior || std::abs(f.s - s_prev) > window) continue;
      const double dist = std::abs(f.d);
      if (dist < best_dist) {
        best_dist = dist;
        best = b;
        best_foot = f;
        found = true;
      }
      if (b == branch_prev) {
        prev_dist = dist;
        prev_foot = f;
      }
    }
  }
  if (found) {
    if (prev_dist <= best_dist + kTieTol) return make(branch_prev, prev_foot, false);
    return make(best, best_foot, false);
  }
  // Global fallback: the nearest interior foot anywhere on the lap nearest to
  // s_prev; if no foot is interior, the nearest piece end.
  for (int i = 0; i < n; ++i) {
    for (int lap = lap_prev - 1; lap <= lap_prev + 1; ++lap) {
      const int b = lap * n + i;
      const Foot<double> f = foot<double>(b, x, y, s_prev);
      if (!f.interior) continue;
      const double dist = std::abs(f.d);
      if (dist < best_dist - kTieTol || (std::abs(dist - best_dist) <= kTieTol && found &&
                                         std::abs(f.s - s_prev) < std::abs(best_foot.s - s_prev))) {
        best_dist = dist;
        best = b;
        best_foot = f;
        found = true;
      }
    }
  }
  if (!found) {
    for (int i = 0; i < n; ++i) {
      const PathPoint a = at(pieces_[i].s0 + lap_prev * length_);
      const double dist = std::hypot(x - a.x, y - a.y);
      if (dist < best_dist) {
        best_dist = dist;
        best = lap_prev * n + i;
      }
    }
    best_foot = foot<double>(best, x, y, s_prev);
  }
  return make(best, best_foot, true);
}

double Path::keep_max_abs_kappa(int n) {
  kept_kappa_n_ = 0;
  kept_kappa_ = max_abs_kappa(n);
  kept_kappa_n_ = n;
  return kept_kappa_;
}

double Path::max_abs_kappa(int n) const {
  if (n == kept_kappa_n_) return kept_kappa_;
  if (kind_ == PathKind::kLine) return 0.0;
  double m = 0;
  for (int i = 0; i < n; ++i) m = std::max(m, std::abs(at(length_ * i / n).kappa));
  return m;
}

bool Path::self_intersects(int n) const {
  if (!closed_) return false;
  std::vector<std::pair<double, double>> pts(n);
  for (int i = 0; i < n; ++i) {
    const PathPoint a = at(length_ * i / n);
    pts[i] = {a.x, a.y};
  }
  // Fast accept: a polar angle about the centroid that increases
  // monotonically through exactly one turn means a simple (star-shaped) curve.
  double cx = 0, cy = 0;
  for (const auto& q : pts) {
    cx += q.first / n;
    cy += q.second / n;
  }
  double total = 0;
  bool monotone = true;
  for (int i = 0; i < n; ++i) {
    const auto& a = pts[i];
    const auto& b = pts[(i + 1) % n];
    const double da = wrap_angle(std::atan2(b.second - cy, b.first - cx) -
                                 std::atan2(a.second - cy, a.first - cx));
    if (da <= 0) monotone = false;
    total += da;
  }
  if (monotone && std::abs(total - 2.0 * kPi) < 1e-6) return false;
  // Otherwise test every pair of non-adjacent chords.
  auto orient = [](const std::pair<double, double>& a, const std::pair<double, double>& b,
                   const std::pair<double, double>& c) {
    return (b.first - a.first) * (c.second - a.second) -
           (b.second - a.second) * (c.first - a.first);
  };
  for (int i = 0; i < n; ++i) {
    const auto& a = pts[i];
    const auto& b = pts[(i + 1) % n];
    for (int j = i + 2; j < n; ++j) {
      if (i == 0 && j == n - 1) continue;
      const auto& c = pts[j];
      const auto& d = pts[(j + 1) % n];
      if (orient(a, b, c) * orient(a, b, d) < 0 && orient(c, d, a) * orient(c, d, b) < 0)
        return true;
    }
  }
  return false;
}

std::optional<Path> build_path(const PathSpec& p, std::uint64_t stream_seed, std::string& why) {
  try {
    switch (p.kind) {
      case PathKind::kLine:
        return Path::line();
      case PathKind::kCircle:
        return Path::circle(p.radius);
      case PathKind::kRhombus:
        return Path::rhombus(p.diag1, p.diag2, p.fillet);
      case PathKind::kSpline:
        break;
    }
    {
      if (!p.points.empty()) return Path::spline(p.points);
      // Random spline (docs/MODEL.md 4): waypoints at angles 2πk/n with jittered
      // radii from the run's own stream, redrawn until |κ| ≤ kappa_max and
      // the curve is simple.
      // A waypoint whose offset is a study key (path.wK) keeps it: only the
      // others are redrawn, and a spline fully given by keys that breaks
      // kappa_max or crosses itself is an invalid scenario, not redrawn.
      Stream rng(stream_seed);
      bool any_drawn = false;
      for (int attempt = 0; attempt < 1000; ++attempt) {
        std::vector<std::pair<double, double>> wp(p.spline_points);
        for (int k = 0; k < p.spline_points; ++k) {
          const double ang = 2.0 * kPi * k / p.spline_points;
          const double drawn = rng.uniform(-1.0, 1.0);
          const bool given = k < kSearchableWaypoints && !std::isnan(p.w[k]);
          any_drawn = any_drawn || !given;
          const double rad = p.spline_radius * (1.0 + p.spline_jitter * (given ? p.w[k] : drawn));
          wp[k] = {rad * std::cos(ang), rad * std::sin(ang)};
        }
        Path path = Path::spline(wp);
        if (path.keep_max_abs_kappa(10000) <= p.kappa_max && !path.self_intersects()) return path;
        if (!any_drawn) {
          why = "the spline of path.w1..w" + std::to_string(p.spline_points) +
                " has max |kappa| > path.kappa_max or crosses itself";
          return std::nullopt;
        }
      }
      why = "no random spline with max |kappa| <= path.kappa_max in 1000 draws";
      return std::nullopt;
    }
  } catch (const std::exception& e) {
    why = e.what();
  }
  return std::nullopt;
}

}  // namespace slipbench
