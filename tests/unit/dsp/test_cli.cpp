// `rehab dsp` end to end through the rehab binary: the recording's triggers, exact agreement with
// the library, input tolerance (comments, CRLF, separators, corrupted lines) and clear errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "dsp_test_util.hpp"
#include "rehab/dsp/sos_filter.hpp"

namespace {

using dsp_test::run;

#ifdef DSP_TEST_REHAB
std::string rehab() { return DSP_TEST_REHAB; }
#define REQUIRE_REHAB()
#else
std::string rehab() { return ""; }
#define REQUIRE_REHAB() GTEST_SKIP() << "the rehab tool is not part of this build"
#endif

std::string temp_file(const std::string& name, const std::string& text) {
  const std::string path = dsp_test::work_dir() + "/cli_" + name;
  dsp_test::write_text(path, text);
  return path;
}

std::vector<std::vector<double>> parse_rows(const std::string& text) {
  std::vector<std::vector<double>> rows;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    std::vector<double> row;
    std::size_t pos = 0;
    while (pos <= line.size()) {
      const std::size_t comma = line.find(',', pos);
      const std::string field = line.substr(pos, comma == std::string::npos ? comma : comma - pos);
      row.push_back(std::strtod(field.c_str(), nullptr));
      if (comma == std::string::npos) break;
      pos = comma + 1;
    }
    rows.push_back(row);
  }
  return rows;
}

TEST(DspCliTrigger, RecordingBurstsFoundAndRestQuiet) {
  REQUIRE_REHAB();
  const auto r =
      run(rehab() + " dsp trigger --fs 1000 --bandpass 20 450 --prime --rest 12.4 15.4 --k 3",
          dsp_test::data_dir() + "/biosppy_emg_1.txt");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::vector<double> times;
  for (const auto& row : parse_rows(r.out)) times.push_back(row.at(0));
  for (double onset : {1.5, 15.5, 25.6}) {
    bool found = false;
    for (double t : times) found |= std::fabs(t - onset) <= 0.1;
    EXPECT_TRUE(found) << "no trigger within 100 ms of " << onset << " s; output:\n" << r.out;
  }
  for (double t : times) {
    EXPECT_FALSE(t >= 12.4 && t < 15.4) << "trigger at " << t << " s inside the rest";
  }
  EXPECT_NE(r.err.find("0 corrupted line(s) skipped; 4 comment/blank line(s) ignored"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("threshold"), std::string::npos) << r.err;
}

TEST(DspCliFilter, OutputIsTheLibraryOutputToTheLastBit) {
  REQUIRE_REHAB();
  std::string text = "# two channels\n";
  std::vector<double> x;
  for (int i = 0; i < 300; ++i) {
    const double a = std::sin(0.3 * i) * 100.0 + 7.0, b = std::cos(0.11 * i) * 3.0;
    x.push_back(a);
    x.push_back(b);
    char line[100];
    std::snprintf(line, sizeof line, "%.17g\t%.17g\r\n", a, b);
    text += line;
  }
  const auto r = run(rehab() + " dsp filter --fs 1000 --bandpass 20 450 --order 3 --notch 50",
                     temp_file("filter.txt", text));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  rehab::dsp::FilterChainConfig c;
  c.fs_hz = 1000.0;
  c.channels = 2;
  c.band_order = 3;
  c.notch_hz = 50.0;
  rehab::dsp::FilterChain chain(c);
  chain.process(x.data(), x.data(), 300);
  const auto rows = parse_rows(r.out);
  ASSERT_EQ(rows.size(), 300u);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    ASSERT_EQ(rows[i].size(), 2u);
    EXPECT_EQ(rows[i][0], x[2 * i]);  // %.17g round-trips exactly
    EXPECT_EQ(rows[i][1], x[2 * i + 1]);
  }
}

