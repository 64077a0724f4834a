// Reading and writing MATLAB .fis files and the JSON form of a system.
//
// .fis comments: a line whose first non-blank character is '%' or '#' is a comment (MATLAB's and
// fuzzylite's readers skip such lines). Comment lines directly above a rule line are that rule's
// rationale; the writer puts them back in the same place, so rationales survive a round trip.
#pragma once

#include <nlohmann/json_fwd.hpp>
#include <string>
#include <string_view>

#include "rehab/fuzzy/fis.hpp"

namespace rehab::fuzzy {

// Parses .fis text and validates the system. Throws FisError naming `source`, the line and the
// section; never anything else for any input text.
FisSystem parse_fis(std::string_view text, const std::string& source = "<fis>");
// Reads a .fis (or, by a .json extension, the JSON form) file. Throws FisError.
FisSystem load_fis_file(const std::string& path);
// The file's bytes, throwing FisError when it cannot be read.
std::string read_text_file(const std::string& path);

// The shortest decimal form of v that reads back as exactly v.
std::string format_number(double v);

// MATLAB .fis text with rationales as comments; numbers in their shortest exact form, so
// parse_fis(write_fis(s)) reproduces s exactly.
std::string write_fis(const FisSystem& system);

// JSON form: {"name", "type", "version", "and_method", "or_method", "imp_method", "agg_method",
// "defuzz_method", "inputs": [{"name", "range": [min, max], "mfs": [{"name", "type", "params"}]}],
// "outputs": [...], "rules": [{"antecedent": [...], "consequent": [...], "weight", "connective":
// "and"|"or", "rationale"}]}. Unknown or missing keys are errors naming the JSON path.
nlohmann::json to_json(const FisSystem& system);
FisSystem fis_from_json(const nlohmann::json& j, const std::string& source = "<json>");
FisSystem parse_fis_json(std::string_view text, const std::string& source = "<json>");

}  // namespace rehab::fuzzy
