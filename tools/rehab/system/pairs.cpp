#include "pairs.hpp"

#include <algorithm>

namespace rehab::launch {
namespace {

const msg::EndpointMatch* find_endpoint(const msg::EndpointReport& r, const std::string& topic,
                                        bool writer) {
  for (const auto& e : r.endpoints()) {
    if (e.topic() == topic && e.writer() == writer) return &e;
  }
  return nullptr;
}

bool lists(const msg::EndpointMatch& e, const std::string& participant) {
  return std::find(e.matched().begin(), e.matched().end(), participant) != e.matched().end();
}

}  // namespace

std::vector<PairStatus> check_pairs(const std::vector<access::Pair>& pairs,
                                    const std::map<std::string, msg::EndpointReport>& reports) {
  std::vector<PairStatus> out;
  for (const auto& p : pairs) {
    PairStatus s;
    s.pair = p;
    const auto w = reports.find(p.writer);
    const auto r = reports.find(p.reader);
    if (w == reports.end() || r == reports.end()) {
      s.why = "no endpoint report from " + std::string(w == reports.end() ? p.writer : p.reader);
      out.push_back(s);
      continue;
    }
    const auto* we = find_endpoint(w->second, p.topic, true);
    const auto* re = find_endpoint(r->second, p.topic, false);
    if (we == nullptr || re == nullptr) {
      s.why = (we == nullptr ? p.writer + " has no writer" : p.reader + " has no reader") + " of " +
              p.topic;
      out.push_back(s);
      continue;
    }
    s.writer_sees_reader = lists(*we, r->second.participant());
    s.reader_sees_writer = lists(*re, w->second.participant());
    if (!s.writer_sees_reader && !s.reader_sees_writer)
      s.why = "neither side matched the other";
    else if (!s.writer_sees_reader)
      s.why = "the writer has not matched the reader";
    else if (!s.reader_sees_writer)
      s.why = "the reader has not matched the writer";
    out.push_back(s);
  }
  return out;
}

std::string describe_unmatched(const std::vector<PairStatus>& status) {
  std::string out;
  for (const auto& s : status) {
    if (s.matched()) continue;
    out += (out.empty() ? "" : "; ") + s.pair.writer + " -> " + s.pair.reader + " on " +
           s.pair.topic + " (" + s.why + ")";
  }
  return out;
}

std::vector<std::string> choose_restarts(const std::vector<PairStatus>& status,
                                         const std::vector<std::string>& local,
                                         std::vector<access::Pair>* unrecoverable) {
  // The recorder last: a fresh recorder starts a new file, without what came before.
  static const std::vector<std::string> kPreference{
      "fuzzy_inference", "feature_service",   "sensor_gateway",  "plant_simulator",
      "robot_bridge",    "stimulator_bridge", "aan_coordinator", "session_recorder"};
  const auto rank = [&](const std::string& s) {
    const auto it = std::find(kPreference.begin(), kPreference.end(), s);
    return static_cast<int>(it - kPreference.begin());
  };
  const auto is_local = [&](const std::string& s) {
    return std::find(local.begin(), local.end(), s) != local.end();
  };
  std::vector<access::Pair> open;
  for (const auto& s : status) {
    if (s.matched()) continue;
    if (is_local(s.pair.writer) || is_local(s.pair.reader))
      open.push_back(s.pair);
    else if (unrecoverable != nullptr)
      unrecoverable->push_back(s.pair);
  }
  std::vector<std::string> chosen;
  while (!open.empty()) {
    std::map<std::string, int> count;
    for (const auto& p : open) {
      if (is_local(p.writer)) ++count[p.writer];
      if (is_local(p.reader)) ++count[p.reader];
    }
    auto best = count.begin();
    for (auto it = count.begin(); it != count.end(); ++it) {
      if (it->second > best->second ||
          (it->second == best->second && rank(it->first) < rank(best->first)))
        best = it;
    }
    chosen.push_back(best->first);
    const auto name = best->first;
    open.erase(
        std::remove_if(open.begin(), open.end(),
                       [&](const access::Pair& p) { return p.writer == name || p.reader == name; }),
        open.end());
  }
  return chosen;
}

}  // namespace rehab::launch
