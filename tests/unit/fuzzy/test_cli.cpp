// Runs the `rehab` executable: `rehab fis eval` against MATLAB's tipper results, help, usage
// errors, bad data, surface plots, conversion.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>

#include "rehab/fuzzy/fis_io.hpp"

namespace rehab::fuzzy {
namespace {

#ifdef REHAB_EXE
const std::string kRehab = REHAB_EXE;
#else
const std::string kRehab;
#endif
const std::string kData = REHAB_SHARED_DATA;

struct Result {
  int code = -1;
  std::string out;
  std::string err;
};

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "fuzzy_cli_" + std::to_string(getpid()) + "_" + name;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Runs `rehab ARGS < stdin_file` and captures stdout and stderr.
Result run(const std::string& args, const std::string& stdin_text = "") {
  const std::string in = temp_path("stdin"), err = temp_path("stderr");
  std::ofstream(in) << stdin_text;
  const std::string cmd = "'" + kRehab + "' " + args + " < '" + in + "' 2> '" + err + "'";
  Result r;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  std::size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.err = slurp(err);
  std::remove(in.c_str());
  std::remove(err.c_str());
  return r;
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (kRehab.empty()) GTEST_SKIP() << "the rehab executable is not part of this build";
  }
};

TEST_F(Cli, EvalReproducesMatlabTipperResults) {
  std::ifstream ref(kData + "/fis/tipper_reference.csv");
  ASSERT_TRUE(ref);
  std::string line, input;
  std::vector<double> expected;
  while (std::getline(ref, line)) {
    if (line.empty() || line[0] == '#' || line[0] == 's') continue;  // comments, header
    const auto last = line.rfind(',');
    input += line.substr(0, last) + "\n";
    expected.push_back(std::stod(line.substr(last + 1)));
  }
  ASSERT_EQ(expected.size(), 4u);
  const Result r = run("fis eval '" + kData + "/fis/tipper.fis'", "service,food\n" + input);
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream out(r.out);
  for (double e : expected) {
    ASSERT_TRUE(std::getline(out, line));
    EXPECT_NEAR(std::stod(line), e, 1e-4);
    EXPECT_GE(line.size(), 16u) << "printed with %.17g";
  }
  EXPECT_FALSE(std::getline(out, line));
}

TEST_F(Cli, EvalResolutionOptionChangesTheSampling) {
  const std::string tipper = "'" + kData + "/fis/tipper.fis'";
  const Result a = run("fis eval " + tipper, "2,1\n");
  const Result b = run("fis eval " + tipper + " --resolution 5001", "2,1\n");
  ASSERT_EQ(a.code, 0);
  ASSERT_EQ(b.code, 0);
  EXPECT_NE(a.out, b.out);
  EXPECT_NEAR(std::stod(a.out), std::stod(b.out), 0.05);
  EXPECT_EQ(run("fis eval " + tipper + " --resolution 1", "2,1\n").code, 2);
}

TEST_F(Cli, EvalRejectsBadRowsNamingLineAndColumn) {
  const std::string tipper = "'" + kData + "/fis/tipper.fis'";
  Result r = run("fis eval " + tipper, "1,2\n3,nan\n");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("stdin:2: column 2 (food)"), std::string::npos) << r.err;
  r = run("fis eval " + tipper, "1,2,3\n");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("stdin:1: expected 2 values (service, food), got 3"), std::string::npos)
      << r.err;
  r = run("fis eval " + tipper, "1,abc\n");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("'abc' is not a number"), std::string::npos) << r.err;
  r = run("fis eval " + tipper, "12,5\n");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.err.find("service=12 is outside [0, 10], clipped to 10"), std::string::npos) << r.err;
}

TEST_F(Cli, HelpAndUsageErrors) {
  for (const char* verb : {"eval", "check", "surface", "bench", "convert"}) {
    const Result h = run(std::string("fis ") + verb + " --help");
    EXPECT_EQ(h.code, 0) << verb;
    EXPECT_NE(h.out.find("usage: rehab fis"), std::string::npos) << verb;
    const Result u = run(std::string("fis ") + verb + " x.fis --frobnicate");
    EXPECT_EQ(u.code, 2) << verb;
    EXPECT_NE(u.err.find("unknown option '--frobnicate'"), std::string::npos) << u.err;
  }
  EXPECT_EQ(run("fis --help").code, 0);
  EXPECT_EQ(run("fis").code, 2);
  const Result v = run("fis juggle");
  EXPECT_EQ(v.code, 2);
  EXPECT_NE(v.err.find("unknown verb 'juggle'"), std::string::npos);
}

