#include "rehab/console/protocol.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "rehab/common/cli.hpp"

namespace rehab::console {

namespace {

const char* phase_enum_name(msg::SessionPhase p) {
  static const char* names[] = {
      "PHASE_IDLE",        "PHASE_RUNNING",           "PHASE_RETURNING", "PHASE_PAUSED",
      "PHASE_FAULTED",     "PHASE_ESTOPPED",          "PHASE_FINISHED",  "PHASE_STOPPED",
      "PHASE_CALIBRATING", "PHASE_CALIBRATION_FAILED"};
  const auto i = static_cast<unsigned>(p);
  return i < sizeof(names) / sizeof(names[0]) ? names[i] : "?";
}

const char* aan_enum_name(msg::AanState s) {
  static const char* names[] = {"AAN_NONE", "AAN_VOL", "AAN_FES_TRIG", "AAN_FES_AUTO",
                                "AAN_FES_MECH"};
  const auto i = static_cast<unsigned>(s);
  return i < sizeof(names) / sizeof(names[0]) ? names[i] : "?";
}

struct CommandName {
  const char* name;
  msg::ControlCommand command;
  bool has_value;
};
const CommandName kCommands[] = {
    {"start", msg::CMD_START, false},
    {"pause", msg::CMD_PAUSE, false},
    {"resume", msg::CMD_RESUME, false},
    {"stop", msg::CMD_STOP, false},
    {"calibrate", msg::CMD_CALIBRATE, false},
    {"reset", msg::CMD_RESET_ESTOP, false},
    {"release_estop", msg::CMD_RELEASE_ESTOP, false},
    {"set_velocity_threshold_mm_s", msg::CMD_SET_VELOCITY_THRESHOLD_MM_S, true},
    {"set_wait_limit_s", msg::CMD_SET_WAIT_LIMIT_S, true},
    {"set_emg_threshold_scale", msg::CMD_SET_EMG_THRESHOLD_SCALE, true},
    {"set_pain_threshold", msg::CMD_SET_PAIN_THRESHOLD, true},
    {"set_stim_mode", msg::CMD_SET_MANUAL_STIM_MODE, false},
    {"set_stim_activation", msg::CMD_SET_STIM_ACTIVATION, false},
};

std::int64_t id_of(const nlohmann::json& j) {
  if (!j.contains("id")) return 0;
  if (!j["id"].is_number_integer()) return 0;
  return j["id"].get<std::int64_t>();
}

}  // namespace

bool command_has_value(msg::ControlCommand command) {
  for (const auto& c : kCommands) {
    if (c.command == command) return c.has_value;
  }
  return false;
}

const char* manual_mode_name(msg::StimMode m) {
  switch (m) {
    case msg::STIM_OFF:
      return "STIM_OFF";
    case msg::STIM_RELAX:
      return "STIM_RELAX";
    case msg::STIM_MASSAGE:
      return "STIM_MASSAGE";
    case msg::STIM_PAIN_RELIEF:
      return "STIM_PAIN_RELIEF";
    case msg::STIM_FES:
      return "STIM_FES";
  }
  return "?";
}

std::optional<msg::ControlCommand> command_from_name(const std::string& name) {
  for (const auto& c : kCommands) {
    if (name == c.name) return c.command;
  }
  return std::nullopt;
}

std::optional<msg::StimMode> manual_mode_from_name(const std::string& name) {
  if (name == "STIM_OFF") return msg::STIM_OFF;
  if (name == "STIM_RELAX") return msg::STIM_RELAX;
  if (name == "STIM_MASSAGE") return msg::STIM_MASSAGE;
  if (name == "STIM_PAIN_RELIEF") return msg::STIM_PAIN_RELIEF;
  return std::nullopt;  // STIM_FES is the coordinator's, never a manual mode
}

ClientMessage parse_client_message(const std::string& text) {
  ClientMessage m;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    m.error = "not JSON";
    return m;
  }
  if (!j.is_object()) {
    m.error = "not a JSON object";
    return m;
  }
  m.id = id_of(j);
  if (j.contains("id") && !j["id"].is_number_integer()) {
    m.error = "'id' must be an integer";
    return m;
  }
  if (!j.contains("type") || !j["type"].is_string()) {
    m.error = "'type' missing";
    return m;
  }
  const auto type = j["type"].get<std::string>();
  const auto bed_of = [&](std::string& out) -> bool {
    if (!j.contains("bed") || !j["bed"].is_string()) {
      m.error = type + ": 'bed' must be a bed id";
      return false;
    }
    out = j["bed"].get<std::string>();
    try {
      cli::check_bed_id(out, "bed");
    } catch (const std::exception& e) {
      m.error = type + ": " + e.what();
      return false;
    }
    return true;
  };
  if (type == "watch") {
    if (!j.contains("bed") || j["bed"].is_null()) {
      m.kind = ClientMessage::Kind::kWatch;
      return m;
    }
    std::string bed;
    if (!bed_of(bed)) return m;
    m.watch.bed = bed;
    m.kind = ClientMessage::Kind::kWatch;
    return m;
  }
  if (type == "estop") {
    if (!bed_of(m.estop.bed)) return m;
    m.estop.id = m.id;
    m.kind = ClientMessage::Kind::kEstop;
    return m;
  }
  if (type == "command") {
    auto& c = m.command;
    c.id = m.id;
    if (!bed_of(c.bed)) return m;
    if (!j.contains("command") || !j["command"].is_string()) {
      m.error = "command: 'command' missing";
      return m;
    }
    c.name = j["command"].get<std::string>();
    const auto* known = std::find_if(std::begin(kCommands), std::end(kCommands),
                                     [&](const CommandName& n) { return c.name == n.name; });
    if (known == std::end(kCommands)) {
      m.error = "command: unknown command '" + c.name.substr(0, 64) + "'";
      return m;
    }
    c.command = known->command;
    if (known->has_value) {
      if (!j.contains("value") || !j["value"].is_number()) {
        m.error = "command " + c.name + ": 'value' must be a number";
        return m;
      }
      c.value = j["value"].get<double>();
      if (!std::isfinite(c.value)) {
        m.error = "command " + c.name + ": 'value' must be finite";
        return m;
      }
    }
    if (c.command == msg::CMD_SET_MANUAL_STIM_MODE) {
      const auto mode = j.contains("mode") && j["mode"].is_string()
                            ? manual_mode_from_name(j["mode"].get<std::string>())
                            : std::nullopt;
      if (!mode) {
        m.error =
            "command set_stim_mode: 'mode' must be STIM_OFF, STIM_RELAX, STIM_MASSAGE or "
            "STIM_PAIN_RELIEF";
        return m;
      }
      c.mode = *mode;
    }
    if (c.command == msg::CMD_SET_STIM_ACTIVATION) {
      const std::string a = j.contains("activation") && j["activation"].is_string()
                                ? j["activation"].get<std::string>()
                                : "";
      if (a == "STIM_ACTIVATION_AUTOMATIC") {
        c.activation = msg::STIM_ACTIVATION_AUTOMATIC;
      } else if (a == "STIM_ACTIVATION_MANUAL") {
        c.activation = msg::STIM_ACTIVATION_MANUAL;
      } else {
        m.error =
            "command set_stim_activation: 'activation' must be STIM_ACTIVATION_AUTOMATIC or "
            "STIM_ACTIVATION_MANUAL";
        return m;
      }
    }
    m.kind = ClientMessage::Kind::kCommand;
    return m;
  }
  m.error = "unknown type '" + type.substr(0, 64) + "'";
  return m;
}