TEST(DspCliFilter, SeparatorsCommentsAndCrlfGiveTheSameResult) {
  REQUIRE_REHAB();
  const std::string cmd = rehab() + " dsp filter --fs 200 --lowpass 30 --column 2,1";
  const auto comma = run(cmd, temp_file("comma.txt", "1,2\n3,4\n# note\n5,6\n\n7,8\n"));
  const auto tab = run(cmd, temp_file("tab.txt", "1\t2\r\n3\t4\r\n5\t6\r\n7\t8\r\n"));
  const auto space = run(cmd, temp_file("space.txt", "  1   2\n3 4\n  # x\n5  6\n7 8  \n"));
  ASSERT_EQ(comma.exit_code, 0) << comma.err;
  EXPECT_EQ(comma.out, tab.out);
  EXPECT_EQ(comma.out, space.out);
  EXPECT_EQ(parse_rows(comma.out).size(), 4u);
  // --column 2,1 swaps the columns: the first output column is the filtered 2,4,6,8.
  const auto swapped = run(rehab() + " dsp filter --fs 200 --lowpass 30",
                           temp_file("swap.txt", "2,1\n4,3\n6,5\n8,7\n"));
  EXPECT_EQ(comma.out, swapped.out);
}

TEST(DspCliFeatures, MatlabRmsThroughTheCli) {
  REQUIRE_REHAB();
  const auto r = run(rehab() + " dsp features --fs 200 --window 200 --hop 25 --features rms,wl",
                     dsp_test::data_dir() + "/libemg_emg_data_myo.csv");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream in(r.out);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("start,rms_ch1,rms_ch2,", 0), 0u) << header;
  EXPECT_NE(header.find(",wl_ch8"), std::string::npos);
  auto rows = parse_rows(r.out);
  rows.erase(rows.begin());
  const auto ref = dsp_test::read_csv(dsp_test::data_dir() + "/reference/libemg_matlab_RMS.csv");
  ASSERT_EQ(rows.size(), ref.size());
  for (std::size_t w = 0; w < rows.size(); ++w) {
    EXPECT_EQ(rows[w][0], 25.0 * w);
    for (std::size_t c = 0; c < 8; ++c) {
      EXPECT_NEAR(rows[w][1 + c] / ref[w][c], 1.0, 1e-4) << "window " << w << " channel " << c;
    }
  }
}

