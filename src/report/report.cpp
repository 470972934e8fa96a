// write_report (report.hpp): the report is read whole (build), then
// written as text or JSON, so a damaged file throws before any output.

#include "slipbench/report/report.hpp"

#include <ostream>

#include "report/report_internal.hpp"

namespace slipbench {

void write_report(std::ostream& os, const ResultsReader& in, const ReportOptions& opt) {
  const report_detail::Report rep = report_detail::build(in, opt);
  if (opt.json)
    report_detail::write_json(os, rep, in.meta(), opt.json_extra);
  else
    report_detail::write_text(os, rep, in.meta(), opt);
}

}  // namespace slipbench
