// The registry of tracking laws (law.hpp). The built-in laws are listed
// here, one line each; a law outside the library registers itself with
// SLIPBENCH_REGISTER_LAW.
#include <stdexcept>

#include "slipbench/model/law.hpp"

// Each built-in law's file defines `const TrackingLaw& <name>_law()`.
#define SLIPBENCH_BUILTIN_LAWS(X) \
  X(pena2014)                     \
  X(samson)                       \
  X(kanayama)

namespace slipbench {

#define SLIPBENCH_DECLARE_LAW(n) const TrackingLaw& n##_law();
SLIPBENCH_BUILTIN_LAWS(SLIPBENCH_DECLARE_LAW)
#undef SLIPBENCH_DECLARE_LAW

namespace {
std::vector<const TrackingLaw*>& registry() {
  static std::vector<const TrackingLaw*> r = {
#define SLIPBENCH_LIST_LAW(n) &n##_law(),
      SLIPBENCH_BUILTIN_LAWS(SLIPBENCH_LIST_LAW)
#undef SLIPBENCH_LIST_LAW
  };
  return r;
}
}  // namespace

LawId register_law(const TrackingLaw& l) {
  if (find_law(l.name()) >= 0)
    throw std::logic_error(std::string("register_law: a law named '") + l.name() +
                           "' is registered already");
  registry().push_back(&l);
  return static_cast<LawId>(registry().size()) - 1;
}

std::vector<std::string> law_names() {
  std::vector<std::string> v;
  for (const TrackingLaw* l : registry()) v.emplace_back(l->name());
  return v;
}

std::string law_list() {
  std::string s;
  for (const TrackingLaw* l : registry()) s += (s.empty() ? "" : ", ") + std::string(l->name());
  return s;
}

LawId find_law(const std::string& name) {
  const auto& r = registry();
  for (std::size_t i = 0; i < r.size(); ++i)
    if (name == r[i]->name()) return static_cast<LawId>(i);
  return -1;
}

const TrackingLaw& law(LawId id) {
  const auto& r = registry();
  if (id < 0 || static_cast<std::size_t>(id) >= r.size())
    throw std::out_of_range("law: no law with id " + std::to_string(id));
  return *r[static_cast<std::size_t>(id)];
}

}  // namespace slipbench
