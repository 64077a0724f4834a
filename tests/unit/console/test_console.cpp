#include <gtest/gtest.h>
#include <openssl/evp.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>

#include "rehab/console/audit.hpp"
#include "rehab/console/credentials.hpp"
#include "rehab/console/outbox.hpp"
#include "rehab/console/protocol.hpp"

using namespace rehab;
using namespace rehab::console;

namespace {

std::string temp_file() {
  char name[] = "/tmp/rehab-console-test-XXXXXX";
  const int fd = ::mkstemp(name);
  ::close(fd);
  ::unlink(name);
  return name;
}

OutMessage text(const std::string& s, bool critical = false) {
  return OutMessage{std::make_shared<const std::string>(s), false, critical, 0};
}

msg::EmgFrame frame(std::uint64_t first, std::size_t per, unsigned channels, double rate,
                    float value) {
  msg::EmgFrame f;
  f.bed_id("bed1");
  f.first_sample_index(first);
  f.samples_per_channel(static_cast<std::uint32_t>(per));
  f.channel_count(static_cast<std::uint16_t>(channels));
  f.sample_rate_hz(rate);
  f.source_timestamp_ns(static_cast<std::int64_t>(1e9 * static_cast<double>(first) / rate));
  std::vector<float> s(per * channels, value);
  f.samples_uv(s);
  return f;
}

}  // namespace

// RFC 7914 section 11 gives PBKDF2-HMAC-SHA256 vectors; the first: P="passwd", S="salt", c=1.
TEST(ConsoleCredentials, Pbkdf2MatchesTheRfc7914Vector) {
  // "salt" in hex is 73616c74; the vector's first 32 bytes of output.
  EXPECT_EQ(pbkdf2_sha256_hex("passwd", "73616c74", 1),
            "55ac046e56e3089fec1691c22544b605f94185216dde0465e68b9d57c20dacbc");
}

TEST(ConsoleCredentials, AddUserThenVerifyAndRefuseAWrongPassword) {
  const auto f = temp_file();
  add_user(f, "alice", Role::kTherapist, {"bed1"}, "correct horse", 10000);
  add_user(f, "bob", Role::kObserver, {}, "battery staple", 10000);
  const auto users = load_credentials(f);
  ASSERT_EQ(users.size(), 2u);
  EXPECT_TRUE(verify_password(users[0], "correct horse"));
  EXPECT_FALSE(verify_password(users[0], "correct horsE"));
  EXPECT_EQ(users[1].role, Role::kObserver);
  EXPECT_TRUE(users[1].holds_bed("any"));
  EXPECT_FALSE(users[0].holds_bed("bed2"));
  // Replacing a user keeps one entry with a fresh salt.
  add_user(f, "alice", Role::kTherapist, {"bed1"}, "another password", 10000);
  const auto again = load_credentials(f);
  ASSERT_EQ(again.size(), 2u);
  EXPECT_NE(again[1].salt_hex, users[0].salt_hex);
  EXPECT_THROW(add_user(f, "carol", Role::kTherapist, {}, "short", 10000), CredentialsError);
  EXPECT_THROW(add_user(f, "bad name", Role::kTherapist, {}, "long enough", 10000),
               CredentialsError);
  std::remove(f.c_str());
}