bool Viewer::holds(const std::string& bed) const {
  return beds.empty() || std::find(beds.begin(), beds.end(), bed) != beds.end();
}

std::optional<std::string> refuse_command(const Viewer& v, const std::string& bed,
                                          msg::ControlCommand c, double value,
                                          bool console_may_command,
                                          const std::string& console_bed) {
  if (v.role != Role::kTherapist) return "refused: user " + v.user + " is an observer (read-only)";
  if (!v.beds.empty() && std::find(v.beds.begin(), v.beds.end(), bed) == v.beds.end()) {
    return "refused: user " + v.user + " holds no therapist role for bed " + bed;
  }
  if (!console_may_command)
    return "refused: this console is read-only (its DDS identity may not command)";
  if (bed != console_bed) return "refused: this console commands bed " + console_bed + " only";
  const auto range = [&](double lo, double hi, const char* what) -> std::optional<std::string> {
    if (value >= lo && value <= hi) return std::nullopt;
    char b[160];
    std::snprintf(b, sizeof(b), "refused: %s %g out of range [%g, %g]", what, value, lo, hi);
    return std::string(b);
  };
  switch (c) {
    case msg::CMD_SET_VELOCITY_THRESHOLD_MM_S:
      return range(0.1, 1000, "velocity threshold (mm/s)");
    case msg::CMD_SET_WAIT_LIMIT_S:
      return range(0.1, 600, "wait limit (s)");
    case msg::CMD_SET_EMG_THRESHOLD_SCALE:
      return range(0.05, 20, "EMG threshold scale");
    case msg::CMD_SET_PAIN_THRESHOLD:
      return range(0, 10, "pain threshold");
    default:
      return std::nullopt;
  }
}

