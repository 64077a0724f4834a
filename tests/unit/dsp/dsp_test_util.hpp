// Helpers shared by the dsp tests: paths configured by CMake, file loading, running commands.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace dsp_test {

inline std::string data_dir() { return DSP_TEST_DATA_DIR; }      // ../shared/data/emg
inline std::string work_dir() { return DSP_TEST_WORK_DIR; }      // build folder of the tests
inline std::string script_dir() { return DSP_TEST_SCRIPT_DIR; }  // this folder
inline std::string python() { return DSP_TEST_PYTHON; }          // Debian's /usr/bin/python3

inline std::vector<double> read_f64(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path);
  in.seekg(0, std::ios::end);
  const auto bytes = static_cast<std::size_t>(in.tellg());
  in.seekg(0);
  std::vector<double> v(bytes / sizeof(double));
  in.read(reinterpret_cast<char*>(v.data()), static_cast<std::streamsize>(v.size() * 8));
  return v;
}

inline std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

// Comma/whitespace separated numeric table; '#' lines skipped.
inline std::vector<std::vector<double>> read_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::vector<std::vector<double>> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    for (char& c : line) {
      if (c == ',') c = ' ';
    }
    std::istringstream ss(line);
    std::vector<double> row;
    double v;
    while (ss >> v) row.push_back(v);
    if (!row.empty()) rows.push_back(row);
  }
  return rows;
}

// The single-column BioSPPy recording (4-line '#' header, ADC counts).
inline std::vector<double> load_biosppy() {
  std::vector<double> x;
  for (const auto& row : read_csv(data_dir() + "/biosppy_emg_1.txt")) x.push_back(row.at(0));
  return x;
}

struct CommandResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

// Runs `command` through the shell with stdin from `stdin_path` (empty: /dev/null).
inline CommandResult run(const std::string& command, const std::string& stdin_path = "") {
  static int counter = 0;
  const std::string base =
      work_dir() + "/cmd_" + std::to_string(::getpid()) + "_" + std::to_string(counter++);
  const std::string full = command + " < " + (stdin_path.empty() ? "/dev/null" : stdin_path) +
                           " > " + base + ".out 2> " + base + ".err";
  const int status = std::system(full.c_str());
  CommandResult r;
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = read_text(base + ".out");
  r.err = read_text(base + ".err");
  std::remove((base + ".out").c_str());
  std::remove((base + ".err").c_str());
  return r;
}

}  // namespace dsp_test
