// The least-privilege table (access.hpp), bed ids (cli.hpp) and the bridges' writer binding.
#include <gtest/gtest.h>

#include <algorithm>

#include "rehab/common/access.hpp"
#include "rehab/common/cli.hpp"
#include "rehab/common/topics.hpp"
#include "rehab/common/writer_binding.hpp"

namespace {
using namespace rehab;

TEST(BedId, RefusesWildcardsPathsQuotesAndControlCharacters) {
  for (const char* good : {"bed1", "it123_0", "ward-3.bed2", "A"})
    EXPECT_EQ(cli::bed_id_problem(good), "") << good;
  for (const char* bad : {"*", "bed*", "bed?", "bed[1]", "../../x", "a/b", "..", "bed..1",
                          ".hidden", "-x", "bed 1", "be'd", "be\"d", "", "bed\n1"}) {
    EXPECT_NE(cli::bed_id_problem(bad), "") << bad;
  }
  EXPECT_NE(cli::bed_id_problem(std::string(65, 'b')), "");
  EXPECT_EQ(cli::bed_id_problem(std::string(64, 'b')), "");
  try {
    cli::check_bed_id("*", "--bed");
    FAIL() << "no error";
  } catch (const cli::UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("--bed: '*' contains '*'"), std::string::npos) << e.what();
  }
}

TEST(Access, OnlyTheCoordinatorWritesCommandsCalibrationAndSessionState) {
  EXPECT_EQ(access::writers_of(topics::kStimCommand.name),
            std::vector<std::string>{"aan_coordinator"});
  EXPECT_EQ(access::writers_of(topics::kRobotCommand.name),
            std::vector<std::string>{"aan_coordinator"});
  EXPECT_EQ(access::writers_of(topics::kSessionCalibration.name),
            std::vector<std::string>{"aan_coordinator"});
  // The session state also by the remote relay, which forwards it to a remote station.
  EXPECT_EQ(access::writers_of(topics::kSessionState.name),
            (std::vector<std::string>{"aan_coordinator", "remote_relay"}));
  // Therapist commands: therapist stations only; the E-stop also the coordinator (it holds the
  // latch).
  EXPECT_EQ(access::writers_of(topics::kSessionControl.name),
            std::vector<std::string>{"therapist"});
  auto estop = access::writers_of(topics::kEmergencyStop.name);
  std::sort(estop.begin(), estop.end());
  EXPECT_EQ(estop, (std::vector<std::string>{"aan_coordinator", "therapist"}));
  // Pain estimates and EMG triggers come from the processing services alone.
  EXPECT_EQ(access::writers_of(topics::kPainEstimate.name),
            std::vector<std::string>{"fuzzy_inference"});
  EXPECT_EQ(access::writers_of(topics::kEmgTriggers.name),
            std::vector<std::string>{"feature_service"});
}

TEST(Access, MonitorsAndObserversWriteNothingAndOnlyMonitorsSeeEveryBed) {
  for (const char* name : {"monitor", "observer"}) {
    const auto* r = access::find_role(name);
    ASSERT_NE(r, nullptr) << name;
    EXPECT_TRUE(r->publish.empty()) << name;
  }
  EXPECT_EQ(access::partitions(*access::find_role("observer"), "bed2"),
            std::vector<std::string>{"bed:bed2"});
  EXPECT_EQ(access::partitions(*access::find_role("aan_coordinator"), "bed2"),
            std::vector<std::string>{"bed:bed2"});
  EXPECT_EQ(access::partitions(*access::find_role("monitor"), ""),
            (std::vector<std::string>{"bed:*", "replay:*"}));
  // A replay never reaches a live bed, and never writes what could drive a device.
  const auto* replay = access::find_role("replay");
  EXPECT_EQ(access::partitions(*replay, ""), std::vector<std::string>{"replay:*"});
  for (const auto* t : {&topics::kStimCommand, &topics::kRobotCommand, &topics::kEmergencyStop,
                        &topics::kSessionControl, &topics::kSessionCalibration}) {
    EXPECT_FALSE(access::may_publish(*replay, t->name)) << t->name;
  }
}

TEST(Access, IdentityNamesCarryTheBedOfBedRoles) {
  std::string bed;
  EXPECT_EQ(access::role_of_identity("stimulator_bridge.bed1", &bed)->name, "stimulator_bridge");
  EXPECT_EQ(bed, "bed1");
  EXPECT_EQ(access::role_of_identity("monitor", &bed)->name, "monitor");
  EXPECT_EQ(bed, "");
  EXPECT_EQ(access::role_of_identity("monitor.bed1"), nullptr);  // an every-bed role has no bed
  EXPECT_EQ(access::role_of_identity("stimulator_bridge"), nullptr);  // a bed role needs one
  EXPECT_EQ(access::role_of_identity("stimulator_bridge."), nullptr);
  EXPECT_EQ(access::role_of_identity("intruder.bed1"), nullptr);
  EXPECT_EQ(access::identity_name(*access::find_role("therapist"), "bed3"), "therapist.bed3");
}