TEST(ConsoleCredentials, MalformedFilesAreRefusedNamingTheField) {
  const auto err = [](const std::string& text) {
    try {
      parse_credentials(text, "users.json");
    } catch (const CredentialsError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(err("{").find("not JSON"), std::string::npos);
  EXPECT_NE(err(R"({"version":2,"users":[]})").find("version"), std::string::npos);
  const std::string good =
      R"({"name":"a","role":"therapist","salt":"00112233445566778899aabbccddeeff","iterations":10000,"hash":")" +
      std::string(64, 'a') + "\"";
  EXPECT_EQ(err(R"({"version":1,"users":[)" + good + "}]}"), "accepted");
  EXPECT_NE(
      err(R"({"version":1,"users":[)" + good + R"(,"extra":1}]})").find("unknown key 'extra'"),
      std::string::npos);
  EXPECT_NE(err(R"({"version":1,"users":[)" + good + R"(},)" + good + "}]}").find("appears twice"),
            std::string::npos);
  auto bad_role = good;
  bad_role.replace(bad_role.find("therapist"), 9, "admin");
  EXPECT_NE(err(R"({"version":1,"users":[)" + bad_role + "}]}").find("role"), std::string::npos);
  auto bad_bed = good + R"(,"beds":["../x"])";
  EXPECT_NE(err(R"({"version":1,"users":[)" + bad_bed + "}]}").find("users[0]"), std::string::npos);
}

TEST(ConsoleCredentials, LoginSessionsAndLockOut) {
  User u;
  u.name = "alice";
  u.role = Role::kTherapist;
  u.salt_hex = "00112233445566778899aabbccddeeff";
  u.iterations = 10000;
  u.hash_hex = pbkdf2_sha256_hex("right password", u.salt_hex, u.iterations);
  Authenticator auth({u});
  const auto t0 = std::chrono::steady_clock::now();
  LoginSession s;
  ASSERT_EQ(auth.login("alice", "right password", s, t0), Authenticator::Result::kOk);
  EXPECT_EQ(s.token.size(), 64u);
  ASSERT_TRUE(auth.session(s.token, t0).has_value());
  EXPECT_FALSE(auth.session(s.token, t0 + std::chrono::hours(13)).has_value());  // expired
  // Another token of the same length (its first digit changed, whatever it was).
  EXPECT_FALSE(auth.session(std::string(1, s.token[0] == '0' ? '1' : '0') + s.token.substr(1), t0)
                   .has_value());
  auth.logout(s.token);
  EXPECT_FALSE(auth.session(s.token, t0).has_value());
  for (int i = 0; i < Authenticator::kMaxFailures; ++i) {
    EXPECT_EQ(auth.login("alice", "wrong", s, t0), Authenticator::Result::kWrongCredentials);
  }
  // Locked out, even with the right password, until the window has passed.
  EXPECT_EQ(auth.login("alice", "right password", s, t0 + std::chrono::seconds(1)),
            Authenticator::Result::kLockedOut);
  EXPECT_EQ(auth.login("alice", "right password", s, t0 + std::chrono::seconds(61)),
            Authenticator::Result::kOk);
  EXPECT_EQ(auth.login("mallory", "x", s, t0), Authenticator::Result::kWrongCredentials);
}

TEST(ConsoleOutbox, DropsTheOldestDisplayMessagesNeverTheCriticalOnes) {
  Outbox box(OutboxLimits{3, 1 << 20, 4});
  ASSERT_TRUE(box.push(text("answer", true)));
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(box.push(text("d" + std::to_string(i))));
  EXPECT_EQ(box.take_dropped(), 7u);
  EXPECT_EQ(box.take_dropped(), 0u);
  EXPECT_EQ(box.dropped_total(), 7u);
  std::vector<std::string> order;
  OutMessage m;
  while (box.pop(m)) order.push_back(*m.data);
  EXPECT_EQ(order, (std::vector<std::string>{"answer", "d7", "d8", "d9"}));
}

TEST(ConsoleOutbox, ByteBudgetAndStalledClose) {
  Outbox box(OutboxLimits{100, 10, 2});
  ASSERT_TRUE(box.push(text("123456")));
  ASSERT_TRUE(box.push(text("abcdef")));  // 12 bytes > 10: the first goes
  EXPECT_EQ(box.display_bytes(), 6u);
  ASSERT_TRUE(box.push(text(std::string(11, 'x'))));  // larger than the budget: dropped itself
  EXPECT_EQ(box.dropped_total(), 2u);
  ASSERT_TRUE(box.push(text("a", true)));
  ASSERT_TRUE(box.push(text("b", true)));
  EXPECT_FALSE(box.push(text("c", true)));  // must-arrive overflow: closed as stalled
  EXPECT_TRUE(box.closed());
  EXPECT_FALSE(box.push(text("d")));
}

TEST(ConsoleProtocol, ParsesCommandsAndNamesWhatIsWrong) {
  auto m = parse_client_message(
      R"({"type":"command","id":4,"bed":"bed1","command":"set_pain_threshold","value":6.5})");
  ASSERT_EQ(m.kind, ClientMessage::Kind::kCommand);
  EXPECT_EQ(m.command.command, msg::CMD_SET_PAIN_THRESHOLD);
  EXPECT_DOUBLE_EQ(m.command.value, 6.5);
  EXPECT_EQ(m.command.id, 4);
  m = parse_client_message(
      R"({"type":"command","id":5,"bed":"bed1","command":"set_stim_mode","mode":"STIM_PAIN_RELIEF"})");
  ASSERT_EQ(m.kind, ClientMessage::Kind::kCommand);
  EXPECT_EQ(m.command.mode, msg::STIM_PAIN_RELIEF);
  m = parse_client_message(
      R"({"type":"command","id":6,"bed":"bed1","command":"set_stim_activation","activation":"STIM_ACTIVATION_MANUAL"})");
  ASSERT_EQ(m.kind, ClientMessage::Kind::kCommand);
  EXPECT_EQ(m.command.command, msg::CMD_SET_STIM_ACTIVATION);
  EXPECT_EQ(m.command.activation, msg::STIM_ACTIVATION_MANUAL);
  m = parse_client_message(
      R"({"type":"command","id":7,"bed":"bed1","command":"set_stim_activation","activation":"STIM_ACTIVATION_AUTOMATIC"})");
  EXPECT_EQ(m.command.activation, msg::STIM_ACTIVATION_AUTOMATIC);
  const auto error = [](const std::string& t) { return parse_client_message(t).error; };
  EXPECT_EQ(error("nope"), "not JSON");
  EXPECT_EQ(error("[1]"), "not a JSON object");
  EXPECT_NE(error(R"({"type":"command","id":1,"bed":"bed1","command":"launch_missiles"})")
                .find("unknown command"),
            std::string::npos);
  EXPECT_NE(error(R"({"type":"command","id":1,"bed":"bed1","command":"set_pain_threshold"})")
                .find("'value'"),
            std::string::npos);
  EXPECT_NE(
      error(R"({"type":"command","id":1,"bed":"bed1","command":"set_stim_mode","mode":"STIM_FES"})")
          .find("'mode'"),
      std::string::npos);
  EXPECT_NE(error(R"({"type":"command","id":1,"bed":"bed1","command":"set_stim_activation"})")
                .find("'activation'"),
            std::string::npos);
  EXPECT_NE(
      error(
          R"({"type":"command","id":1,"bed":"bed1","command":"set_stim_activation","activation":"manual"})")
          .find("'activation'"),
      std::string::npos);
  EXPECT_NE(error(R"({"type":"command","id":1,"bed":"*","command":"pause"})").find("bed"),
            std::string::npos);
  EXPECT_NE(error(R"({"type":"command","id":"x","bed":"bed1","command":"pause"})").find("'id'"),
            std::string::npos);
  EXPECT_NE(error(R"({"type":"shutdown"})").find("unknown type"), std::string::npos);
  EXPECT_EQ(parse_client_message(R"({"type":"watch","bed":null})").kind,
            ClientMessage::Kind::kWatch);
  EXPECT_EQ(parse_client_message(R"({"type":"estop","id":9,"bed":"bed1"})").kind,
            ClientMessage::Kind::kEstop);
}

TEST(ConsoleProtocol, TheConsoleRefusesByRoleBedPermissionAndRange) {
  const Viewer therapist{"alice", Role::kTherapist, {"bed1"}};
  const Viewer observer{"bob", Role::kObserver, {}};
  EXPECT_FALSE(refuse_command(therapist, "bed1", msg::CMD_PAUSE, 0, true, "bed1").has_value());
  EXPECT_NE(refuse_command(observer, "bed1", msg::CMD_PAUSE, 0, true, "bed1")->find("observer"),
            std::string::npos);
  EXPECT_NE(refuse_command(therapist, "bed2", msg::CMD_PAUSE, 0, true, "bed2")->find("bed bed2"),
            std::string::npos);
  EXPECT_NE(refuse_command(therapist, "bed1", msg::CMD_PAUSE, 0, false, "bed1")->find("read-only"),
            std::string::npos);
  EXPECT_NE(refuse_command(therapist, "bed1", msg::CMD_SET_PAIN_THRESHOLD, 10.5, true, "bed1")
                ->find("out of range"),
            std::string::npos);
  EXPECT_FALSE(
      refuse_command(therapist, "bed1", msg::CMD_SET_PAIN_THRESHOLD, 10, true, "bed1").has_value());
}

TEST(ConsoleProtocol, OverviewSaysWhenAServiceFallsSilent) {
  ClinicView v;
  const auto t0 = std::chrono::steady_clock::now();
  msg::SessionState s;
  s.bed_id("bed1");
  s.phase(msg::PHASE_RUNNING);
  s.aan_state(msg::AAN_FES_TRIG);
  s.repetition(3);
  s.repetitions_total(10);
  s.pain(-1);
  v.on_state(s, t0);
  msg::Heartbeat h;
  h.bed_id("bed1");
  h.service("robot_bridge");
  h.state(msg::HEALTH_OK);
  v.on_heartbeat(h, t0);
  auto o = v.overview(t0);
  ASSERT_EQ(o["beds"].size(), 1u);
  EXPECT_EQ(o["beds"][0]["phase"], "PHASE_RUNNING");
  EXPECT_EQ(o["beds"][0]["aan_state"], "AAN_FES_TRIG");
  EXPECT_TRUE(o["beds"][0]["pain"].is_null());
  EXPECT_EQ(o["beds"][0]["health"], "ok");
  o = v.overview(t0 + std::chrono::seconds(2));
  EXPECT_EQ(o["beds"][0]["health"], "silent");
  EXPECT_EQ(o["beds"][0]["services_ok"], 0);
}

TEST(ConsoleProtocol, EmgDecimationKeepsThePeakOfEachBucket) {
  EmgDecimator d(250, std::chrono::milliseconds(100));
  std::optional<nlohmann::json> out;
  // 1 kHz, 2 channels, frames of 10 samples: buckets of 4 samples, a message per 100 ms.
  for (std::uint64_t i = 0; i < 200 && !out; i += 10) {
    auto f = frame(i, 10, 2, 1000, 1.0f);
    if (i == 40) {
      auto s = f.samples_uv();
      s[2 * 2 + 1] = -50.0f;  // sample 42, channel 1
      f.samples_uv(s);
    }
    out = d.on_frame(f);
  }
  ASSERT_TRUE(out.has_value());
  EXPECT_EQ((*out)["channel_count"], 2);
  EXPECT_DOUBLE_EQ((*out)["rate_hz"].get<double>(), 250.0);
  const auto& ch1 = (*out)["samples"][1];
  EXPECT_EQ(ch1.size(), 25u);                     // 100 samples / 4
  EXPECT_FLOAT_EQ(ch1[10].get<float>(), -50.0f);  // bucket 10 holds samples 40-43
  EXPECT_FLOAT_EQ(ch1[9].get<float>(), 1.0f);
  // A gap in sample indices starts afresh rather than joining unrelated samples.
  EXPECT_FALSE(d.on_frame(frame(5000, 10, 2, 1000, 1.0f)).has_value());
}

TEST(ConsoleProtocol, ThinnerSendsAtMostOncePerPeriodAndTheLatestWhenDue) {
  Thinner t(std::chrono::milliseconds(33));
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(t.offer("k", t0));
  EXPECT_FALSE(t.offer("k", t0 + std::chrono::milliseconds(5)));
  EXPECT_TRUE(t.due(t0 + std::chrono::milliseconds(10)).empty());
  EXPECT_EQ(t.due(t0 + std::chrono::milliseconds(34)), std::vector<std::string>{"k"});
  EXPECT_TRUE(t.due(t0 + std::chrono::milliseconds(80)).empty());  // once
  EXPECT_TRUE(t.offer("other", t0 + std::chrono::milliseconds(5)));
  // A sample sent outside the thinning (a safe-state change) cancels what was pending and starts
  // the period again.
  EXPECT_TRUE(t.offer("s", t0));
  EXPECT_FALSE(t.offer("s", t0 + std::chrono::milliseconds(10)));
  t.sent("s", t0 + std::chrono::milliseconds(12));
  EXPECT_TRUE(t.due(t0 + std::chrono::milliseconds(40)).empty());
  EXPECT_FALSE(t.offer("s", t0 + std::chrono::milliseconds(40)));
  EXPECT_TRUE(t.offer("s", t0 + std::chrono::milliseconds(46)));
  // A key with a period of its own (a service's heartbeats: 500 ms) is held that long.
  const auto hb = std::chrono::milliseconds(500);
  EXPECT_TRUE(t.offer("hb", t0, hb));
  EXPECT_FALSE(t.offer("hb", t0 + std::chrono::milliseconds(100), hb));
  EXPECT_TRUE(t.due(t0 + std::chrono::milliseconds(400)).empty());
  EXPECT_EQ(t.due(t0 + std::chrono::milliseconds(501)), std::vector<std::string>{"hb"});
}

TEST(ConsoleFoxglove, MessageFrameLayoutAndRequests) {
  const std::uint8_t payload[] = {0, 1, 0, 0, 0xaa};
  const auto f = foxglove_message(0x01020304u, 0x0102030405060708ull, payload, sizeof(payload));
  ASSERT_EQ(f.size(), 1u + 4 + 8 + sizeof(payload));
  EXPECT_EQ(static_cast<unsigned char>(f[0]), 0x01);
  EXPECT_EQ(static_cast<unsigned char>(f[1]), 0x04);  // little-endian subscription id
  EXPECT_EQ(static_cast<unsigned char>(f[4]), 0x01);
  EXPECT_EQ(static_cast<unsigned char>(f[5]), 0x08);  // little-endian time
  EXPECT_EQ(static_cast<unsigned char>(f[12]), 0x01);
  EXPECT_EQ(static_cast<unsigned char>(f[17]), 0xaa);
  auto r = parse_foxglove_request(R"({"op":"subscribe","subscriptions":[{"id":7,"channelId":3}]})");
  ASSERT_EQ(r.kind, FoxgloveRequest::Kind::kSubscribe);
  EXPECT_EQ(r.subscribe[0], std::make_pair(7u, 3u));
  EXPECT_EQ(parse_foxglove_request(R"({"op":"advertise","channels":[]})").kind,
            FoxgloveRequest::Kind::kRefused);
  EXPECT_EQ(
      parse_foxglove_request(R"({"op":"subscribe","subscriptions":[{"id":-1,"channelId":3}]})")
          .kind,
      FoxgloveRequest::Kind::kInvalid);
  const auto adv = foxglove_advertise(
      {{1, "/bed1/rehab/session/state", "rehab::msg::SessionState", "struct X {};"}});
  EXPECT_EQ(adv["channels"][0]["encoding"], "cdr");
  EXPECT_EQ(adv["channels"][0]["schemaEncoding"], "omgidl");
}

TEST(ConsoleAudit, AppendsOneJsonLinePerRecordAndKeepsWhatWasThere) {
  const auto file = temp_file();
  {
    AuditLog log(file);
    AuditRecord r;
    r.wall_ns = 1;
    r.event = "request";
    r.user = "bob";
    r.role = "observer";
    r.id = 7;
    r.bed = "bed1";
    r.command = "set_pain_threshold";
    r.value = 9.0;
    ASSERT_TRUE(log.append(r)) << log.error();
    AuditRecord a;
    a.event = "answer";
    a.user = "bob";
    a.id = 7;
    a.accepted = false;
    a.by = "console";
    a.text = std::string("refused: \xff not UTF-8");  // a viewer's bytes never break the file
    ASSERT_TRUE(log.append(a)) << log.error();
    EXPECT_EQ(log.written(), 2u);
    ASSERT_TRUE(log.sync()) << log.error();  // the syncing thread's fsync covered both
    EXPECT_EQ(log.synced(), 2u);
  }
  {
    AuditLog again(file);  // appends
    AuditRecord r;
    r.event = "request";
    r.command = "estop";
    ASSERT_TRUE(again.append(r));
  }
  std::ifstream in(file);
  std::string line;
  std::vector<nlohmann::json> records;
  while (std::getline(in, line)) records.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(records.size(), 3u);
  EXPECT_EQ(records[0]["user"], "bob");
  EXPECT_EQ(records[0]["role"], "observer");
  EXPECT_DOUBLE_EQ(records[0]["value"].get<double>(), 9.0);
  EXPECT_FALSE(records[0].contains("accepted"));
  EXPECT_EQ(records[1]["accepted"], false);
  EXPECT_EQ(records[1]["by"], "console");
  EXPECT_NE(records[1]["text"].get<std::string>().find("not UTF-8"), std::string::npos);
  EXPECT_EQ(records[2]["command"], "estop");
  EXPECT_FALSE(records[2].contains("value"));
  ::unlink(file.c_str());
}

TEST(ConsoleAudit, AFailedWriteIsSaidAndNamesTheFile) {
  AuditLog log("/dev/full");  // every write: ENOSPC
  AuditRecord r;
  r.event = "request";
  r.command = "estop";
  EXPECT_FALSE(log.append(r));
  EXPECT_NE(log.error().find("/dev/full: write: No space left on device"), std::string::npos)
      << log.error();
  EXPECT_EQ(log.written(), 0u);
}

TEST(ConsoleAudit, AFileThatCannotBeOpenedIsNamed) {
  try {
    AuditLog log("/nonexistent-dir/audit.jsonl");
    FAIL() << "opened";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent-dir/audit.jsonl"), std::string::npos)
        << e.what();
  }
}
