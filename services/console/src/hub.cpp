#include "rehab/console/hub.hpp"

#include <algorithm>
#include <cstdio>
#include <type_traits>

#include "rehab/common/time.hpp"
#include "rehab/common/types.hpp"
#include "rehab/idl/schemas.hpp"
#include "rehab/mcap/cdr.hpp"

namespace rehab::console {

namespace {

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// What the page gets of each topic: decoded samples, thinned (to at most one per `thin_ms`, the
// latest; 0: every sample) or not, must-arrive or not. Every message costs the page's main thread
// (it parses and dispatches each), and what it waits on delays the frame behind it: the health card
// and the commands' lines need no more than these rates.
struct PagePolicy {
  const char* topic;
  int thin_ms;
  bool critical;
};
const PagePolicy kPage[] = {
    {"rehab/session/state", 33, false},
    {"rehab/session/events", 0, true},
    {"rehab/session/outcome", 0, true},
    {"rehab/session/calibration", 0, true},
    {"rehab/emg/features", 33, false},
    {"rehab/emg/triggers", 0, true},
    {"rehab/emg/rest_calibration", 0, true},
    {"rehab/pain/estimate", 33, false},
    // The actuators' statuses are thinned like the rest, except a status whose safe-state fields
    // (armed, latched, every channel at 0, robot mode) changed: that one is sent at once, so what
    // the therapist sees after an emergency stop never waits for a display slot.
    {"rehab/robot/joint_state", 33, false},
    {"rehab/robot/status", 33, false},
    {"rehab/stim/status", 33, false},
    {"rehab/stim/command", 100, false},
    {"rehab/robot/command", 100, false},
    {"rehab/safety/events", 0, true},
    {"rehab/safety/estop", 0, true},
    // Per service; a heartbeat whose state or detail changed goes at once.
    {"rehab/health/heartbeat", 500, false},
};

}  // namespace

struct Hub::TopicInfo {
  const topics::TopicSpec* spec = nullptr;
  std::string schema;
  std::unique_ptr<mcap::CdrDecoder> decoder;
  bool page = false;
  std::chrono::milliseconds thin{0};  // 0: not thinned
  bool critical = false;
  std::uint64_t decode_errors = 0;
};

Hub::Hub(HubOptions options, std::shared_ptr<spdlog::logger> log)
    : options_(std::move(options)), log_(std::move(log)) {
  session_id_ = std::to_string(now_ns());
  if (!options_.audit_file.empty()) audit_ = std::make_unique<AuditLog>(options_.audit_file);
  latencies_ns_.assign(4096, 0);
  participant_ = std::make_unique<dds::Participant>(options_.dds);
  own_prefix_ = dds::to_hex(participant_->guid_prefix());
  for (const auto* spec : topics::all_topics()) {
    auto info = std::make_unique<TopicInfo>();
    info->spec = spec;
    info->schema = idl::schema_text(spec->idl_file);
    for (const auto& p : kPage) {
      if (std::string(p.topic) == spec->name) {
        info->page = true;
        info->thin = std::chrono::milliseconds(p.thin_ms);
        info->critical = p.critical;
      }
    }
    if (info->page) {
      info->decoder = std::make_unique<mcap::CdrDecoder>(
          mcap::idl::Schema::parse(info->schema, spec->idl_file + std::string(".idl")),
          spec->type_name);
    }
    topics_[spec->name] = std::move(info);
  }
  if (options_.foxglove && !options_.all_beds) {
    // A bed's console advertises every topic of its bed from the start.
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto* spec : topics::all_topics())
      channel_for(options_.dds.bed_id, *topics_[spec->name]);
  }
  for (const auto* spec : topics::all_topics()) {
    visit_topic_type(spec->type_name, [&](auto tag) {
      using T = typename decltype(tag)::type;
      try {
        add_reader<T>(*spec);
      } catch (const std::exception& e) {
        log_->warn("not reading {}: {}", spec->name, e.what());
      }
    });
  }
  if (options_.may_command) {
    control_writer_ = participant_->make_writer<msg::SessionControl>(topics::kSessionControl);
    estop_writer_ = participant_->make_writer<msg::EmergencyStop>(topics::kEmergencyStop);
  }
  ticker_ = std::thread([this] {
    auto next_overview = std::chrono::steady_clock::now();
    std::unique_lock<std::mutex> lock(tick_mutex_);
    while (!stopping_) {
      tick_cv_.wait_for(lock, std::chrono::milliseconds(5));
      if (stopping_) break;
      lock.unlock();
      tick();
      if (std::chrono::steady_clock::now() >= next_overview) {
        next_overview += std::chrono::milliseconds(500);
        std::vector<std::shared_ptr<Client>> clients;
        nlohmann::json all;
        {
          std::lock_guard<std::mutex> l(mutex_);
          clients = clients_;
          all = view_.overview(std::chrono::steady_clock::now());
        }
        for (const auto& c : clients) {
          if (c->kind != Client::Kind::kConsole) continue;
          nlohmann::json mine{{"type", "overview"}, {"beds", nlohmann::json::array()}};
          for (const auto& b : all["beds"]) {
            if (c->viewer.holds(b["bed"].get<std::string>())) {
              mine["beds"].push_back(b);
            }
          }
          push(*c, {std::make_shared<const std::string>(mine.dump()), false, false, steady_ns()});
        }
      }
      lock.lock();
    }
  });
}

