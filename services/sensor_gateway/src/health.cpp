#include "rehab/gateway/health.hpp"

#include <stdexcept>

namespace rehab::gateway {

HealthMonitor::HealthMonitor(int hold_reports) : hold_(hold_reports) {
  if (hold_reports < 1) throw std::invalid_argument("HealthMonitor: hold_reports must be >= 1");
}

bool HealthMonitor::grew(Tracked& t, std::uint64_t value) const {
  if (value > t.last) {
    t.hold = hold_;
  } else if (t.hold > 0) {
    --t.hold;
  }
  t.last = value;
  return t.hold > 0;
}

GatewayHealth HealthMonitor::assess(const GatewayCounters& c, const EmgSource& source,
                                    const std::string& last_rejection) {
  std::string reasons;
  const auto add = [&](const std::string& r) { reasons += (reasons.empty() ? "" : "; ") + r; };
  std::string flat;
  for (std::size_t i = 0; i < c.flat.size(); ++i) {
    if (c.flat[i]) flat += (flat.empty() ? "" : ",") + std::to_string(i);
  }
  if (!flat.empty()) add("flat channel(s) " + flat + " (electrode off?)");
  if (grew(rejected_, c.rejected_blocks)) {
    add("blocks rejected" + (last_rejection.empty() ? std::string() : " (" + last_rejection + ")"));
  }
  if (grew(gaps_, c.gaps)) add("samples missing");
  if (grew(clipped_, c.clipped)) add("clipping");
  if (grew(source_problems_, source.input_problems())) add("the source reported input problems");
  if (source.finished()) add("source ended");

  GatewayHealth h;
  h.degraded = !reasons.empty();
  h.detail = reasons.empty() ? "" : reasons + " | ";
  h.detail += "frames " + std::to_string(c.frames) + ", gaps " + std::to_string(c.gaps) + " (" +
              std::to_string(c.missing_samples) + " samples missing), rejected blocks " +
              std::to_string(c.rejected_blocks) + ", clipped samples " + std::to_string(c.clipped) +
              ", flat channels " + (flat.empty() ? std::string("none") : flat);
  const auto own = source.health_detail();
  if (!own.empty()) h.detail += "; " + own;
  return h;
}

}  // namespace rehab::gateway
