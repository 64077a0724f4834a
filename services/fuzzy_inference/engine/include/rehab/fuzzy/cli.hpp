// `rehab fis ...`: argv[0] == "fis", argv[1] is the verb (eval | check | surface | bench |
// convert). Returns the process exit code: 0 success, 1 failure (bad file, bad data), 2 usage.
#pragma once

namespace rehab::fuzzy {
int cli_main(int argc, char** argv);
}  // namespace rehab::fuzzy