Hub::~Hub() {
  {
    std::lock_guard<std::mutex> lock(tick_mutex_);
    stopping_ = true;
  }
  tick_cv_.notify_all();
  if (ticker_.joinable()) ticker_.join();
  // Readers first (their callbacks use everything else), not under mutex_.
  readers_.clear();
  control_writer_.reset();
  estop_writer_.reset();
  participant_.reset();
}

template <class T>
void Hub::add_reader(const topics::TopicSpec& spec) {
  struct State {
    typename TypeSupportOf<T>::type type;
    eprosima::fastrtps::rtps::SerializedPayload_t payload{1024};
    std::mutex mutex;
  };
  auto st = std::make_shared<State>();
  TopicInfo* info = topics_.at(spec.name).get();
  auto reader = participant_->make_reader<T>(
      spec, {[this, st, info](const T& s, const dds::fdds::SampleInfo&) {
        const auto received = steady_ns();
        samples_.fetch_add(1, std::memory_order_relaxed);
        if constexpr (std::is_same_v<T, msg::SessionState>) {
          std::lock_guard<std::mutex> lock(mutex_);
          view_.on_state(s, std::chrono::steady_clock::now());
        }
        if constexpr (std::is_same_v<T, msg::Heartbeat>) {
          std::lock_guard<std::mutex> lock(mutex_);
          view_.on_heartbeat(s, std::chrono::steady_clock::now());
        }
        if constexpr (std::is_same_v<T, msg::SessionEvent>) on_session_event(s);
        if constexpr (std::is_same_v<T, msg::StimulatorStatus>) on_stim_status(s);
        if constexpr (std::is_same_v<T, msg::RobotStatus>) on_robot_status(s);
        if constexpr (std::is_same_v<T, msg::EmgFrame>) {
          std::optional<nlohmann::json> points;
          {
            std::lock_guard<std::mutex> lock(mutex_);
            points = emg_[s.bed_id()].on_frame(s);
          }
          if (points)
            to_watchers(s.bed_id(), std::make_shared<const std::string>(points->dump()), false,
                        received);
        }
        std::lock_guard<std::mutex> lock(st->mutex);
        auto* sample = const_cast<T*>(&s);
        const auto size = st->type.getSerializedSizeProvider(sample)();
        if (st->payload.max_size < size) st->payload.reserve(size);
        st->payload.length = 0;
        st->payload.pos = 0;
        if (!st->type.serialize(sample, &st->payload)) return;
        bool urgent = false;
        if constexpr (std::is_same_v<T, msg::StimulatorStatus> ||
                      std::is_same_v<T, msg::RobotStatus>) {
          std::uint32_t sig = 0;
          if constexpr (std::is_same_v<T, msg::StimulatorStatus>) {
            bool zero = true;
            for (const auto& o : s.outputs()) zero = zero && o.amplitude() == 0;
            sig = (s.armed() ? 1u : 0u) | (s.estop_latched() ? 2u : 0u) | (zero ? 4u : 0u) |
                  (static_cast<std::uint32_t>(s.mode()) << 3);
          } else {
            sig = (s.armed() ? 1u : 0u) | (s.estop_latched() ? 2u : 0u) |
                  (static_cast<std::uint32_t>(s.mode()) << 2);
          }
          std::lock_guard<std::mutex> lock(mutex_);
          auto [it, fresh] =
              safety_signature_.try_emplace(s.bed_id() + "|" + info->spec->name, sig);
          urgent = fresh || it->second != sig;
          it->second = sig;
        }
        std::string subkey;
        if constexpr (std::is_same_v<T, msg::Heartbeat>) {
          subkey = s.service();
          const auto sig = std::to_string(static_cast<int>(s.state())) + "|" + s.detail();
          std::lock_guard<std::mutex> lock(mutex_);
          auto [it, fresh] = health_signature_.try_emplace(s.bed_id() + "|" + subkey, sig);
          urgent = fresh || it->second != sig;
          it->second = sig;
        }
        on_cdr(*info->spec, *info, s.bed_id(), st->payload.data, st->payload.length,
               s.source_timestamp_ns(), received, urgent, subkey);
      }},
      options_.all_beds);
  readers_.push_back(std::shared_ptr<dds::Reader<T>>(std::move(reader)));
}

