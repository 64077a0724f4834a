// The OMG IDL text of the project's topic types, as embedded at build time.
#pragma once

#include <string>

namespace rehab::idl {

// Self-contained IDL text (common definitions followed by the file that defines the type) for the
// file that defines `idl_file_stem` (e.g. "emg"), or "" when unknown.
std::string schema_text(const std::string& idl_file_stem);

}  // namespace rehab::idl
