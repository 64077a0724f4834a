// Makes a recording whole after a crash: every complete record is kept; summary and footer are
// rebuilt.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "rehab/mcap/types.hpp"

namespace rehab::mcap {

struct RecoverOptions {
  Compression compression = Compression::kZstd;
  uint64_t chunk_size_bytes = 1024 * 1024;
};

struct RecoverResult {
  bool input_was_complete = false;  // it had a valid summary and footer
  uint64_t input_size = 0;
  uint64_t bytes_dropped = 0;  // tail after the last complete record
  uint64_t messages = 0;
  uint64_t schemas = 0;
  uint64_t channels = 0;
  uint64_t metadata = 0;
  uint64_t attachments = 0;
  uint64_t damaged_chunks = 0;
  std::vector<std::string> problems;  // from scanning the input
};

// Reads in (which may be truncated) and writes a complete file to out. Throws std::runtime_error
// naming the file when in cannot be read as MCAP, out cannot be written, or in and out are the
// same file.
RecoverResult recover(const std::string& in, const std::string& out,
                      const RecoverOptions& options = {});

}  // namespace rehab::mcap