std::uint32_t Hub::channel_for(const std::string& bed, TopicInfo& info) {
  const auto key = std::make_pair(bed, std::string(info.spec->name));
  const auto it = channels_.find(key);
  if (it != channels_.end()) return it->second;
  FoxgloveChannel ch{next_channel_++, "/" + bed + "/" + info.spec->name, info.spec->type_name,
                     info.schema};
  channels_.emplace(key, ch.id);
  channel_list_.push_back(ch);
  // Announce it to every Foxglove viewer of that bed.
  const auto text = std::make_shared<const std::string>(foxglove_advertise({ch}).dump());
  for (const auto& c : clients_) {
    if (c->kind == Client::Kind::kFoxglove && c->viewer.holds(bed)) {
      push(*c, {text, false, true, 0});
    }
  }
  return ch.id;
}

void Hub::on_cdr(const topics::TopicSpec& spec, TopicInfo& info, const std::string& bed,
                 const std::uint8_t* data, std::size_t size, std::int64_t t_ns,
                 std::int64_t received_ns, bool urgent, const std::string& subkey) {
  std::vector<std::shared_ptr<Client>> foxglove;
  bool watched = false;
  std::uint32_t channel = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (options_.foxglove) channel = channel_for(bed, info);
    for (const auto& c : clients_) {
      if (c->kind == Client::Kind::kFoxglove) {
        std::lock_guard<std::mutex> cl(c->mutex);
        if (c->subscriptions.count(channel) != 0) foxglove.push_back(c);
      } else if (info.page) {
        std::lock_guard<std::mutex> cl(c->mutex);
        watched = watched || (c->watched && *c->watched == bed);
      }
    }
    if (watched && info.thin.count() > 0) {
      const auto key = bed + "|" + spec.name + (subkey.empty() ? "" : "|" + subkey);
      if (urgent) {
        thinned_.erase(key);  // this one is newer than a pending one, and goes now
        thinner_.sent(key, std::chrono::steady_clock::now());
      } else if (!thinner_.offer(key, std::chrono::steady_clock::now(), info.thin)) {
        auto& slot = thinned_[key];
        slot.first = &info;
        slot.second.assign(data, data + size);
        thinned_t_[key] = t_ns;
        watched = false;  // sent by the ticker when due
      }
    }
  }
  for (const auto& c : foxglove) {
    std::uint32_t sub = 0;
    {
      std::lock_guard<std::mutex> cl(c->mutex);
      const auto it = c->subscriptions.find(channel);
      if (it == c->subscriptions.end()) continue;
      sub = it->second;
    }
    push(*c, {std::make_shared<const std::string>(
                  foxglove_message(sub, static_cast<std::uint64_t>(now_ns()), data, size)),
              true, false, received_ns});
  }
  if (watched)
    send_page_sample(info, bed, std::vector<std::uint8_t>(data, data + size), t_ns, received_ns);
}

void Hub::send_page_sample(TopicInfo& info, const std::string& bed,
                           const std::vector<std::uint8_t>& cdr, std::int64_t t_ns,
                           std::int64_t received_ns) {
  nlohmann::json data;
  std::string error;
  if (!info.decoder || !info.decoder->decode(cdr.data(), cdr.size(), data, error)) {
    if (info.decode_errors++ % 1000 == 0)
      log_->warn("cannot decode a sample of {}: {}", info.spec->name, error);
    return;
  }
  nlohmann::json m{{"type", "sample"},
                   {"bed", bed},
                   {"topic", info.spec->name},
                   {"t_ns", t_ns},
                   {"data", std::move(data)}};
  to_watchers(bed,
              std::make_shared<const std::string>(
                  m.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)),
              info.critical, received_ns);
}

