#include "slipbench/io/row_schema.hpp"

#include <cctype>
#include <cmath>
#include <cstring>

#include "io/row_schema_internal.hpp"

namespace slipbench {

namespace {
// The run's counters. Study keys are float64 whatever their type
// (path.spline_points, controller.delay): one kind for every key column.
bool is_integer_field(const std::string& n) {
  return n == "index" || n == "replicate" || n == "steps" || n == "rejected_steps" ||
         n == "rhs_evals" || n == "jac_evals" || n == "branch_switches" || n == "time_events";
}
}  // namespace

RowSchema::RowSchema(std::vector<RowField> fields) : fields_(std::move(fields)) {
  size_ = 0;
  for (auto& f : fields_) {
    f.offset = size_;
    size_ += f.size;
  }
  f_outcome_ = find("outcome");
}

Outcome RowSchema::outcome(const unsigned char* row) const {
  const std::string_view t = text_view(row, f_outcome_);
  const std::vector<std::string>& names = outcome_names();
  for (std::size_t i = 0; i < names.size(); ++i)
    if (t == names[i]) return static_cast<Outcome>(i);
  throw InputError("run " + std::to_string(index(row)) + ": outcome '" +
                   one_line_message(std::string(t)) + "' is none of the outcomes");
}

RowSchema RowSchema::standard() {
  // Field names and order come from run_fields() itself, so the table can
  // never drift from the record.
  const RunFields sample = run_fields(0, Scenario{}, RunRecord{});
  std::vector<RowField> v;
  for (const auto& [name, value] : sample.numbers) {
    (void)value;
    if (name == "replicate") continue;  // placed right after index
    if (name == "index") {
      v.push_back({name, RowField::Kind::kI64, 8, 0});
      v.push_back({"replicate", RowField::Kind::kI64, 8, 0});
      // Texts follow index so that the row reads like the study file.
      for (const auto& [tn, tv] : sample.texts) {
        (void)tv;
        if (tn == "outcome") continue;
        v.push_back({tn, RowField::Kind::kStr,
                     tn == "path.waypoints" ? kMaxWaypointsChars + 1 : kWordFieldBytes, 0});
      }
      v.push_back({"outcome", RowField::Kind::kStr, kOutcomeFieldBytes, 0});
      continue;
    }
    if (is_integer_field(name))
      v.push_back({name, RowField::Kind::kI64, 8, 0});
    else if (name == "assumption1_held" || name == "assumption4_held" ||
             name == "controller.rho_uses_slip")
      v.push_back({name, RowField::Kind::kI8, 1, 0});
    else
      v.push_back({name, RowField::Kind::kF64, 8, 0});
  }
  // Fields added after 0.1.0 (results files written before lack them).
  for (RowField& f : v)
    if (f.name == "sim.max_cpu_seconds" || f.name == "assumption4_held" ||
        f.name == "path_kappa_max" || f.name == "transient_ratio" ||
        // 0.3: the controller benchmark (docs/MODEL.md 5b).
        f.name == "replicate" || f.name == "path_smoothness" || f.name == "d_bound_ratio" ||
        f.name == "time_events" || f.name == "controller.law" ||
        f.name.rfind("controller.k_", 0) == 0 ||
        // 0.4: the speed issue.
        f.name == "sim.jacobian" ||
        // 0.5: realistic uncertainty (docs/MODEL.md 3b, 6b, 6c).
        f.name == "contact.model" || f.name == "contact.mu" || f.name == "contact.C" ||
        f.name == "contact.axle_load" || f.name == "controller.m_hat" ||
        f.name == "controller.Ic_hat" || f.name == "controller.Iw_hat" ||
        f.name == "controller.rate" || f.name == "controller.delay" ||
        f.name.rfind("sensor.", 0) == 0 || f.name == "friction_use_max" ||
        f.name == "beyond_peak_fraction" ||
        // 0.8: the rigid hold's exact flow (docs/MODEL.md 6a.4).
        f.name == "sim.rigid_hold" ||
        // 0.12: the algebraic rows out of the error test (docs/MODEL.md 6a.3).
        f.name == "sim.error_test" ||
        (f.name.rfind("path.w", 0) == 0 && f.name.size() > 6 && std::isdigit(f.name[6])))
      f.optional = true;
  return RowSchema(std::move(v));
}

RowSchema RowSchema::with_columns(const std::vector<std::string>& extra) {
  std::vector<RowField> v = standard().fields();
  for (const auto& name : extra) v.push_back({name, RowField::Kind::kF64, 8, 0});
  return RowSchema(std::move(v));
}

void RowSchema::clear(unsigned char* row, int i) const {
  const RowField& fd = fields_[i];
  std::memset(row + fd.offset, 0, fd.size);
  if (fd.kind == RowField::Kind::kF64) {
    const double nan = NAN;
    std::memcpy(row + fd.offset, &nan, 8);
  }
}

int RowSchema::find(const std::string& name) const {
  for (size_t i = 0; i < fields_.size(); ++i)
    if (fields_[i].name == name) return static_cast<int>(i);
  return -1;
}

bool RowSchema::same_as(const RowSchema& o) const {
  if (fields_.size() != o.fields_.size()) return false;
  for (size_t i = 0; i < fields_.size(); ++i)
    if (fields_[i].name != o.fields_[i].name || fields_[i].kind != o.fields_[i].kind ||
        fields_[i].size != o.fields_[i].size)
      return false;
  return true;
}

void RowSchema::pack(const RunFields& f, unsigned char* row) const {
  std::memset(row, 0, size_);
  for (const auto& [name, v] : f.numbers)
    if (const int i = find(name); i >= 0) put_number(row, i, v);
  for (const auto& [name, v] : f.texts)
    if (const int i = find(name); i >= 0) put_text(row, i, v);
}

void RowSchema::put_number(unsigned char* row, int i, double v) const {
  const RowField& fd = fields_[i];
  unsigned char* p = row + fd.offset;
  if (fd.kind == RowField::Kind::kF64) {
    std::memcpy(p, &v, 8);
  } else if (fd.kind == RowField::Kind::kI64) {
    const std::int64_t x = static_cast<std::int64_t>(v);
    std::memcpy(p, &x, 8);
  } else if (fd.kind == RowField::Kind::kI8) {
    const std::int8_t x = v != 0 ? 1 : 0;
    std::memcpy(p, &x, 1);
  }
}

void RowSchema::put_text(unsigned char* row, int i, const std::string& v) const {
  const RowField& fd = fields_[i];
  if (v.size() >= fd.size)
    throw InputError("key '" + fd.name + "' = '" + v.substr(0, 40) + "...': longer than the " +
                     std::to_string(fd.size - 1) + " characters a results field holds");
  std::memcpy(row + fd.offset, v.data(), v.size());
}

double RowSchema::number(const unsigned char* row, int i) const {
  const RowField& fd = fields_[i];
  const unsigned char* p = row + fd.offset;
  switch (fd.kind) {
    case RowField::Kind::kF64: {
      double v;
      std::memcpy(&v, p, 8);
      return v;
    }
    case RowField::Kind::kI64: {
      std::int64_t v;
      std::memcpy(&v, p, 8);
      return static_cast<double>(v);
    }
    case RowField::Kind::kI8: {
      std::int8_t v;
      std::memcpy(&v, p, 1);
      return v;
    }
    case RowField::Kind::kStr:
      return NAN;
  }
  return NAN;
}

std::string RowSchema::text(const unsigned char* row, int i) const {
  return std::string(text_view(row, i));
}

std::string_view RowSchema::text_view(const unsigned char* row, int i) const {
  const RowField& fd = fields_[i];
  if (fd.kind != RowField::Kind::kStr) return {};
  const char* p = reinterpret_cast<const char*>(row + fd.offset);
  return std::string_view(p, strnlen(p, fd.size));
}

}  // namespace slipbench
