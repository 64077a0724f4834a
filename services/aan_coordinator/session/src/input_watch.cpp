#include "rehab/session/input_watch.hpp"

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace rehab::session {

InputWatch::InputWatch(std::vector<Stream> streams)
    : streams_(std::move(streams)), last_(streams_.size()) {
  for (const auto& s : streams_) {
    if (s.name.empty()) throw std::invalid_argument("input watch: a stream without a name");
    if (!std::isfinite(s.timeout_s) || s.timeout_s <= 0.0) {
      throw std::invalid_argument("input watch: " + s.name + ": bound must be positive and finite");
    }
  }
}

void InputWatch::seen(std::size_t stream, double now_s) {
  if (stream >= last_.size())
    throw std::out_of_range("input watch: no stream " + std::to_string(stream));
  last_[stream] = now_s;
}

std::optional<InputWatch::Silence> InputWatch::lost(double now_s, double not_before_s) const {
  for (std::size_t i = 0; i < streams_.size(); ++i) {
    const double since = last_[i] ? std::max(*last_[i], not_before_s) : not_before_s;
    const double silent = now_s - since;
    if (silent > streams_[i].timeout_s) return Silence{i, silent, !last_[i].has_value()};
  }
  return std::nullopt;
}

std::optional<InputWatch::Silence> InputWatch::stale(double now_s) const {
  for (std::size_t i = 0; i < streams_.size(); ++i) {
    if (!last_[i]) return Silence{i, 0.0, true};
    const double silent = now_s - *last_[i];
    if (silent > streams_[i].timeout_s) return Silence{i, silent, false};
  }
  return std::nullopt;
}

std::string InputWatch::describe(const Silence& s) const {
  const auto& stream = streams_.at(s.stream);
  char buf[160];
  if (s.never_heard) {
    std::snprintf(buf, sizeof buf, "%s: never received (bound %.3f s)", stream.name.c_str(),
                  stream.timeout_s);
  } else {
    std::snprintf(buf, sizeof buf, "%s: no sample for %.3f s (bound %.3f s)", stream.name.c_str(),
                  s.silent_s, stream.timeout_s);
  }
  return buf;
}

}  // namespace rehab::session