void Hub::to_watchers(const std::string& bed, const std::shared_ptr<const std::string>& text,
                      bool critical, std::int64_t received_ns) {
  std::vector<std::shared_ptr<Client>> to;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& c : clients_) {
      if (c->kind != Client::Kind::kConsole) continue;
      std::lock_guard<std::mutex> cl(c->mutex);
      if (c->watched && *c->watched == bed) to.push_back(c);
    }
  }
  for (const auto& c : to) push(*c, {text, false, critical, received_ns});
}

void Hub::push(Client& c, OutMessage m) {
  if (!c.outbox.push(std::move(m))) {
    // Closed (stalled): its sender ends the connection when woken.
  }
  if (c.wake) c.wake();
}

void Hub::tick() {
  const auto now = std::chrono::steady_clock::now();
  std::vector<std::tuple<TopicInfo*, std::string, std::vector<std::uint8_t>, std::int64_t>> due;
  std::vector<std::tuple<std::weak_ptr<Client>, std::int64_t, bool, std::string, std::string>>
      answers;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& key : thinner_.due(now)) {
      auto it = thinned_.find(key);
      if (it == thinned_.end()) continue;
      const auto bed = key.substr(0, key.find('|'));
      due.emplace_back(it->second.first, bed, std::move(it->second.second), thinned_t_[key]);
      thinned_.erase(it);
    }
  }
  {
    std::lock_guard<std::mutex> lock(pending_mutex_);
    for (auto it = pending_commands_.begin(); it != pending_commands_.end();) {
      if (now < it->second.deadline) {
        ++it;
        continue;
      }
      answers.emplace_back(it->second.client, it->second.id, false,
                           "no answer from the coordinator of bed " + it->second.bed +
                               " within 3 s: the command may not have reached it",
                           "console");
      it = pending_commands_.erase(it);
    }
    for (auto it = pending_estops_.begin(); it != pending_estops_.end();) {
      if (now < it->deadline) {
        // Not confirmed yet: the same latched stop (its first stamp) again 25, 50, 100, ... ms
        // later. A bridge that dropped the first sample (a secure handshake with a rematched
        // writer not finished on its side) would otherwise get it only at the writer's next
        // heartbeat, about a second later; a second copy of a latched stop changes nothing.
        if (now >= it->next_write && estop_writer_) {
          estop_writer_->write(it->sample);
          ++it->writes;
          it->gap *= 2;
          it->next_write = now + it->gap;
        }
        ++it;
        continue;
      }
      answers.emplace_back(it->client, it->id, false,
                           "emergency stop written " + std::to_string(it->writes) +
                               " times; not confirmed within 3 s: " +
                               (it->stim_safe ? "" : "no stimulator status at 0 ") +
                               (it->robot_safe ? "" : "no robot status SAFE"),
                           "console");
      it = pending_estops_.erase(it);
    }
  }
  for (auto& [info, bed, cdr, t] : due) send_page_sample(*info, bed, cdr, t, steady_ns());
  for (auto& [client, id, ok, text, by] : answers) {
    if (auto c = client.lock()) answer(c, id, ok, text, by);
  }
}

void Hub::attach(const std::shared_ptr<Client>& c) {
  std::lock_guard<std::mutex> lock(mutex_);
  clients_.push_back(c);
}

void Hub::detach(const std::shared_ptr<Client>& c) {
  std::lock_guard<std::mutex> lock(mutex_);
  clients_.erase(std::remove(clients_.begin(), clients_.end(), c), clients_.end());
}

std::vector<std::string> Hub::beds() const {
  std::lock_guard<std::mutex> lock(mutex_);
  auto b = view_.beds();
  if (!options_.all_beds && std::find(b.begin(), b.end(), options_.dds.bed_id) == b.end())
    b.push_back(options_.dds.bed_id);
  return b;
}

std::string Hub::issuer(const Viewer& v) const {
  return "console:" + v.user + "@" + options_.host_name;
}