TEST(DspCliInput, CorruptedLinesAreRefusedUnlessLenient) {
  REQUIRE_REHAB();
  const auto input = temp_file("corrupt.txt", "1\n2\nabc\n3\n4x\n4\n");
  const auto strict =
      run(rehab() + " dsp features --fs 100 --window 2 --hop 1 --features iemg", input);
  EXPECT_EQ(strict.exit_code, 1) << strict.err;
  EXPECT_NE(strict.err.find("stdin:3: field 1 is not a number; 2 line(s) with a field that is not "
                            "a number in all, refused"),
            std::string::npos)
      << strict.err;
  EXPECT_TRUE(strict.out.empty()) << strict.out;
  const auto r =
      run(rehab() + " dsp features --fs 100 --window 2 --hop 1 --features iemg --lenient", input);
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("2 corrupted line(s) skipped (first: line 3, field 1 is not a number;"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(r.out, "start,iemg_ch1\n0,3\n1,5\n2,7\n");
}

struct BadCase {
  std::string name;
  std::string args;
  std::string input;
  int exit_code;
  std::string message;
};

TEST(DspCliErrors, BadInputAndOptionsGetClearMessages) {
  REQUIRE_REHAB();
  const BadCase cases[] = {
      {"ragged", "filter --fs 100 --lowpass 10", "1,2\n3,4\n5\n", 1,
       "stdin:3: ragged row: 1 field(s), expected 2"},
      {"nan", "filter --fs 100 --lowpass 10", "1\n2\nnan\n", 1,
       "stdin:3: field 1 is NaN or infinite"},
      {"inf", "features --fs 100 --window 2 --hop 1 --features rms", "1 2\n-inf 3\n", 1,
       "stdin:2: field 1 is NaN or infinite"},
      {"no_numbers", "filter --fs 100 --lowpass 10 --lenient", "# only\nfoo\n", 1,
       "no numbers in the input"},
      {"only_corrupted", "filter --fs 100 --lowpass 10", "# only\nfoo\n", 1,
       "stdin:2: field 1 is not a number; 1 line(s)"},
      {"huge", "features --fs 100 --window 2 --hop 1 --features ssi", "1\n1e308\n2\n3\n", 1,
       "stdin:2: value 1e+308 (channel 1) beyond --max-abs 1e+09"},
      {"huge_own_bound", "filter --fs 100 --lowpass 10 --max-abs 100", "1,2\n3,-100.5\n", 1,
       "stdin:2: value -100.5 (channel 2) beyond --max-abs 100"},
      {"max_abs_zero", "filter --fs 100 --lowpass 10 --max-abs 0", "1\n", 2,
       "--max-abs must be in (0, 1e30]"},
      {"empty", "filter --fs 100 --lowpass 10", "", 1, "no numbers in the input"},
      {"window_too_long", "features --fs 100 --window 10 --hop 1 --features rms", "1\n2\n3\n", 1,
       "--window 10 is longer than the data (3 rows)"},
      {"missing_column", "filter --fs 100 --lowpass 10 --column 3", "1,2\n", 1,
       "column 3 selected but the input has only 2 field(s)"},
      {"too_many_columns", "filter --fs 100 --lowpass 10", "1,2,3,4,5,6,7,8,9\n", 1,
       "9 fields, more than the 8 channels"},
      {"trigger_two_channels", "trigger --fs 100 --rest 0 0.01 --k 3", "1,2\n3,4\n", 1,
       "trigger works on one channel"},
      {"rest_outside", "trigger --fs 100 --rest 0 5 --k 3", "1\n2\n", 1, "--rest 0 5: outside"},
      {"unknown_option", "filter --fs 100 --lowpass 10 --bogus", "1\n", 2,
       "unknown option '--bogus'"},
      {"option_of_other_verb", "filter --fs 100 --lowpass 10 --window 3", "1\n", 2,
       "unknown option '--window'"},
      {"unknown_verb", "smooth --fs 100", "1\n", 2, "unknown verb 'smooth'"},
      {"missing_fs", "filter --lowpass 10", "1\n", 2, "--fs is required"},
      {"bad_number", "filter --fs 1k --lowpass 10", "1\n", 2, "--fs: '1k' is not a finite number"},
      {"missing_value", "filter --fs 100 --bandpass 10", "1\n", 2, "--bandpass: missing value"},
      {"edge_above_nyquist", "filter --fs 100 --bandpass 10 60", "1\n", 2, "fs/2 = 50"},
      {"two_bands", "filter --fs 100 --lowpass 10 --highpass 1", "1\n", 2, "only one of"},
      {"notch_and_bandstop", "filter --fs 100 --notch 50 --bandstop 48 52", "1\n", 2,
       "either --notch or --bandstop"},
      {"no_filter", "filter --fs 100", "1\n", 2, "give at least one of"},
      {"column_zero", "filter --fs 100 --lowpass 10 --column 0", "1\n", 2, "columns are 1-based"},
      {"unknown_feature", "features --fs 100 --window 2 --hop 1 --features rms,zc", "1\n", 2,
       "unknown feature 'zc'"},
      {"need_gt_of", "trigger --fs 100 --rest 0 1 --k 3 --need 4 --of 3", "1\n", 2,
       "'need' must be 1..of"},
      {"missing_rest", "trigger --fs 100 --k 3", "1\n", 2, "--rest T0 T1 is required"},
  };
  for (const BadCase& c : cases) {
    SCOPED_TRACE(c.name);
    const auto r = run(rehab() + " dsp " + c.args, temp_file(c.name + ".txt", c.input));
    EXPECT_EQ(r.exit_code, c.exit_code) << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << "stderr: " << r.err;
    EXPECT_TRUE(r.out.empty()) << "nothing may be printed on failure: " << r.out;
  }
}

TEST(DspCliHelp, EveryVerbAnswersHelp) {
  REQUIRE_REHAB();
  for (const std::string verb : {"filter", "features", "trigger"}) {
    SCOPED_TRACE(verb);
    const auto r = run(rehab() + " dsp " + verb + " --help");
    EXPECT_EQ(r.exit_code, 0);
    EXPECT_NE(r.out.find("usage: rehab dsp " + verb), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("--column"), std::string::npos);
  }
  const auto top = run(rehab() + " dsp --help");
  EXPECT_EQ(top.exit_code, 0);
  EXPECT_NE(top.out.find("filter"), std::string::npos);
  const auto none = run(rehab() + " dsp");
  EXPECT_EQ(none.exit_code, 2);
  EXPECT_NE(none.err.find("usage"), std::string::npos);
}

}  // namespace
