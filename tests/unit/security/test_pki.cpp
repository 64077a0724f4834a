// The clinic's DDS Security material (tools/rehab/security/pki.hpp), checked by independent
// implementations: the openssl command line verifies certificates, the revocation list and the
// S/MIME signatures; Fast DDS itself authenticates participants, enforces the permissions
// (bed partition, topics) and refuses a revoked certificate. And the launcher's pair check.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include "../../../tools/rehab/security/pki.hpp"
#include "../../../tools/rehab/system/pairs.hpp"
#include "rehab/common/access.hpp"
#include "rehab/common/dds.hpp"
#include "rehab/common/security.hpp"

namespace {
namespace fs = std::filesystem;
using namespace rehab;
namespace dds = rehab::dds;

std::string temp_dir(const std::string& tag) {
  auto p = fs::temp_directory_path() / ("rehab-pki-" + tag + "-" + std::to_string(::getpid()));
  fs::remove_all(p);
  return p.string();
}

int run(const std::string& command) { return std::system((command + " > /dev/null 2>&1").c_str()); }

class Pki : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = temp_dir("store");
    pki::Store store(dir_);
    store.init(pki::StoreSettings{});
    for (const auto* id : {"aan_coordinator.bedA", "stimulator_bridge.bedA", "sensor_gateway.bedA",
                           "monitor", "therapist.bedB"}) {
      ASSERT_TRUE(store.issue(id, 30, false));
    }
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static std::string dir_;
};
std::string Pki::dir_;

TEST_F(Pki, OpensslVerifiesEveryCertificateAgainstTheCaAndItsRevocationList) {
  for (const auto* id : {"aan_coordinator.bedA", "monitor"}) {
    const auto cert = dir_ + "/identities/" + id + "/cert.pem";
    EXPECT_EQ(run("openssl verify -CAfile " + dir_ + "/ca/ca.crt -crl_check -CRLfile " + dir_ +
                  "/ca/crl.pem " + cert),
              0)
        << id;
    EXPECT_EQ(run("openssl smime -verify -text -CAfile " + dir_ + "/ca/ca.crt -in " + dir_ +
                  "/identities/" + id + "/permissions.p7s"),
              0)
        << id;
  }
  EXPECT_EQ(run("openssl smime -verify -text -CAfile " + dir_ + "/ca/ca.crt -in " + dir_ +
                "/governance.p7s"),
            0);
  EXPECT_EQ(run("openssl crl -noout -CAfile " + dir_ + "/ca/ca.crt -in " + dir_ + "/ca/crl.pem"),
            0);
  // The verification can fail: another CA's certificate is refused.
  const auto other = temp_dir("other");
  pki::Store(other).init(pki::StoreSettings{});
  ASSERT_TRUE(pki::Store(other).issue("monitor", 30, false));
  EXPECT_NE(run("openssl verify -CAfile " + dir_ + "/ca/ca.crt " + other +
                "/identities/monitor/cert.pem"),
            0);
  fs::remove_all(other);
}

