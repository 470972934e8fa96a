#include "slipbench/model/plant.hpp"

#include <Eigen/LU>
#include <cmath>

namespace slipbench {

Plant::Plant(const RobotParams& robot, const ContactParams& contact)
    : robot_(robot), contact_(contact) {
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
}

Vec5 Plant::qdot(const State& y) const {
  const double th = y[kTheta];
  return matrix_S(th, robot_) * y.segment<2>(kVn) +
         contact_.eps * (matrix_A(th, robot_) * y.segment<3>(kMu1));
}

double Plant::wheel_speed(const State& y) const {
  const Vec5 qd = qdot(y);
  return std::sqrt(qd[0] * qd[0] + qd[1] * qd[1] + qd[2] * qd[2]);
}

Vec3 Plant::contact_force(const State& y) const {
  return -(K0_ * (AtA_ * y.segment<3>(kMu1))) / (contact_.delta + wheel_speed(y));
}

Vec3 Plant::slip_velocity(const State& y) const {
  return contact_.eps * (AtA_ * y.segment<3>(kMu1));
}

void Plant::rhs(const State& y, const Vec2& u, State& f) const {
  const double th = y[kTheta];
  const double eps = contact_.eps;
  const Mat52 S = matrix_S(th, robot_);
  const Mat53 A = matrix_A(th, robot_);
  const Eigen::Vector2d v = y.segment<2>(kVn);
  const Eigen::Vector3d mu = y.segment<3>(kMu1);

  const Vec5 qd = S * v + eps * (A * mu);
  const double thdot = qd[2];
  const double Vw = std::sqrt(qd[0] * qd[0] + qd[1] * qd[1] + thdot * thdot);
  const Vec3 F = -(K0_ * (AtA_ * mu)) / (contact_.delta + Vw);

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

Vec3 Plant::quasi_steady_slip(const State& y, const Vec2& u) const {
  // Aᵀ[M⁻¹(B u + A F) − Ṡ v] = 0 with F = −K0 AᵀA μ/(δ+V_w), V_w from S v:
  // (AᵀM⁻¹A) K0 AᵀA μ = (δ+V_w) Aᵀ(M⁻¹B u − Ṡ v).
  const double th = y[kTheta];
  const Mat52 S = matrix_S(th, robot_);
  const Mat53 A = matrix_A(th, robot_);
  const Eigen::Vector2d v = y.segment<2>(kVn);
  const Vec5 qd = S * v;
  const double Vw = std::sqrt(qd[0] * qd[0] + qd[1] * qd[1] + qd[2] * qd[2]);
  Vec5 rhs5 = -qd[2] * (matrix_dS(th) * v);
  rhs5[3] += Minv_[3] * u[0];
  rhs5[4] += Minv_[4] * u[1];
  const Eigen::Matrix3d AtMinvA = A.transpose() * Minv_.asDiagonal() * A;
  const Eigen::Matrix3d lhs = AtMinvA * K0_ * AtA_;
  return lhs.partialPivLu().solve((contact_.delta + Vw) * (A.transpose() * rhs5));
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
