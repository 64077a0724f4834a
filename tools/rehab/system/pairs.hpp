// Before therapy starts, every writer-reader pair the deployment needs must have matched, as the
// services themselves report it (EndpointReport): with DDS Security a pair whose handshake never
// completed stays unmatched while both sides run and send heartbeats.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "rehab/common/access.hpp"
#include "rehab/common/types.hpp"

namespace rehab::launch {

struct PairStatus {
  access::Pair pair;
  bool writer_sees_reader = false;  // the writer's report lists the reader's participant
  bool reader_sees_writer = false;
  std::string why;  // when unmatched: which side is missing what
  bool matched() const { return writer_sees_reader && reader_sees_writer; }
};

// `reports`: the latest EndpointReport of each service of the bed (by service name).
std::vector<PairStatus> check_pairs(const std::vector<access::Pair>& pairs,
                                    const std::map<std::string, msg::EndpointReport>& reports);
// "feature_service -> fuzzy_inference on rehab/emg/features (...)", one per unmatched pair.
std::string describe_unmatched(const std::vector<PairStatus>& status);
// The services to give a fresh participant so that every unmatched pair has one side restarted:
// few, and of those this host runs (`local`): the one in most unmatched pairs first, ties broken
// towards services whose restart disturbs least before a session (the processing services, then
// the devices, the bridges, the coordinator, and the recorder last: a fresh one starts a new file).
// Pairs with no local side are left
// (`unrecoverable`).
std::vector<std::string> choose_restarts(const std::vector<PairStatus>& status,
                                         const std::vector<std::string>& local,
                                         std::vector<access::Pair>* unrecoverable = nullptr);

}  // namespace rehab::launch