void Hub::greet(const std::shared_ptr<Client>& c) {
  if (c->kind == Client::Kind::kFoxglove) {
    push(*c, {std::make_shared<const std::string>(
                  foxglove_server_info("hybrid-rehab console", session_id_).dump()),
              false, true, 0});
    std::vector<FoxgloveChannel> mine;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      for (const auto& ch : channel_list_) {
        const auto bed = ch.topic.substr(1, ch.topic.find('/', 1) - 1);
        if (c->viewer.holds(bed)) {
          mine.push_back(ch);
        }
      }
    }
    push(*c,
         {std::make_shared<const std::string>(foxglove_advertise(mine).dump()), false, true, 0});
    return;
  }
  auto beds = this->beds();
  if (!c->viewer.beds.empty()) {
    beds.erase(std::remove_if(beds.begin(), beds.end(),
                              [&](const std::string& b) { return !c->viewer.holds(b); }),
               beds.end());
  }
  const bool can = c->viewer.role == Role::kTherapist && options_.may_command &&
                   !options_.all_beds && c->viewer.holds(options_.dds.bed_id);
  nlohmann::json hello{{"type", "hello"},
                       {"user", c->viewer.user},
                       {"role", role_name(c->viewer.role)},
                       {"can_command", can},
                       {"beds", beds},
                       {"bed", nullptr},
                       {"console_bed", options_.all_beds ? nlohmann::json(nullptr)
                                                         : nlohmann::json(options_.dds.bed_id)},
                       {"server_time_ns", now_ns()}};
  push(*c, {std::make_shared<const std::string>(hello.dump()), false, true, 0});
}

void Hub::audit(Client& c, AuditRecord r) {
  if (!audit_) return;
  {
    std::lock_guard<std::mutex> lock(c.asked_mutex);
    if (r.event == "request") {
      c.asked[r.id] = {r.bed, r.command};
      if (c.asked.size() > 256) c.asked.erase(c.asked.begin());
    } else if (r.event == "answer") {
      const auto it = c.asked.find(r.id);
      if (it != c.asked.end()) {
        if (r.bed.empty()) r.bed = it->second.first;
        if (r.command.empty()) r.command = it->second.second;
        c.asked.erase(it);
      }
    }
  }
  r.wall_ns = now_ns();
  r.user = c.viewer.user;
  r.role = role_name(c.viewer.role);
  r.remote = c.remote;
  if (!audit_->append(r))
    log_->error("audit file: {} (record: {} {} of user {})", audit_->error(), r.event, r.command,
                r.user);
}

void Hub::answer(const std::shared_ptr<Client>& c, std::int64_t id, bool accepted,
                 const std::string& text, const std::string& by) {
  {
    AuditRecord r;
    r.event = "answer";
    r.id = id;
    r.accepted = accepted;
    r.by = by;
    r.text = text;
    audit(*c, std::move(r));
  }
  push(*c, {std::make_shared<const std::string>(
                answer_json(id, accepted, text, by)
                    .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)),
            false, true, 0});
}

void Hub::on_console_frame(const std::shared_ptr<Client>& c, const std::string& text) {
  const auto m = parse_client_message(text);
  switch (m.kind) {
    case ClientMessage::Kind::kInvalid:
      if (m.id != 0) {
        AuditRecord r;
        r.event = "request";
        r.id = m.id;
        r.command = "(invalid)";
        r.text = m.error;
        audit(*c, std::move(r));
        answer(c, m.id, false, "refused: " + m.error, "console");
      } else {
        push(*c, {std::make_shared<const std::string>(
                      nlohmann::json{{"type", "error"}, {"text", m.error}}.dump()),
                  false, true, 0});
      }
      return;
    case ClientMessage::Kind::kWatch: {
      if (m.watch.bed && !c->viewer.holds(*m.watch.bed)) {
        push(*c, {std::make_shared<const std::string>(nlohmann::json{
                      {"type", "error"},
                      {"text", "user " + c->viewer.user + " may not watch bed " +
                                   *m.watch.bed}}.dump()),
                  false, true, 0});
        return;
      }
      std::lock_guard<std::mutex> cl(c->mutex);
      c->watched = m.watch.bed;
      return;
    }
    case ClientMessage::Kind::kCommand:
      command(c, m.command);
      return;
    case ClientMessage::Kind::kEstop:
      estop(c, m.estop);
      return;
  }
}

