// The console's WebSocket protocol (docs/console.md), without I/O: what a viewer may send and how
// it is checked, the clinic overview, the raw-EMG display decimation, the per-topic display
// thinning and the Foxglove WebSocket frames.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "common.h"  // generated from the IDL files (idl/)
#include "emg.h"
#include "rehab/console/credentials.hpp"
#include "safety.h"
#include "session.h"

namespace rehab::console {

// --- viewer → console ---------------------------------------------------------------------------

struct WatchRequest {
  std::optional<std::string> bed;  // nullopt: the overview only
};
struct CommandRequest {
  std::int64_t id = 0;
  std::string bed;
  msg::ControlCommand command = msg::CMD_PAUSE;
  double value = 0;
  msg::StimMode mode = msg::STIM_OFF;
  msg::StimActivation activation = msg::STIM_ACTIVATION_AUTOMATIC;  // set_stim_activation
  std::string name;                                                 // as the viewer named it
};
struct EstopRequest {
  std::int64_t id = 0;
  std::string bed;
};
struct ClientMessage {
  enum class Kind { kWatch, kCommand, kEstop, kInvalid } kind = Kind::kInvalid;
  WatchRequest watch;
  CommandRequest command;
  EstopRequest estop;
  std::int64_t id = 0;  // echoed in an error answer when the frame had one
  std::string error;    // kInvalid: what is wrong, naming the field
};

// Never throws: a malformed frame is kInvalid with the reason.
ClientMessage parse_client_message(const std::string& text);

// What the command names map to ("pause" → CMD_PAUSE, …); nullopt when unknown.
std::optional<msg::ControlCommand> command_from_name(const std::string& name);
std::optional<msg::StimMode> manual_mode_from_name(const std::string& name);
const char* manual_mode_name(msg::StimMode m);
// Whether the command carries a value (set_*).
bool command_has_value(msg::ControlCommand command);
// The console's own check of a command before it is written: the role, the user's beds, the
// console's own DDS permission, the value's range. nullopt: it may be written.
struct Viewer {
  std::string user;
  Role role = Role::kObserver;
  std::vector<std::string> beds;  // empty: every bed
  bool holds(const std::string& bed) const;
};
std::optional<std::string> refuse_command(const Viewer& v, const std::string& bed,
                                          msg::ControlCommand c, double value,
                                          bool console_may_command, const std::string& console_bed);

// --- console → viewer ---------------------------------------------------------------------------

nlohmann::json answer_json(std::int64_t id, bool accepted, const std::string& text,
                           const std::string& by);

// The clinic overview: the latest state, pain and health of every bed heard.
class ClinicView {
 public:
  using Clock = std::chrono::steady_clock;
  void on_state(const msg::SessionState& s, Clock::time_point now);
  void on_heartbeat(const msg::Heartbeat& h, Clock::time_point now);
  nlohmann::json overview(Clock::time_point now) const;
  std::vector<std::string> beds() const;

  static constexpr std::chrono::milliseconds kSilentAfter{1500};

 private:
  struct Service {
    msg::HealthState state = msg::HEALTH_STARTING;
    Clock::time_point seen{};
  };
  struct Bed {
    bool have_state = false;
    msg::SessionState state;
    Clock::time_point state_seen{};
    std::map<std::string, Service> services;
  };
  std::map<std::string, Bed> beds_;
};

// Raw EMG at display resolution: buckets of `ceil(rate / max_points_per_s)` samples, each shown as
// its sample of largest magnitude; flushed every `period` of source time as one `emg` message.
class EmgDecimator {
 public:
  explicit EmgDecimator(double max_points_per_s = 250,
                        std::chrono::milliseconds period = std::chrono::milliseconds(100))
      : max_points_(max_points_per_s),
        period_ns_(std::chrono::duration_cast<std::chrono::nanoseconds>(period).count()) {}
  // Returns a message to send when a period is complete (nullopt otherwise). A change of rate or
  // channel count, or a gap in sample indices, starts afresh.
  std::optional<nlohmann::json> on_frame(const msg::EmgFrame& f);

 private:
  double max_points_;
  std::int64_t period_ns_;
  double rate_ = 0;
  unsigned channels_ = 0;
  std::uint64_t next_index_ = 0;
  std::size_t bucket_ = 1;
  std::size_t in_bucket_ = 0;
  std::vector<float> peak_;
  std::vector<std::vector<float>> points_;
  std::int64_t batch_start_ns_ = -1;
  std::int64_t next_flush_ns_ = 0;
};

// Display thinning of periodic streams: at most one sample per `period` and key; the latest one
// waits, and is due at most `period` after the one before.
class Thinner {
 public:
  using Clock = std::chrono::steady_clock;
  explicit Thinner(std::chrono::milliseconds period) : period_(period) {}
  // True: send now. False: kept as the key's pending sample (replacing an older one). `period`:
  // this key's own (the constructor's when not given).
  bool offer(const std::string& key, Clock::time_point now);
  bool offer(const std::string& key, Clock::time_point now, std::chrono::milliseconds period);
  // A sample of `key` sent now outside the thinning (a change that must not wait): the period
  // starts again and nothing older is pending.
  void sent(const std::string& key, Clock::time_point now);
  // Keys whose pending sample is now due (each returned once).
  std::vector<std::string> due(Clock::time_point now);

 private:
  std::chrono::milliseconds period_;
  struct Slot {
    Clock::time_point last{};
    std::chrono::milliseconds period{0};
    bool pending = false;
  };
  std::map<std::string, Slot> slots_;
};

// --- Foxglove WebSocket protocol (foxglove.websocket.v1) -----------------------------------------

inline constexpr const char* kFoxgloveSubprotocol = "foxglove.websocket.v1";
inline constexpr const char* kConsoleSubprotocol = "rehab.console.v1";
struct FoxgloveChannel {
  std::uint32_t id;
  std::string topic;        // "/<bed>/<DDS topic>"
  std::string schema_name;  // IDL type, "rehab::msg::…"
  std::string schema;       // IDL text
};
nlohmann::json foxglove_server_info(const std::string& name, const std::string& session_id);
nlohmann::json foxglove_advertise(const std::vector<FoxgloveChannel>& channels);
// Binary message data: opcode 0x01, subscription id (u32 LE), receive time ns (u64 LE), payload.
std::string foxglove_message(std::uint32_t subscription, std::uint64_t receive_ns,
                             const std::uint8_t* data, std::size_t size);
struct FoxgloveRequest {
  enum class Kind { kSubscribe, kUnsubscribe, kRefused, kInvalid } kind = Kind::kInvalid;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> subscribe;  // (subscription id, channel id)
  std::vector<std::uint32_t> unsubscribe;
  std::string error;
};
FoxgloveRequest parse_foxglove_request(const std::string& text);
nlohmann::json foxglove_status(int level, const std::string& message);

}  // namespace rehab::console
