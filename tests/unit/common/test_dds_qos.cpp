// The QoS a writer and a reader get from a topic's contract (common/src/dds.cpp): the contract's
// depth for readers; for writers of volatile streams, a history deep enough that a sample the
// recorder missed can still be repaired.
#include <gtest/gtest.h>

#include "rehab/common/dds.hpp"
#include "rehab/common/topics.hpp"

namespace {
namespace dds = rehab::dds;
namespace topics = rehab::topics;

TEST(DdsQos, StatusWriterKeepsARepairHistoryAndItsReaderTheLatest) {
  const auto w = dds::writer_qos(topics::kStimStatus.qos);
  EXPECT_EQ(topics::kStimStatus.qos.history_depth, 1);
  EXPECT_EQ(w.history().depth, dds::kWriterRepairDepth);
  EXPECT_EQ(w.resource_limits().max_samples_per_instance, dds::kWriterRepairDepth);
  EXPECT_GE(w.resource_limits().max_samples, w.resource_limits().max_samples_per_instance);
  EXPECT_EQ(dds::reader_qos(topics::kStimStatus.qos).history().depth, 1);
  EXPECT_EQ(dds::writer_qos(topics::kJointState.qos).history().depth, dds::kWriterRepairDepth);
  // Commands too; their lifespan (kept on the writer) still drops a stale one before any repair.
  const auto cmd = dds::writer_qos(topics::kStimCommand.qos);
  EXPECT_EQ(cmd.history().depth, dds::kWriterRepairDepth);
  EXPECT_EQ(cmd.lifespan().duration, eprosima::fastrtps::Duration_t(0, 100'000'000));
  EXPECT_EQ(dds::reader_qos(topics::kStimCommand.qos).history().depth, 1);
}

TEST(DdsQos, DeeperContractsKeepTheirDepth) {
  topics::QosContract deep = topics::kEmgFrames.qos;
  deep.history_depth = dds::kWriterRepairDepth * 2;
  EXPECT_EQ(dds::writer_qos(deep).history().depth, dds::kWriterRepairDepth * 2);
}

TEST(DdsQos, LatchedWritersKeepTheContractDepth) {
  // A late joiner of a transient-local stream gets exactly its depth of history.
  for (const auto* t : {&topics::kSessionState, &topics::kEmergencyStop, &topics::kSessionEvents,
                        &topics::kSessionCalibration}) {
    const auto w = dds::writer_qos(t->qos);
    EXPECT_EQ(w.history().depth, t->qos.history_depth) << t->name;
    EXPECT_EQ(w.resource_limits().max_samples_per_instance, t->qos.history_depth) << t->name;
  }
}

TEST(DdsQos, EveryWriterIsReliableWithAFastHeartbeat) {
  for (const auto* t : topics::all_topics()) {
    const auto w = dds::writer_qos(t->qos);
    EXPECT_EQ(w.reliability().kind, eprosima::fastdds::dds::RELIABLE_RELIABILITY_QOS) << t->name;
    EXPECT_EQ(w.reliable_writer_qos().times.heartbeatPeriod.seconds, 0) << t->name;
    EXPECT_LE(w.history().depth, w.resource_limits().max_samples_per_instance) << t->name;
    // As many keys as a reader of one bed holds; Fast DDS refuses max_samples below the product.
    EXPECT_GE(w.resource_limits().max_instances, dds::kMaxKeysPerBed) << t->name;
    EXPECT_GE(w.resource_limits().max_samples,
              w.resource_limits().max_instances * w.resource_limits().max_samples_per_instance)
        << t->name;
  }
}

}  // namespace