nlohmann::json answer_json(std::int64_t id, bool accepted, const std::string& text,
                           const std::string& by) {
  return {{"type", "answer"}, {"id", id}, {"accepted", accepted}, {"text", text}, {"by", by}};
}

void ClinicView::on_state(const msg::SessionState& s, Clock::time_point now) {
  auto& b = beds_[s.bed_id()];
  b.have_state = true;
  b.state = s;
  b.state_seen = now;
}

void ClinicView::on_heartbeat(const msg::Heartbeat& h, Clock::time_point now) {
  auto& s = beds_[h.bed_id()].services[h.service()];
  s.state = h.state();
  s.seen = now;
}

std::vector<std::string> ClinicView::beds() const {
  std::vector<std::string> out;
  for (const auto& [bed, b] : beds_) out.push_back(bed);
  return out;
}

nlohmann::json ClinicView::overview(Clock::time_point now) const {
  auto list = nlohmann::json::array();
  for (const auto& [bed, b] : beds_) {
    nlohmann::json e{{"bed", bed}};
    int ok = 0;
    std::string health = "ok";
    for (const auto& [name, s] : b.services) {
      if (s.state == msg::HEALTH_STOPPING) continue;  // a service that ended in order
      const bool silent = now - s.seen > kSilentAfter;
      if (!silent && (s.state == msg::HEALTH_OK || s.state == msg::HEALTH_DEGRADED)) ++ok;
      if (silent) {
        health = "silent";
      } else if (s.state == msg::HEALTH_FAULT && health != "silent") {
        health = "fault";
      } else if (s.state == msg::HEALTH_DEGRADED && health == "ok") {
        health = "degraded";
      }
    }
    e["services_ok"] = ok;
    e["services_total"] = b.services.size();
    e["health"] = b.services.empty() ? "silent" : health;
    if (b.have_state) {
      const auto& s = b.state;
      e["phase"] = phase_enum_name(s.phase());
      e["aan_state"] = aan_enum_name(s.aan_state());
      e["repetition"] = s.repetition();
      e["repetitions_total"] = s.repetitions_total();
      e["repetitions_remaining"] = s.repetitions_remaining();
      e["pain"] = s.pain() < 0 ? nlohmann::json(nullptr) : nlohmann::json(s.pain());
      e["pain_threshold"] = s.pain_threshold();
      e["estop_engaged"] = s.estop_engaged();
      e["age_ms"] =
          std::chrono::duration_cast<std::chrono::milliseconds>(now - b.state_seen).count();
    } else {
      e["phase"] = nullptr;
      e["age_ms"] = nullptr;
    }
    list.push_back(std::move(e));
  }
  return {{"type", "overview"}, {"beds", std::move(list)}};
}

std::optional<nlohmann::json> EmgDecimator::on_frame(const msg::EmgFrame& f) {
  const unsigned n = f.channel_count();
  const std::size_t per = f.samples_per_channel();
  if (n == 0 || n > 8 || per == 0 || f.samples_uv().size() != per * n || !(f.sample_rate_hz() > 0))
    return std::nullopt;
  if (f.sample_rate_hz() != rate_ || n != channels_ || f.first_sample_index() != next_index_ ||
      batch_start_ns_ < 0) {
    rate_ = f.sample_rate_hz();
    channels_ = n;
    bucket_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(rate_ / max_points_)));
    in_bucket_ = 0;
    peak_.assign(n, 0.0f);
    points_.assign(n, {});
    batch_start_ns_ = f.source_timestamp_ns();
    next_flush_ns_ = batch_start_ns_ + period_ns_;
  }
  next_index_ = f.first_sample_index() + per;
  const auto& x = f.samples_uv();
  for (std::size_t i = 0; i < per; ++i) {
    for (unsigned c = 0; c < n; ++c) {
      const float v = x[i * n + c];
      if (in_bucket_ == 0 || std::fabs(v) > std::fabs(peak_[c]))
        peak_[c] = std::isfinite(v) ? v : 0.0f;
    }
    if (++in_bucket_ == bucket_) {
      for (unsigned c = 0; c < n; ++c) points_[c].push_back(peak_[c]);
      in_bucket_ = 0;
    }
  }
  const auto frame_end_ns = f.source_timestamp_ns() + static_cast<std::int64_t>(1e9 * per / rate_);
  if (frame_end_ns < next_flush_ns_ || points_[0].empty()) return std::nullopt;
  nlohmann::json out{{"type", "emg"},           {"bed", f.bed_id()},
                     {"t_ns", batch_start_ns_}, {"rate_hz", rate_ / static_cast<double>(bucket_)},
                     {"channel_count", n},      {"samples", points_}};
  for (auto& p : points_) p.clear();
  // The next batch starts at the first sample of the next bucket.
  batch_start_ns_ = frame_end_ns - static_cast<std::int64_t>(1e9 * in_bucket_ / rate_);
  next_flush_ns_ = frame_end_ns + period_ns_;
  return out;
}

