#include "slipbench/model/plant.hpp"

#include <Eigen/LU>
#include <cmath>

namespace slipbench {

namespace {
// Plant::jacobian's terms, by concern: the contact force, the scatter of the
// z-partials into Jy, and the input Jacobian. The Jacobian is evaluated at
// every integrator step: all matrices are fixed-size, on the stack, and the
// results are written through references (no allocation; tests/sim/alloc_test).

// f depends on y only through z = (θ, vn, ω, μ1, μ2, μ3): partials over z.
using Mat5z = Eigen::Matrix<double, 5, 6>;
using Mat3z = Eigen::Matrix<double, 3, 6>;
using Row6 = Eigen::Matrix<double, 1, 6>;
constexpr int zTh = 0, zV = 1, zMu = 3;

// The linear law (10): F = −K0 AᵀA μ / den, den = δ + V_w, and dF/dz. Apart
// from the saturating laws' code (as rhs keeps it, Plant::saturating_): the
// default law keeps (10)'s own arithmetic, bit for bit.
void linear_force_terms(const Eigen::Matrix3d& K0, const Eigen::Matrix3d& AtA,
                        const Eigen::Vector3d& mu, double den, const Row6& dVw, Vec3& F,
                        Mat3z& dF) {
  F = -(K0 * (AtA * mu)) / den;
  dF = (-F / den) * dVw;
  dF.middleCols<3>(zMu) -= K0 * AtA / den;
}

// A saturating law (docs/MODEL.md 3b): F_i = −φ(x_i), x = K0 AᵀA μ / den, and
// dF = −diag(φ'(x)) dx with dx = −x dV_w/den + K0 AᵀA dμ/den.
void saturating_force_terms(const ContactLaw& law, const std::array<ContactLimit, 3>& limit,
                            const Eigen::Matrix3d& K0, const Eigen::Matrix3d& AtA,
                            const Eigen::Vector3d& mu, double den, const Row6& dVw, Vec3& F,
                            Mat3z& dF) {
  const Vec3 x = (K0 * (AtA * mu)) / den;
  Vec3 slope;
  for (int i = 0; i < 3; ++i) {
    const ContactLimit& l = limit[static_cast<std::size_t>(i)];
    F[i] = -law.force(x[i], l);
    slope[i] = law.slope(x[i], l);
  }
  dF = (x / den) * dVw;
  dF.middleCols<3>(zMu) -= K0 * AtA / den;
  dF = slope.asDiagonal() * dF;
}

// Jy from the partials over z: the columns of x1, x2, φ1, φ2 are zero (f does
// not depend on the position or the wheel angles).
void scatter_z(const Eigen::Matrix<double, 10, 6>& Jz, Eigen::Matrix<double, 10, 10>& Jy) {
  Jy.setZero();
  Jy.col(kTheta) = Jz.col(zTh);
  Jy.middleCols<2>(kVn) = Jz.middleCols<2>(zV);
  Jy.middleCols<3>(kMu1) = Jz.middleCols<3>(zMu);
}

// Ju = ∂f/∂u: ∂acc/∂u = M⁻¹ B, so f's u-columns are S and A's wheel rows over
// the wheel inertia, mapped as rhs maps acc. Independent of the state but
// for θ (through S and A).
void input_jacobian(const Mat52& S, const Mat53& A, const Vec5& Minv,
                    const Eigen::Matrix2d& StS_inv, const Eigen::Matrix3d& AtA_inv,
                    Eigen::Matrix<double, 10, 2>& Ju) {
  Ju.setZero();
  const Eigen::Vector2d wheel_inv(Minv[3], Minv[4]);
  const Eigen::Matrix<double, 2, 2> SB = S.bottomRows<2>().transpose() * wheel_inv.asDiagonal();
  const Eigen::Matrix<double, 3, 2> AB = A.bottomRows<2>().transpose() * wheel_inv.asDiagonal();
  Ju.middleRows<2>(kVn) = StS_inv * SB;
  Ju.bottomRows<3>() = AtA_inv * AB;
}
}  // namespace

Plant::Plant(const RobotParams& robot, const ContactParams& contact)
    : robot_(robot),
      contact_(contact),
      law_(&slipbench::contact_law(contact.model)),
      saturating_(law_->saturates()) {
  // F_max = μ_f W (1, ½, ½), W = λ m g: the axle's lateral force and each
  // wheel's longitudinal force, half the axle load each (docs/MODEL.md 3b).
  const double W = contact.axle_load * robot.m * kGravity;
  limit_ = {ContactLimit{contact.mu * W, contact.C}, ContactLimit{0.5 * contact.mu * W, contact.C},
            ContactLimit{0.5 * contact.mu * W, contact.C}};
  Mdiag_ << robot.m, robot.m, robot.Ic, robot.Iw, robot.Iw;
  Minv_ = Mdiag_.cwiseInverse();
  // SᵀS and AᵀA do not depend on θ; evaluate them at θ = 0.
  const Mat52 S = matrix_S(0.0, robot);
  const Mat53 A = matrix_A(0.0, robot);
  StS_inv_ = (S.transpose() * S).inverse();
  AtA_ = A.transpose() * A;
  AtA_inv_ = AtA_.inverse();
  K0_ = Eigen::Vector3d(contact.D0, contact.G0, contact.G0).asDiagonal();
  StMS_ = S.transpose() * Mdiag_.asDiagonal() * S;
  Eigen::Matrix<double, 5, 2> B = Eigen::Matrix<double, 5, 2>::Zero();
  B(3, 0) = 1.0;
  B(4, 1) = 1.0;
  StB_inv_ = (S.transpose() * B).inverse();
  // The quasi-steady slip's matrix (AᵀM⁻¹A) K0 AᵀA does not depend on θ
  // either: M's first two entries are equal, so the rotation in A's first
  // two rows cancels in AᵀM⁻¹A.
  qss_inv_ = ((A.transpose() * Minv_.asDiagonal() * A) * K0_ * AtA_).inverse();
}

Kinematics Plant::kinematics(const State& y) const {
  Kinematics k{Trig(y[kTheta]), {}, {}, {}};
  k.S = matrix_S(k.tr, robot_);
  k.A = matrix_A(k.tr, robot_);
  k.qd = k.S * y.segment<2>(kVn) + contact_.eps * (k.A * y.segment<3>(kMu1));
  return k;
}

Vec5 Plant::qdot(const State& y) const {
  // kinematics(y)'s q̇ by construction: the sampled loop takes that one for
  // the true q̇ when the measured pose is the true one (sim/sampled.cpp).
  return kinematics(y).qd;
}

double Plant::wheel_speed(const State& y) const {
  const Vec5 qd = qdot(y);
  return std::sqrt(qd[0] * qd[0] + qd[1] * qd[1] + qd[2] * qd[2]);
}

Vec3 Plant::contact_force(const State& y) const {
  if (!saturating_) return -(K0_ * (AtA_ * y.segment<3>(kMu1))) / (contact_.delta + wheel_speed(y));
  const Vec3 x = contact_load(y);
  Vec3 F;
  for (int i = 0; i < 3; ++i) F[i] = -law_->force(x[i], limit_[static_cast<std::size_t>(i)]);
  return F;
}

Vec3 Plant::contact_load(const State& y) const {
  return (K0_ * (AtA_ * y.segment<3>(kMu1))) / (contact_.delta + wheel_speed(y));
}

Vec3 Plant::slip_velocity(const State& y) const {
  return contact_.eps * (AtA_ * y.segment<3>(kMu1));
}

void Plant::rhs(const State& y, const Kinematics& k, const Vec2& u, State& f) const {
  const Trig& th = k.tr;
  const double eps = contact_.eps;
  const Mat52& S = k.S;
  const Mat53& A = k.A;
  const Eigen::Vector2d v = y.segment<2>(kVn);
  const Eigen::Vector3d mu = y.segment<3>(kMu1);

  const Vec5& qd = k.qd;  // S v + ε A μ
  const double thdot = qd[2];
  const double Vw = std::sqrt(qd[0] * qd[0] + qd[1] * qd[1] + thdot * thdot);
  Vec3 F;
  if (!saturating_) {
    F = -(K0_ * (AtA_ * mu)) / (contact_.delta + Vw);
  } else {
    // docs/MODEL.md 3b: F_i = −φ(x_i), x = K0 AᵀA μ / (δ + V_w).
    const Vec3 x = (K0_ * (AtA_ * mu)) / (contact_.delta + Vw);
    for (int i = 0; i < 3; ++i) F[i] = -law_->force(x[i], limit_[static_cast<std::size_t>(i)]);
  }

  // acc = M⁻¹(B u + A F) − Ṡ v − ε Ȧ μ, with Ṡ = ∂S/∂θ θ̇ (actual θ̇).
  Vec5 force = A * F;
  force[3] += u[0];
  force[4] += u[1];
  const Vec5 acc = Minv_.cwiseProduct(force) - thdot * (matrix_dS(th) * v) -
                   (eps * thdot) * (matrix_dA(th) * mu);

  f.segment<5>(kX1) = qd;
  f.segment<2>(kVn) = StS_inv_ * (S.transpose() * acc);
  f.segment<3>(kMu1) = AtA_inv_ * (A.transpose() * acc);
}

void Plant::jacobian(const State& y, const Kinematics& k, const Vec2& u,
                     Eigen::Matrix<double, 10, 10>& Jy, Eigen::Matrix<double, 10, 2>& Ju) const {
  // f depends on y only through z = (θ, vn, ω, μ1, μ2, μ3): the partials are
  // taken over z (6 columns) and scattered into Jy at the end.
  const Trig& th = k.tr;
  const double eps = contact_.eps;
  const Mat52& S = k.S;
  const Mat53& A = k.A;
  const Mat52 dS = matrix_dS(th);
  const Mat53 dA = matrix_dA(th);
  const Mat52 ddS = matrix_ddS(th);
  const Mat53 ddA = matrix_ddA(th);
  const Eigen::Vector2d v = y.segment<2>(kVn);
  const Eigen::Vector3d mu = y.segment<3>(kMu1);

  // q̇ = S v + ε A μ and its derivative Dq.
  const Vec5& qd = k.qd;
  const Vec5 qth = dS * v + eps * (dA * mu);  // ∂q̇/∂θ
  Mat5z Dq;
  Dq.col(zTh) = qth;
  Dq.middleCols<2>(zV) = S;
  Dq.middleCols<3>(zMu) = eps * A;
  const double thdot = qd[2];
  const double Vw = std::sqrt(qd[0] * qd[0] + qd[1] * qd[1] + thdot * thdot);
  Row6 dVw = Row6::Zero();
  if (Vw > 0) dVw = (qd.head<3>().transpose() * Dq.topRows<3>()) / Vw;
  const double den = contact_.delta + Vw;

  // The contact force F and dF/dz, the only terms that depend on the law.
  Vec3 F;
  Mat3z dF;
  if (!saturating_)
    linear_force_terms(K0_, AtA_, mu, den, dVw, F, dF);
  else
    saturating_force_terms(*law_, limit_, K0_, AtA_, mu, den, dVw, F, dF);

  // force = A F + B u; acc = M⁻¹ force − θ̇ q_θ (the −Ṡv − εθ̇Ȧμ terms).
  Vec5 force = A * F;
  force[3] += u[0];
  force[4] += u[1];
  Mat5z dforce = A * dF;
  dforce.col(zTh) += dA * F;
  const Vec5 acc = Minv_.cwiseProduct(force) - thdot * qth;
  Mat5z dqth;  // ∂q_θ/∂z
  dqth.col(zTh) = ddS * v + eps * (ddA * mu);
  dqth.middleCols<2>(zV) = dS;
  dqth.middleCols<3>(zMu) = eps * dA;
  const Mat5z dacc = Minv_.asDiagonal() * dforce - qth * Dq.row(2) - thdot * dqth;

  Eigen::Matrix<double, 10, 6> Jz;
  Jz.topRows<5>() = Dq;
  Jz.middleRows<2>(kVn) = StS_inv_ * (S.transpose() * dacc);
  Jz.middleRows<2>(kVn).col(zTh) += StS_inv_ * (dS.transpose() * acc);
  Jz.bottomRows<3>() = AtA_inv_ * (A.transpose() * dacc);
  Jz.bottomRows<3>().col(zTh) += AtA_inv_ * (dA.transpose() * acc);
  scatter_z(Jz, Jy);
  input_jacobian(S, A, Minv_, StS_inv_, AtA_inv_, Ju);
}

Vec3 Plant::quasi_steady_slip(const State& y, const Vec2& u) const {
  // Aᵀ[M⁻¹(B u + A F) − Ṡ v] = 0 with F = −K0 AᵀA μ/(δ+V_w), V_w from S v:
  // (AᵀM⁻¹A) K0 AᵀA μ = (δ+V_w) Aᵀ(M⁻¹B u − θ̇ ∂S/∂θ v). Neither side's
  // matrix depends on θ: the left one is qss_inv_'s inverse, and with
  // θ̇ = ω (q̇ = S v) and ∂S/∂θ v = −vn (cos θ, sin θ, 0, 0, 0),
  // Aᵀ(M⁻¹B u − θ̇ ∂S/∂θ v) = (ω vn, r u1/Iw, r u2/Iw), since the columns of
  // A start with (cos θ, sin θ), (−sin θ, cos θ), (sin θ, −cos θ) and
  // carry r at rows 4 and 5 (robot.hpp). No trigonometry, no
  // factorization: this runs twice per sample of sampled-data control
  // (docs/MODEL.md 6a.4).
  const double vn = y[kVn], w = y[kOmega];
  const double Vw = std::sqrt(vn * vn + w * w);  // |S v| over (x1, x2, θ)
  const Vec3 b(w * vn, robot_.r * Minv_[3] * u[0], robot_.r * Minv_[4] * u[1]);
  return qss_inv_ * ((contact_.delta + Vw) * b);
}

State Plant::mass_diagonal() const {
  State e = State::Ones();
  e.segment<3>(kMu1).setConstant(contact_.eps);
  return e;
}

double Plant::kinetic_energy(const State& y) const {
  const Vec5 qd = qdot(y);
  return 0.5 * qd.dot(Mdiag_.cwiseProduct(qd));
}

}  // namespace slipbench