void Hub::command(const std::shared_ptr<Client>& c, const CommandRequest& r) {
  {
    AuditRecord a;
    a.event = "request";
    a.id = r.id;
    a.bed = r.bed;
    a.command = r.name;
    if (command_has_value(r.command)) a.value = r.value;
    if (r.command == msg::CMD_SET_MANUAL_STIM_MODE) a.detail = manual_mode_name(r.mode);
    if (r.command == msg::CMD_SET_STIM_ACTIVATION)
      a.detail = r.activation == msg::STIM_ACTIVATION_MANUAL ? "STIM_ACTIVATION_MANUAL"
                                                             : "STIM_ACTIVATION_AUTOMATIC";
    audit(*c, std::move(a));
  }
  if (const auto why =
          refuse_command(c->viewer, r.bed, r.command, r.value,
                         options_.may_command && !options_.all_beds, options_.dds.bed_id)) {
    log_->warn("command {} for bed {} from user {} ({}): {}", r.name, r.bed, c->viewer.user,
               role_name(c->viewer.role), *why);
    answer(c, r.id, false, *why, "console");
    return;
  }
  msg::SessionControl s;
  s.command(r.command);
  s.value(r.value);
  s.stim_mode(r.mode);
  s.stim_activation(r.activation);
  s.issuer(issuer(c->viewer));
  bool ok = false;
  {
    // Under the lock of the pending answers, so that the coordinator's answer cannot arrive before
    // it is expected. Not under mutex_: the console reads this topic too, and Fast DDS delivers a
    // write to the same participant's reader inside write().
    std::lock_guard<std::mutex> lock(pending_mutex_);
    ok = control_writer_->write(s) && control_writer_->counters().matched.load() > 0;
    if (ok) {
      pending_commands_[s.sequence_number()] = PendingCommand{
          c, r.id, r.bed, std::chrono::steady_clock::now() + std::chrono::seconds(3)};
    }
  }
  log_->info("command {} (value {}) for bed {} by user {}: {}", r.name, r.value, r.bed,
             c->viewer.user,
             ok ? "written, sequence " + std::to_string(s.sequence_number())
                : "not written (no coordinator matched)");
  if (!ok)
    answer(c, r.id, false, "refused: no coordinator of bed " + r.bed + " is reachable", "console");
}

void Hub::estop(const std::shared_ptr<Client>& c, const EstopRequest& r) {
  const auto record = [&] {
    AuditRecord a;
    a.event = "request";
    a.id = r.id;
    a.bed = r.bed;
    a.command = "estop";
    audit(*c, std::move(a));
  };
  if (const auto why =
          refuse_command(c->viewer, r.bed, msg::CMD_ESTOP, 0,
                         options_.may_command && !options_.all_beds, options_.dds.bed_id)) {
    log_->warn("emergency stop for bed {} from user {}: {}", r.bed, c->viewer.user, *why);
    record();
    answer(c, r.id, false, *why, "console");
    return;
  }
  msg::EmergencyStop e;
  e.engaged(true);
  e.issuer(issuer(c->viewer));
  e.reason("emergency stop button of the console");
  bool ok = false;
  {
    std::lock_guard<std::mutex> lock(pending_mutex_);
    ok = estop_writer_->write(e);
    if (ok) {
      const auto now = std::chrono::steady_clock::now();
      PendingEstop p{c, r.id, r.bed, e.source_timestamp_ns(), now + std::chrono::seconds(3), e, {}};
      p.next_write = now + p.gap;
      pending_estops_.push_back(std::move(p));
    }
  }
  // Recorded after the stop is written: the disk never delays an emergency stop.
  record();
  log_->warn("EMERGENCY STOP for bed {} by user {} ({} readers matched)", r.bed, c->viewer.user,
             estop_writer_->counters().matched.load());
  if (!ok) answer(c, r.id, false, "the emergency stop could not be written", "console");
}

void Hub::on_session_event(const msg::SessionEvent& e) {
  if (e.verdict() == msg::VERDICT_NONE || e.command_participant() != own_prefix_) return;
  std::shared_ptr<Client> c;
  std::int64_t id = 0;
  {
    std::lock_guard<std::mutex> lock(pending_mutex_);
    const auto it = pending_commands_.find(e.command_sequence());
    if (it == pending_commands_.end()) return;
    c = it->second.client.lock();
    id = it->second.id;
    pending_commands_.erase(it);
  }
  if (c) answer(c, id, e.verdict() == msg::VERDICT_ACCEPTED, e.text(), "coordinator");
}