bool Thinner::offer(const std::string& key, Clock::time_point now) {
  return offer(key, now, period_);
}

bool Thinner::offer(const std::string& key, Clock::time_point now,
                    std::chrono::milliseconds period) {
  auto& s = slots_[key];
  s.period = period;
  if (now - s.last >= period) {
    s.last = now;
    s.pending = false;
    return true;
  }
  s.pending = true;
  return false;
}

void Thinner::sent(const std::string& key, Clock::time_point now) {
  auto& s = slots_[key];
  if (s.period.count() == 0) s.period = period_;
  s.last = now;
  s.pending = false;
}

std::vector<std::string> Thinner::due(Clock::time_point now) {
  std::vector<std::string> out;
  for (auto& [key, s] : slots_) {
    if (s.pending && now - s.last >= s.period) {
      s.pending = false;
      s.last = now;
      out.push_back(key);
    }
  }
  return out;
}

nlohmann::json foxglove_server_info(const std::string& name, const std::string& session_id) {
  return {{"op", "serverInfo"},
          {"name", name},
          {"capabilities", nlohmann::json::array()},
          {"supportedEncodings", nlohmann::json::array()},
          {"metadata", nlohmann::json::object()},
          {"sessionId", session_id}};
}

nlohmann::json foxglove_advertise(const std::vector<FoxgloveChannel>& channels) {
  auto list = nlohmann::json::array();
  for (const auto& c : channels) {
    list.push_back({{"id", c.id},
                    {"topic", c.topic},
                    {"encoding", "cdr"},
                    {"schemaName", c.schema_name},
                    {"schema", c.schema},
                    {"schemaEncoding", "omgidl"}});
  }
  return {{"op", "advertise"}, {"channels", std::move(list)}};
}

std::string foxglove_message(std::uint32_t subscription, std::uint64_t receive_ns,
                             const std::uint8_t* data, std::size_t size) {
  std::string out(1 + 4 + 8 + size, '\0');
  out[0] = 0x01;
  for (int i = 0; i < 4; ++i) out[1 + i] = static_cast<char>((subscription >> (8 * i)) & 0xff);
  for (int i = 0; i < 8; ++i) out[5 + i] = static_cast<char>((receive_ns >> (8 * i)) & 0xff);
  if (size > 0) std::memcpy(&out[13], data, size);
  return out;
}

FoxgloveRequest parse_foxglove_request(const std::string& text) {
  FoxgloveRequest r;
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception&) {
    r.error = "not JSON";
    return r;
  }
  if (!j.is_object() || !j.contains("op") || !j["op"].is_string()) {
    r.error = "'op' missing";
    return r;
  }
  const auto op = j["op"].get<std::string>();
  const auto u32 = [](const nlohmann::json& v) {
    return v.is_number_unsigned() && v.get<std::uint64_t>() <= 0xffffffffu;
  };
  if (op == "subscribe") {
    if (!j.contains("subscriptions") || !j["subscriptions"].is_array()) {
      r.error = "subscribe: 'subscriptions' must be a list";
      return r;
    }
    for (const auto& s : j["subscriptions"]) {
      if (!s.is_object() || !s.contains("id") || !s.contains("channelId") || !u32(s["id"]) ||
          !u32(s["channelId"])) {
        r.error = "subscribe: each subscription needs an unsigned 'id' and 'channelId'";
        return r;
      }
      r.subscribe.emplace_back(s["id"].get<std::uint32_t>(), s["channelId"].get<std::uint32_t>());
    }
    r.kind = FoxgloveRequest::Kind::kSubscribe;
    return r;
  }
  if (op == "unsubscribe") {
    if (!j.contains("subscriptionIds") || !j["subscriptionIds"].is_array()) {
      r.error = "unsubscribe: 'subscriptionIds' must be a list";
      return r;
    }
    for (const auto& s : j["subscriptionIds"]) {
      if (!u32(s)) {
        r.error = "unsubscribe: subscription ids must be unsigned";
        return r;
      }
      r.unsubscribe.push_back(s.get<std::uint32_t>());
    }
    r.kind = FoxgloveRequest::Kind::kUnsubscribe;
    return r;
  }
  r.kind = FoxgloveRequest::Kind::kRefused;
  r.error = "'" + op.substr(0, 64) + "' is not offered by this read-only server";
  return r;
}

nlohmann::json foxglove_status(int level, const std::string& message) {
  return {{"op", "status"}, {"level", level}, {"message", message}};
}

}  // namespace rehab::console
