// The console's DDS side and its fan-out to viewers: one participant reading every topic of its
// bed (or of every bed), the clinic overview, the page's decoded samples (thinned for periodic
// streams), raw EMG at display resolution, Foxglove channels with the CDR of each sample, and the
// therapist's commands and emergency stops with the answers that confirm them.
//
// Threads: DDS callbacks only decode and enqueue into the viewers' bounded outboxes (never block on
// a viewer); a ticker thread sends the overview, due thinned samples and command time-outs.
#pragma once

#include <spdlog/spdlog.h>

#include <atomic>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "rehab/common/dds.hpp"
#include "rehab/console/audit.hpp"
#include "rehab/console/outbox.hpp"
#include "rehab/console/protocol.hpp"

namespace rehab::console {

struct Client {
  enum class Kind { kConsole, kFoxglove };
  Kind kind = Kind::kConsole;
  Viewer viewer;
  std::string remote;  // the viewer's address and port (for the audit file)
  Outbox outbox;
  // Set by the connection: wakes its sender (called from any thread, must not block).
  std::function<void()> wake;
  std::mutex mutex;
  std::optional<std::string> watched;                    // kConsole
  std::map<std::uint32_t, std::uint32_t> subscriptions;  // kFoxglove: channel id → subscription id
  // The audit file's requests awaiting their answer: id → (bed, command), so that an answer's
  // record names them too (at most the 256 newest).
  std::mutex asked_mutex;
  std::map<std::int64_t, std::pair<std::string, std::string>> asked;
};

struct HubOptions {
  dds::ParticipantOptions dds;
  bool all_beds = false;
  bool may_command = false;  // its DDS identity may write SessionControl and EmergencyStop
  bool foxglove = false;
  std::string host_name;   // for the issuer of commands
  std::string audit_file;  // every command, estop and answer, one JSON line each ("": none)
};

struct HubStats {
  std::uint64_t samples = 0;      // DDS samples received
  std::uint64_t frames_sent = 0;  // WebSocket frames sent
  std::uint64_t dropped = 0;      // display messages dropped, all viewers
  std::size_t viewers = 0;
  double latency_p50_us = 0, latency_p99_us = 0;  // DDS sample received → frame written (last 4096)
  std::uint64_t latency_count = 0;
};

class Hub {
 public:
  explicit Hub(HubOptions options, std::shared_ptr<spdlog::logger> log);
  ~Hub();
  Hub(const Hub&) = delete;
  Hub& operator=(const Hub&) = delete;

  void attach(const std::shared_ptr<Client>& c);
  void detach(const std::shared_ptr<Client>& c);
  // The first frames of a new connection (hello + overview, or serverInfo + advertise).
  void greet(const std::shared_ptr<Client>& c);
  void on_console_frame(const std::shared_ptr<Client>& c, const std::string& text);
  void on_foxglove_frame(const std::shared_ptr<Client>& c, const std::string& text);
  // A frame was written to a viewer's socket: its DDS receive time, for the latency figures.
  void frame_sent(std::int64_t received_steady_ns);

  bool may_command() const { return options_.may_command; }
  const std::string& bed() const { return options_.dds.bed_id; }
  bool all_beds() const { return options_.all_beds; }
  std::vector<std::string> beds() const;
  HubStats stats() const;
  dds::Participant& participant() { return *participant_; }

 private:
  struct TopicInfo;
  template <class T>
  void add_reader(const topics::TopicSpec& spec);
  void on_cdr(const topics::TopicSpec& spec, TopicInfo& info, const std::string& bed,
              const std::uint8_t* data, std::size_t size, std::int64_t t_ns,
              std::int64_t received_ns, bool urgent = false, const std::string& subkey = {});
  void send_page_sample(TopicInfo& info, const std::string& bed,
                        const std::vector<std::uint8_t>& cdr, std::int64_t t_ns,
                        std::int64_t received_ns);
  void to_watchers(const std::string& bed, const std::shared_ptr<const std::string>& text,
                   bool critical, std::int64_t received_ns);
  static void push(Client& c, OutMessage m);
  void on_session_event(const msg::SessionEvent& e);
  void on_stim_status(const msg::StimulatorStatus& s);
  void on_robot_status(const msg::RobotStatus& s);
  void confirm_estops(const std::string& bed, std::int64_t stamped_ns, bool stimulator);
  void answer(const std::shared_ptr<Client>& c, std::int64_t id, bool accepted,
              const std::string& text, const std::string& by);
  void audit(Client& c, AuditRecord r);
  void command(const std::shared_ptr<Client>& c, const CommandRequest& r);
  void estop(const std::shared_ptr<Client>& c, const EstopRequest& r);
  void tick();
  std::string issuer(const Viewer& v) const;
  std::uint32_t channel_for(const std::string& bed, TopicInfo& info);

  HubOptions options_;
  std::shared_ptr<spdlog::logger> log_;
  std::unique_ptr<AuditLog> audit_;
  std::unique_ptr<dds::Participant> participant_;
  std::vector<std::shared_ptr<void>> readers_;
  std::unique_ptr<dds::Writer<msg::SessionControl>> control_writer_;
  std::unique_ptr<dds::Writer<msg::EmergencyStop>> estop_writer_;
  std::string
      own_prefix_;  // this participant's GUID prefix (24 hex), as the coordinator's answers name it

  mutable std::mutex mutex_;  // everything below
  std::vector<std::shared_ptr<Client>> clients_;
  std::map<std::string, std::unique_ptr<TopicInfo>> topics_;  // by topic name
  ClinicView view_;
  Thinner thinner_{std::chrono::milliseconds(33)};
  std::map<std::string, std::uint32_t>
      safety_signature_;  // bed|topic → the actuator's last safe-state fields
  std::map<std::string, std::string>
      health_signature_;  // bed|service → its last heartbeat's state|detail
  std::map<std::string, std::pair<TopicInfo*, std::vector<std::uint8_t>>>
      thinned_;  // key → latest sample
  std::map<std::string, std::int64_t> thinned_t_;
  std::map<std::string, EmgDecimator> emg_;
  std::mutex pending_mutex_;  // the two lists below (never taken with mutex_ held, nor the reverse)
  struct PendingCommand {
    std::weak_ptr<Client> client;
    std::int64_t id;
    std::string bed;
    std::chrono::steady_clock::time_point deadline;
  };
  std::map<std::uint64_t, PendingCommand> pending_commands_;  // by SessionControl sequence number
  struct PendingEstop {
    std::weak_ptr<Client> client;
    std::int64_t id;
    std::string bed;
    std::int64_t written_ns;
    std::chrono::steady_clock::time_point deadline;
    msg::EmergencyStop sample;  // written again (same stamp) until both bridges confirm
    std::chrono::steady_clock::time_point next_write;
    std::chrono::milliseconds gap{25};
    int writes = 1;
    bool stim_safe = false;
    bool robot_safe = false;
  };
  std::vector<PendingEstop> pending_estops_;
  std::map<std::pair<std::string, std::string>, std::uint32_t>
      channels_;  // (bed, topic) → Foxglove channel
  std::vector<FoxgloveChannel> channel_list_;
  std::uint32_t next_channel_ = 1;
  std::atomic<std::uint64_t> samples_{0}, frames_sent_{0};
  std::vector<std::int64_t> latencies_ns_;  // ring of the last 4096
  std::size_t latency_next_ = 0;
  std::uint64_t latency_count_ = 0;
  std::string session_id_;

  std::mutex tick_mutex_;
  std::condition_variable tick_cv_;
  bool stopping_ = false;
  std::thread ticker_;
};

}  // namespace rehab::console