TEST_F(Cli, CheckSummarisesOrNamesTheError) {
  Result r = run("fis check '" + kData + "/fis/tipper.fis'");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("input 2 'food' range [0, 10], 2 MFs"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("1: if service is poor or food is rancid then tip is cheap"),
            std::string::npos)
      << r.out;
  const std::string bad = temp_path("bad.fis");
  std::string text = slurp(kData + "/fis/tipper.fis");
  text.replace(text.find("3 2, 3 (1) : 2"), 14, "3 7, 3 (1) : 2");
  std::ofstream(bad) << text;
  r = run("fis check '" + bad + "'");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("bad.fis:40: [Rules] rule 3: input 2 ('food') MF index 7 is out of range"),
            std::string::npos)
      << r.err;
  std::remove(bad.c_str());
}

TEST_F(Cli, SurfaceWritesPngAndSvg) {
  const std::string png = temp_path("tip.png"), svg = temp_path("pain.svg");
  const std::string csv = temp_path("pain.csv");
  Result r = run("fis surface '" + kData + "/fis/tipper.fis' --x service --y food --out '" + png +
                 "' --points 21");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string png_bytes = slurp(png);
  ASSERT_GT(png_bytes.size(), 1000u);
  EXPECT_EQ(png_bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  r = run("fis surface '" REHAB_DEPLOY_FIS
          "/pain_block2_pain.fis' --x torque --y contraction "
          "--fix rom=40 --out '" +
          svg + "' --data '" + csv + "' --points 11");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string svg_text = slurp(svg);
  EXPECT_NE(svg_text.find("<svg"), std::string::npos);
  EXPECT_NE(svg_text.find("torque"), std::string::npos);
  // The grid corners: (0 N·m, contraction 0) gives low pain, (65, 10) high pain.
  std::istringstream grid(slurp(csv));
  std::string line;
  std::getline(grid, line);
  EXPECT_EQ(line, "x,y,z");
  std::vector<std::string> rows;
  while (std::getline(grid, line)) rows.push_back(line);
  ASSERT_EQ(rows.size(), 121u);
  EXPECT_LT(std::stod(rows.front().substr(rows.front().rfind(',') + 1)), 2.5);
  EXPECT_GT(std::stod(rows.back().substr(rows.back().rfind(',') + 1)), 7.5);
  EXPECT_EQ(run("fis surface '" + kData + "/fis/tipper.fis' --x service --y nope --out x.png").code,
            2);
  EXPECT_EQ(run("fis surface '" + kData + "/fis/tipper.fis' --x 1 --y 2 --out x.gif").code, 2);
  std::remove(png.c_str());
  std::remove(svg.c_str());
  std::remove(csv.c_str());
}

TEST_F(Cli, ConvertRoundTripsThroughJson) {
  const std::string json = temp_path("b2.json"), fis = temp_path("b2.fis");
  const std::string src = REHAB_DEPLOY_FIS "/pain_block2_pain.fis";
  ASSERT_EQ(run("fis convert '" + src + "' '" + json + "'").code, 0);
  ASSERT_EQ(run("fis convert '" + json + "' '" + fis + "'").code, 0);
  EXPECT_TRUE(load_fis_file(fis) == load_fis_file(src));
  EXPECT_TRUE(load_fis_file(json) == load_fis_file(src));
  const Result e = run("fis eval '" + json + "'", "9,60,40\n");
  EXPECT_EQ(e.code, 0);
  EXPECT_GT(std::stod(e.out), 7.5);
  std::remove(json.c_str());
  std::remove(fis.c_str());
}

TEST_F(Cli, BenchPrintsRates) {
  const Result r = run("fis bench '" + kData + "/fis/tipper.fis' --n 2000");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("evaluations/s"), std::string::npos);
  EXPECT_NE(r.out.find("ratio engine/direct"), std::string::npos);
}

}  // namespace
}  // namespace rehab::fuzzy