TEST(Access, RequiredPairsFollowTheTableAndSkipTheReportsThemselves) {
  const auto pairs = access::required_pairs(
      {"sensor_gateway", "feature_service", "fuzzy_inference", "aan_coordinator"});
  const auto has = [&](const std::string& topic, const std::string& w, const std::string& r) {
    return std::any_of(pairs.begin(), pairs.end(), [&](const access::Pair& p) {
      return p.topic == topic && p.writer == w && p.reader == r;
    });
  };
  EXPECT_TRUE(has("rehab/emg/frames", "sensor_gateway", "feature_service"));
  EXPECT_TRUE(has("rehab/emg/features", "feature_service", "fuzzy_inference"));
  EXPECT_TRUE(has("rehab/pain/estimate", "fuzzy_inference", "aan_coordinator"));
  EXPECT_TRUE(has("rehab/health/heartbeat", "sensor_gateway", "aan_coordinator"));
  EXPECT_FALSE(
      has("rehab/emg/frames", "sensor_gateway", "aan_coordinator"));  // it does not read frames
  for (const auto& p : pairs) {
    EXPECT_NE(p.topic, topics::kEndpointReport.name);
    EXPECT_NE(p.writer, p.reader);
  }
  // Services absent from the deployment bring no pair.
  EXPECT_FALSE(has("rehab/stim/command", "aan_coordinator", "stimulator_bridge"));
}

dds::WriterBinding::Guid guid(int participant, int entity) {
  dds::WriterBinding::Guid g;
  g.guidPrefix.value[0] = static_cast<eprosima::fastrtps::rtps::octet>(participant);
  g.entityId.value[3] = static_cast<eprosima::fastrtps::rtps::octet>(entity);
  return g;
}

TEST(WriterBinding, TheFirstWriterBindsAnotherIsRefusedUntilTheBoundOneIsGone) {
  dds::WriterBinding b;
  EXPECT_FALSE(b.bound());
  EXPECT_EQ(b.check(guid(1, 2)), dds::WriterBinding::Verdict::kBound);
  EXPECT_EQ(b.check(guid(1, 2)), dds::WriterBinding::Verdict::kAccepted);
  EXPECT_EQ(b.check(guid(7, 2)), dds::WriterBinding::Verdict::kForeign);
  EXPECT_EQ(b.check(guid(1, 3)),
            dds::WriterBinding::Verdict::kForeign);  // another writer of the same participant
  EXPECT_EQ(b.foreign_samples(), 2u);
  EXPECT_TRUE(b.first_offence(guid(7, 2)));
  EXPECT_FALSE(b.first_offence(guid(7, 2)));
  // A reset or a calibration from the bound writer's participant, never from another's.
  EXPECT_TRUE(b.from_bound_participant(guid(1, 9)));
  EXPECT_FALSE(b.from_bound_participant(guid(7, 9)));
  // A foreign writer that leaves changes nothing; the bound one's loss frees the binding.
  EXPECT_FALSE(b.release(guid(7, 2)));
  EXPECT_TRUE(b.bound());
  EXPECT_TRUE(b.release(guid(1, 2)));
  EXPECT_FALSE(b.bound());
  EXPECT_FALSE(b.from_bound_participant(guid(1, 9)));
  EXPECT_EQ(b.check(guid(4, 2)), dds::WriterBinding::Verdict::kBound);  // a restarted coordinator
}

TEST(EstopGate, AnyoneEngagesOnlyTheBoundCoordinatorResetsAndNeverAnOlderStop) {
  using V = dds::EstopGate::Verdict;
  dds::WriterBinding b;
  dds::EstopGate gate;
  // Nothing is bound yet: a stop is applied, a reset is nobody's to give.
  EXPECT_EQ(gate.check(true, 100, guid(9, 1), b), V::kEngage);
  EXPECT_EQ(gate.check(false, 200, guid(1, 5), b), V::kForeign);
  ASSERT_EQ(b.check(guid(1, 2)), dds::WriterBinding::Verdict::kBound);
  EXPECT_EQ(gate.check(false, 200, guid(7, 5), b), V::kForeign);  // a station, not the coordinator
  EXPECT_EQ(gate.check(false, 100, guid(1, 5), b), V::kStale);    // stamped at the stop itself
  EXPECT_EQ(gate.check(false, 200, guid(1, 5), b), V::kReset);
  // A newer stop by anyone; the coordinator's earlier reset delivered late does not release it.
  EXPECT_EQ(gate.check(true, 300, guid(8, 1), b), V::kEngage);
  EXPECT_EQ(gate.check(false, 250, guid(1, 5), b), V::kStale);
  // A stop stamped in the past never moves the latest stop back.
  EXPECT_EQ(gate.check(true, 50, guid(8, 1), b), V::kEngage);
  EXPECT_EQ(gate.check(false, 299, guid(1, 5), b), V::kStale);
  EXPECT_EQ(gate.check(false, 301, guid(1, 5), b), V::kReset);
}

}  // namespace