TEST_F(Pki, PrivateKeysAreTheOwnersOnlyAndABundleHoldsOnlyItsIdentities) {
  struct stat st {};
  ASSERT_EQ(::stat((dir_ + "/ca/ca.key").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 077, 0u);
  ASSERT_EQ(::stat((dir_ + "/identities/monitor/key.pem").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 077, 0u);
  const auto b = temp_dir("bundle");
  pki::Store(dir_).bundle({"stimulator_bridge.bedA"}, b);
  EXPECT_TRUE(fs::exists(b + "/identities/stimulator_bridge.bedA/key.pem"));
  EXPECT_FALSE(fs::exists(b + "/identities/aan_coordinator.bedA"));
  EXPECT_FALSE(fs::exists(b + "/ca/ca.key"));
  ASSERT_EQ(::stat((b + "/identities/stimulator_bridge.bedA/key.pem").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 077, 0u);
  EXPECT_NO_THROW(security::locate(b, "stimulator_bridge.bedA"));
  EXPECT_THROW(security::locate(b, "aan_coordinator.bedA"), security::SecurityError);
  // A key others can read is refused, naming it.
  ::chmod((b + "/identities/stimulator_bridge.bedA/key.pem").c_str(), 0644);
  try {
    security::locate(b, "stimulator_bridge.bedA");
    FAIL() << "no error";
  } catch (const security::SecurityError& e) {
    EXPECT_NE(std::string(e.what()).find("readable by others (mode 0644)"), std::string::npos)
        << e.what();
  }
  fs::remove_all(b);
}

TEST_F(Pki, PermissionsAreTheAccessTableInTheBedsPartitionOnly) {
  std::ifstream in(dir_ + "/identities/stimulator_bridge.bedA/permissions.xml");
  std::stringstream s;
  s << in.rdbuf();
  const auto xml = s.str();
  EXPECT_NE(
      xml.find(
          "<subject_name>CN=stimulator_bridge.bedA, O=Hybrid Rehab Clinic, C=DE</subject_name>"),
      std::string::npos);
  EXPECT_NE(xml.find("<partition>bed:bedA</partition>"), std::string::npos);
  EXPECT_EQ(xml.find("bed:*"), std::string::npos);
  const auto publish =
      xml.substr(xml.find("<publish>"), xml.find("</publish>") - xml.find("<publish>"));
  EXPECT_NE(publish.find("<topic>rehab/stim/status</topic>"), std::string::npos);
  EXPECT_EQ(publish.find("<topic>rehab/stim/command</topic>"), std::string::npos);
  EXPECT_NE(xml.find("<default>DENY</default>"), std::string::npos);
  EXPECT_THROW(pki::permissions_xml("intruder.bedA", "CN=x", 0, 1), std::runtime_error);
}

dds::ParticipantOptions secured(const std::string& dir, const std::string& identity,
                                const std::string& bed) {
  dds::ParticipantOptions o;
  o.domain_id = 100 + static_cast<int>(::getpid() % 100);
  o.bed_id = bed;
  o.security_dir = dir;
  o.identity = identity;
  o.no_shared_memory = true;
  o.name = "test_pki";
  return o;
}

TEST_F(Pki, FastDdsAuthenticatesTheIdentitiesAndEnforcesTheirPermissions) {
  dds::Participant coordinator(secured(dir_, "aan_coordinator.bedA", "bedA"));
  dds::Participant bridge(secured(dir_, "stimulator_bridge.bedA", "bedA"));
  EXPECT_TRUE(coordinator.secure());
  std::atomic<int> received{0};
  auto reader = bridge.make_reader<msg::StimulationCommand>(
      topics::kStimCommand, {[&](const msg::StimulationCommand&, const auto&) { ++received; }});
  auto writer = coordinator.make_writer<msg::StimulationCommand>(topics::kStimCommand);
  ASSERT_TRUE(writer->wait_for_matched(1, std::chrono::seconds(10))) << "secure matching";
  msg::StimulationCommand c;
  for (int i = 0; i < 20 && received.load() == 0; ++i) {
    writer->write(c);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_GT(received.load(), 0);
  // The bridge's identity may not write commands; the coordinator's may not in another bed.
  EXPECT_THROW(bridge.make_writer<msg::StimulationCommand>(topics::kStimCommand), dds::DdsError);
  dds::Participant elsewhere(secured(dir_, "aan_coordinator.bedA", "bedB"));
  EXPECT_THROW(elsewhere.make_writer<msg::StimulationCommand>(topics::kStimCommand), dds::DdsError);
  // The monitor writes nothing.
  dds::Participant monitor(secured(dir_, "monitor", "bedA"));
  EXPECT_THROW(monitor.make_writer<msg::SessionControl>(topics::kSessionControl), dds::DdsError);
}

TEST_F(Pki, ARevokedOrExpiredIdentityIsRefused) {
  const auto dir = temp_dir("revoke");
  pki::Store store(dir);
  store.init(pki::StoreSettings{});
  ASSERT_TRUE(store.issue("observer.bedA", 30, false));
  ASSERT_TRUE(store.issue("therapist.bedA", 30, false));
  // Revoked: the certificate joins the list and its key leaves the store; Fast DDS refuses the
  // certificate (copied back here as an attacker would have kept it).
  fs::copy(dir + "/identities/therapist.bedA", dir + "/kept", fs::copy_options::recursive);
  store.revoke("therapist.bedA");
  EXPECT_FALSE(store.has_identity("therapist.bedA"));
  EXPECT_NE(run("openssl verify -CAfile " + dir + "/ca/ca.crt -crl_check -CRLfile " + dir +
                "/ca/crl.pem " + dir + "/kept/cert.pem"),
            0);
  fs::rename(dir + "/kept", dir + "/identities/therapist.bedA");
  EXPECT_THROW(dds::Participant(secured(dir, "therapist.bedA", "bedA")), dds::DdsError);
  EXPECT_NO_THROW(
      dds::Participant(secured(dir, "observer.bedA", "bedA")));  // the others stay valid
  // Expired: refused before Fast DDS, with the date and what to run.
  ASSERT_TRUE(store.issue("observer.bedB", 1, false, 5));
  try {
    security::locate(dir, "observer.bedB");
    FAIL() << "no error";
  } catch (const security::SecurityError& e) {
    EXPECT_NE(std::string(e.what()).find("certificate expired on"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

TEST_F(Pki, AStoreOfAnOlderVersionFollowsTheAccessTable) {
  const auto dir = temp_dir("refresh");
  pki::Store store(dir);
  store.init(pki::StoreSettings{});
  ASSERT_TRUE(store.issue("observer.bedA", 30, false));
  EXPECT_EQ(store.refresh({"observer.bedA"}), "");  // current already
  // As an older version wrote them: other governance rules and other permissions.
  std::ofstream(dir + "/governance.xml") << "<dds/>";
  std::ofstream(dir + "/identities/observer.bedA/permissions.xml") << "<dds/>";
  EXPECT_EQ(store.refresh({"observer.bedA"}), "governance, permissions of observer.bedA");
  EXPECT_EQ(store.refresh({"observer.bedA"}), "");
  EXPECT_EQ(run("openssl smime -verify -text -CAfile " + dir + "/ca/ca.crt -in " + dir +
                "/governance.p7s"),
            0);
  dds::Participant p(
      secured(dir, "observer.bedA", "bedA"));  // Fast DDS takes the rewritten documents
  EXPECT_TRUE(p.secure());
  fs::remove_all(dir);
}

TEST(Pairs, UnmatchedPairsAreNamedAndOneSideOfEachIsRestarted) {
  const auto report =
      [](const std::string& service, const std::string& participant,
         std::vector<std::tuple<std::string, bool, std::vector<std::string>>> endpoints) {
        msg::EndpointReport r;
        r.service(service);
        r.participant(participant);
        for (auto& [topic, writer, matched] : endpoints) {
          msg::EndpointMatch m;
          m.topic(topic);
          m.writer(writer);
          m.matched(matched);
          r.endpoints().push_back(m);
        }
        return r;
      };
  const std::vector<access::Pair> pairs{
      {"rehab/emg/frames", "sensor_gateway", "feature_service"},
      {"rehab/emg/features", "feature_service", "fuzzy_inference"},
      {"rehab/pain/estimate", "fuzzy_inference", "aan_coordinator"}};
  std::map<std::string, msg::EndpointReport> reports{
      {"sensor_gateway", report("sensor_gateway", "g", {{"rehab/emg/frames", true, {"f"}}})},
      {"feature_service",
       report("feature_service", "f",
              {{"rehab/emg/frames", false, {"g"}}, {"rehab/emg/features", true, {}}})},
      {
          "fuzzy_inference",
          report("fuzzy_inference", "z",
                 {{"rehab/emg/features", false, {"f"}}, {"rehab/pain/estimate", true, {}}}),
      }};
  const auto status = launch::check_pairs(pairs, reports);
  ASSERT_EQ(status.size(), 3u);
  EXPECT_TRUE(status[0].matched());
  EXPECT_FALSE(status[1].matched());
  EXPECT_EQ(status[1].why, "the writer has not matched the reader");
  EXPECT_FALSE(status[2].matched());
  EXPECT_EQ(status[2].why, "no endpoint report from aan_coordinator");
  const auto text = launch::describe_unmatched(status);
  EXPECT_NE(text.find("feature_service -> fuzzy_inference on rehab/emg/features"),
            std::string::npos)
      << text;
  EXPECT_EQ(text.find("sensor_gateway ->"), std::string::npos) << text;
  // fuzzy_inference is in both unmatched pairs: restarting it alone covers them.
  std::vector<access::Pair> left;
  EXPECT_EQ(launch::choose_restarts(
                status, {"feature_service", "fuzzy_inference", "aan_coordinator"}, &left),
            std::vector<std::string>{"fuzzy_inference"});
  EXPECT_TRUE(left.empty());
  // A pair between services of other hosts cannot be recovered here.
  EXPECT_TRUE(launch::choose_restarts(status, {"sensor_gateway"}, &left).empty());
  EXPECT_EQ(left.size(), 2u);
}

}  // namespace
