// The contact-law seam (docs/MODEL.md 3b): the wheel–ground force is one
// scalar function per component of the pseudo-slip force,
//
//   x = K0 AᵀA μ / (δ + V_w)   [N]   (the force (10) would give, section 3)
//   F_i = −φ(x_i; F_max,i),        F_max = μ_f λ m g (1, ½, ½),
//
// chosen once per run (contact.model). Component 1 is the axle's lateral
// force, 2 and 3 each wheel's longitudinal force (each carries half the axle
// load λ m g). Every law has φ(x) = x + O(x³) at 0, so `linear` is the limit
// μ_f → ∞ of the others, and every law keeps x φ(x) ≥ 0 (the contact
// dissipates).
//
// A law is a class derived from ContactLaw, registered by name in
// src/model/contact_law.cpp (the three of docs/MODEL.md 3b). Contact models are
// parsed once into a ContactModel id; the plant holds a pointer to the
// registry's law (program lifetime), so nothing per step compares names.
//
// Contract of a law: pure functions of (x, ContactLimit), defined for every
// finite x and F_max > 0, with no state: the plant calls them concurrently from a
// study's worker threads at every right-hand side and Jacobian evaluation.
// The registry is built on first use and read-only after; every function
// here is thread-safe. Units: N.
#pragma once

#include <cmath>
#include <string>
#include <vector>

namespace slipbench {

/// Index of a registered contact law (contact_model_names() order).
enum class ContactModel : int { kLinear = 0, kTanh = 1, kMagic = 2 };

/// Standard gravity used for the normal load W = λ m g [m/s²] (docs/MODEL.md 3b).
inline constexpr double kGravity = 9.81;

/// What a saturating law needs of one component: its limit and shape.
struct ContactLimit {
  double fmax = INFINITY;  ///< F_max,i [N], > 0
  double C = 1.9;          ///< the Magic Formula's shape factor C, in (1, 2]
};

/// One scalar force law φ (docs/MODEL.md 3b table).
class ContactLaw {
 public:
  virtual ~ContactLaw() = default;
  /// The contact.model value.
  virtual const char* name() const = 0;
  /// False for the linear law (10): unbounded, the limit unused.
  virtual bool saturates() const = 0;
  /// φ(x) [N]: the force magnitude for the pseudo-slip force x [N].
  virtual double force(double x, const ContactLimit& l) const = 0;
  /// dφ/dx (1 at x = 0 for every law): the exact Jacobian's.
  virtual double slope(double x, const ContactLimit& l) const = 0;
  /// The |x| beyond which the force falls as the slip grows (the peak of
  /// the tyre curve); +∞ for a monotone law.
  virtual double peak(const ContactLimit& l) const = 0;
};

/// The law registered as `model`. Never throws for a ContactModel value.
const ContactLaw& contact_law(ContactModel model);
/// "linear", "tanh", "magic" (the contact.model values, in id order).
const std::vector<std::string>& contact_model_names();
/// The name of `model`.
const char* contact_model_name(ContactModel model);

}  // namespace slipbench