void Hub::on_stim_status(const msg::StimulatorStatus& s) {
  bool zero = !s.armed();
  for (const auto& o : s.outputs()) zero = zero && o.amplitude() == 0;
  if (zero) confirm_estops(s.bed_id(), s.source_timestamp_ns(), true);
}

void Hub::on_robot_status(const msg::RobotStatus& s) {
  if (s.mode() == msg::ROBOT_SAFE && !s.armed())
    confirm_estops(s.bed_id(), s.source_timestamp_ns(), false);
}

void Hub::confirm_estops(const std::string& bed, std::int64_t stamped_ns, bool stimulator) {
  std::vector<std::tuple<std::shared_ptr<Client>, std::int64_t, std::int64_t, int>> done;
  {
    std::lock_guard<std::mutex> lock(pending_mutex_);
    for (auto it = pending_estops_.begin(); it != pending_estops_.end();) {
      // Only a status stamped after the stop was written confirms it.
      if (it->bed == bed && stamped_ns >= it->written_ns)
        (stimulator ? it->stim_safe : it->robot_safe) = true;
      if (it->stim_safe && it->robot_safe) {
        if (auto c = it->client.lock())
          done.emplace_back(c, it->id, now_ns() - it->written_ns, it->writes);
        it = pending_estops_.erase(it);
      } else {
        ++it;
      }
    }
  }
  for (auto& [c, id, ns, writes] : done) {
    answer(c, id, true,
           "emergency stop: stimulator at 0 and robot SAFE (" + std::to_string(ns / 1000000) +
               " ms" + (writes > 1 ? ", written " + std::to_string(writes) + " times" : "") + ")",
           "bridges");
  }
}

void Hub::on_foxglove_frame(const std::shared_ptr<Client>& c, const std::string& text) {
  const auto r = parse_foxglove_request(text);
  if (r.kind == FoxgloveRequest::Kind::kSubscribe) {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const auto& [sub, channel] : r.subscribe) {
      const auto it = std::find_if(channel_list_.begin(), channel_list_.end(),
                                   [&](const FoxgloveChannel& ch) { return ch.id == channel; });
      const auto bed = it == channel_list_.end() ? std::string()
                                                 : it->topic.substr(1, it->topic.find('/', 1) - 1);
      if (it == channel_list_.end() || !c->viewer.holds(bed)) {
        push(*c, {std::make_shared<const std::string>(
                      foxglove_status(1, "unknown channel " + std::to_string(channel)).dump()),
                  false, true, 0});
        continue;
      }
      std::lock_guard<std::mutex> cl(c->mutex);
      c->subscriptions[channel] = sub;
    }
    return;
  }
  if (r.kind == FoxgloveRequest::Kind::kUnsubscribe) {
    std::lock_guard<std::mutex> cl(c->mutex);
    for (const auto sub : r.unsubscribe) {
      for (auto it = c->subscriptions.begin(); it != c->subscriptions.end();) {
        it = it->second == sub ? c->subscriptions.erase(it) : std::next(it);
      }
    }
    return;
  }
  push(*c,
       {std::make_shared<const std::string>(foxglove_status(2, r.error).dump()), false, true, 0});
}

void Hub::frame_sent(std::int64_t received_steady_ns) {
  frames_sent_.fetch_add(1, std::memory_order_relaxed);
  if (received_steady_ns <= 0) return;
  std::lock_guard<std::mutex> lock(mutex_);
  latencies_ns_[latency_next_] = steady_ns() - received_steady_ns;
  latency_next_ = (latency_next_ + 1) % latencies_ns_.size();
  ++latency_count_;
}

HubStats Hub::stats() const {
  HubStats s;
  s.samples = samples_.load();
  s.frames_sent = frames_sent_.load();
  std::vector<std::int64_t> l;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    s.viewers = clients_.size();
    for (const auto& c : clients_) s.dropped += c->outbox.dropped_total();
    s.latency_count = latency_count_;
    l.assign(latencies_ns_.begin(),
             latencies_ns_.begin() + static_cast<std::ptrdiff_t>(std::min<std::uint64_t>(
                                         latency_count_, latencies_ns_.size())));
  }
  if (!l.empty()) {
    std::sort(l.begin(), l.end());
    s.latency_p50_us = l[l.size() / 2] / 1e3;
    s.latency_p99_us = l[std::min(l.size() - 1, l.size() * 99 / 100)] / 1e3;
  }
  return s;
}

}  // namespace rehab::console
