#include "slipbench/model/contact_law.hpp"

#include <cmath>

namespace slipbench {

namespace {

/// (10): F = −x, no limit (docs/MODEL.md 3).
class Linear final : public ContactLaw {
 public:
  const char* name() const override { return "linear"; }
  bool saturates() const override { return false; }
  double force(double x, const ContactLimit&) const override { return x; }
  double slope(double, const ContactLimit&) const override { return 1.0; }
  double peak(const ContactLimit&) const override { return INFINITY; }
};

/// φ = F_max tanh(x/F_max): a linear stiffness capped by Coulomb friction,
/// monotone (docs/MODEL.md 3b).
class Tanh final : public ContactLaw {
 public:
  const char* name() const override { return "tanh"; }
  bool saturates() const override { return true; }
  double force(double x, const ContactLimit& l) const override {
    return l.fmax * std::tanh(x / l.fmax);
  }
  double slope(double x, const ContactLimit& l) const override {
    const double t = std::tanh(x / l.fmax);
    return 1.0 - t * t;
  }
  double peak(const ContactLimit&) const override { return INFINITY; }
};

/// Pacejka's Magic Formula with E = 0, D = F_max, B = 1/(C F_max):
/// φ = F_max sin(C atan(x/(C F_max))), slope 1 at 0, peak F_max at
/// x = C tan(π/(2C)) F_max, falling to F_max sin(Cπ/2) (docs/MODEL.md 3b).
class Magic final : public ContactLaw {
 public:
  const char* name() const override { return "magic"; }
  bool saturates() const override { return true; }
  double force(double x, const ContactLimit& l) const override {
    return l.fmax * std::sin(l.C * std::atan(x / (l.C * l.fmax)));
  }
  double slope(double x, const ContactLimit& l) const override {
    // d/dx F sin(C atan(z)), z = x/(C F): cos(C atan z) / (1 + z²).
    const double z = x / (l.C * l.fmax);
    return std::cos(l.C * std::atan(z)) / (1.0 + z * z);
  }
  double peak(const ContactLimit& l) const override {
    return l.C * std::tan(M_PI / (2.0 * l.C)) * l.fmax;
  }
};

}  // namespace

const ContactLaw& contact_law(ContactModel model) {
  // Function-local: usable from any static initializer (the key table).
  static const Linear linear;
  static const Tanh tanh_law;
  static const Magic magic;
  switch (model) {
    case ContactModel::kTanh:
      return tanh_law;
    case ContactModel::kMagic:
      return magic;
    case ContactModel::kLinear:
      break;
  }
  return linear;
}

const std::vector<std::string>& contact_model_names() {
  static const std::vector<std::string> names = {contact_law(ContactModel::kLinear).name(),
                                                 contact_law(ContactModel::kTanh).name(),
                                                 contact_law(ContactModel::kMagic).name()};
  return names;
}

const char* contact_model_name(ContactModel model) {
  return contact_law(model).name();
}

}  // namespace slipbench
