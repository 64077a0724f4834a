#include "rehab/dsp/cli.hpp"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "rehab/dsp/features.hpp"
#include "rehab/dsp/frame_check.hpp"
#include "rehab/dsp/sos_filter.hpp"
#include "rehab/dsp/text_input.hpp"
#include "rehab/dsp/trigger.hpp"

namespace rehab::dsp {
namespace {

constexpr int kExitOk = 0;
constexpr int kExitBadInput = 1;
constexpr int kExitUsage = 2;

const char kMainHelp[] =
    "usage: rehab dsp <filter|features|trigger> [options] < data.txt\n"
    "\n"
    "EMG signal processing on offline text data: one row per sample, one column per channel.\n"
    "  filter    Butterworth band + mains notch/band-stop; prints the filtered samples\n"
    "  features  windowed time-domain features (RMS, MAV, IEMG, SSI, VAR, WL, v-order, LOG)\n"
    "  trigger   EMG onset detection with a threshold calibrated on a rest segment\n"
    "\n"
    "'rehab dsp <verb> --help' describes one verb.\n";

const char kInputHelp[] =
    "Input (stdin): numbers separated by commas, tabs or spaces (detected on the first data\n"
    "line); lines starting with '#' and blank lines are ignored; CRLF line ends are accepted.\n"
    "A line with a field that is not a number stops with an error naming it and counting them\n"
    "all (exit 1): skipping it would move every later sample one sample period earlier.\n"
    "A ragged row, a NaN/Inf value, a value beyond --max-abs or a missing column stops too.\n"
    "  --column K[,K...]   use these columns, 1-based, in this order (default: all, at most 8)\n"
    "  --lenient           skip and count lines with a field that is not a number instead\n"
    "  --max-abs X         largest magnitude accepted, default 1e9 (at most 1e30): a sample\n"
    "                      beyond it (1e308, say) would turn every later output into inf\n";

const char kFilterOptionsHelp[] =
    "Filter options (Butterworth as scipy.signal.butter(N, Wn, btype, fs=fs, output='sos')):\n"
    "  --bandpass LO HI    band-pass LO..HI Hz          (one of --bandpass/--lowpass/--highpass)\n"
    "  --lowpass F         low-pass at F Hz\n"
    "  --highpass F        high-pass at F Hz\n"
    "  --order N           Butterworth order N (SciPy's N; band filters have 2N poles), default 4\n"
    "  --notch F           mains notch at F Hz (scipy.signal.iirnotch)\n"
    "  --notch-q Q         notch quality factor, default 30\n"
    "  --bandstop LO HI    mains band-stop LO..HI Hz instead of the notch (e.g. 48 52)\n"
    "  --bandstop-order M  band-stop order (SciPy's N), default 2\n"
    "  --prime             start the filter in the steady state of the first row (as SciPy's\n"
    "                      sosfilt_zi * x[0]) so a DC offset does not ring at the start;\n"
    "                      without it the state starts at zero, exactly as sosfilt\n";

const char kFilterHelp[] =
    "usage: rehab dsp filter --fs HZ [--bandpass LO HI | --lowpass F | --highpass F] [--order N]\n"
    "                        [--notch F [--notch-q Q] | --bandstop LO HI [--bandstop-order M]]\n"
    "                        [--prime] [--column K[,K...]] < data.txt\n"
    "\n"
    "Prints the filtered samples, same shape as the (selected) input, CSV with %.17g.\n"
    "  --fs HZ             sample rate in Hz (required)\n";

const char kFeaturesHelp[] =
    "usage: rehab dsp features --fs HZ --window N --hop H --features LIST [--vorder V]\n"
    "                          [--log-floor X] [filter options] [--column K[,K...]] < data.txt\n"
    "\n"
    "Prints one CSV row per window: start,<feature>_ch<k>,... where start is the index (0-based)\n"
    "of the window's first sample and k numbers the channels 1.. in output order.\n"
    "  --fs HZ             sample rate in Hz (required)\n"
    "  --window N          window length in samples (>= 2, not longer than the data)\n"
    "  --hop H             samples between window starts (>= 1)\n"
    "  --features LIST     comma-separated from rms,mav,iemg,ssi,var,wl,vorder,log,log1p\n"
    "                      (var = sum x^2/(N-1), zero mean assumed; log = exp(mean log|x|) with\n"
    "                      |x| floored at --log-floor; log1p = exp(mean log(|x|+1)))\n"
    "  --vorder V          v-order exponent, default 2\n"
    "  --log-floor X       zero guard of log, default 1e-12\n"
    "Filter options are optional here; without them the features see the raw input.\n";

const char kTriggerHelp[] =
    "usage: rehab dsp trigger --fs HZ --rest T0 T1 --k K [--window-ms 50] [--need 2 --of 3]\n"
    "                         [--rearm-ms 500] [--scale S] [filter options] [--column K] < data\n"
    "\n"
    "Prints one line per trigger: the time in seconds at which its group starts (the start of\n"
    "the first window above threshold among the last 'of' windows).\n"
    "Threshold = mean + K * SD of the rectified filtered samples in [T0, T1) seconds (SD over\n"
    "samples, population form). A trigger fires when the mean rectified filtered EMG of 'need'\n"
    "of the last 'of' consecutive windows exceeds threshold * S; the detector re-arms once that\n"
    "condition has been false for --rearm-ms. One channel only (select it with --column).\n"
    "  --fs HZ             sample rate in Hz (required)\n"
    "  --rest T0 T1        rest segment in seconds (required)\n"
    "  --k K               SD multiplier, e.g. 2 or 3 (required)\n"
    "  --window-ms MS      window length, default 50\n"
    "  --need N --of M     windows above threshold needed among the last M, default 2 of 3\n"
    "  --rearm-ms MS       default 500\n"
    "  --scale S           threshold scale (therapist adjustment), default 1\n"
    "Without filter options the input is taken as already filtered.\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};
struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Options {
  std::optional<double> fs;
  std::vector<int> columns;
  bool lenient = false;
  double max_abs = 1e9;
  // filter
  std::optional<BandType> band;
  double band_low = 0.0;
  double band_high = 0.0;
  std::optional<int> order;
  std::optional<double> notch;
  std::optional<double> notch_q;
  std::optional<std::pair<double, double>> bandstop;
  std::optional<int> bandstop_order;
  bool prime = false;
  // features
  std::optional<long> window;
  std::optional<long> hop;
  std::optional<std::string> features;
  std::optional<double> vorder;
  std::optional<double> log_floor;
  // trigger
  std::optional<std::pair<double, double>> rest;
  std::optional<double> k;
  double window_ms = 50.0;
  int need = 2;
  int of = 3;
  double rearm_ms = 500.0;
  double scale = 1.0;
};

double parse_double(const std::string& opt, const char* text) {
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text, &end);
  if (end == text || *end != '\0' || errno == ERANGE || !std::isfinite(v)) {
    throw UsageError(opt + ": '" + text + "' is not a finite number");
  }
  return v;
}

long parse_long(const std::string& opt, const char* text) {
  errno = 0;
  char* end = nullptr;
  const long v = std::strtol(text, &end, 10);
  if (end == text || *end != '\0' || errno == ERANGE) {
    throw UsageError(opt + ": '" + text + "' is not an integer");
  }
  return v;
}

std::vector<int> parse_columns(const std::string& opt, const std::string& text) {
  std::vector<int> out;
  std::size_t pos = 0;
  while (true) {
    const std::size_t comma = text.find(',', pos);
    const std::string item = text.substr(pos, comma == std::string::npos ? comma : comma - pos);
    const long v = parse_long(opt, item.c_str());
    if (v < 1 || v > 100000) {
      throw UsageError(opt + ": column " + item + " out of range (columns are 1-based)");
    }
    out.push_back(static_cast<int>(v));
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  if (out.size() > static_cast<std::size_t>(kMaxChannels)) {
    throw UsageError(opt + ": at most " + std::to_string(kMaxChannels) + " columns");
  }
  return out;
}

enum class Verb { kFilter, kFeatures, kTrigger };

Options parse_options(Verb verb, int argc, char** argv) {
  Options o;
  auto value = [&](int& i, const std::string& opt) -> const char* {
    if (i + 1 >= argc) throw UsageError(opt + ": missing value");
    return argv[++i];
  };
  auto set_band = [&](BandType type, const std::string& opt) {
    if (o.band) throw UsageError(opt + ": only one of --bandpass, --lowpass, --highpass");
    o.band = type;
  };
  const bool features = verb == Verb::kFeatures;
  const bool trigger = verb == Verb::kTrigger;
  for (int i = 2; i < argc; ++i) {
    const std::string opt = argv[i];
    if (opt == "--fs") {
      o.fs = parse_double(opt, value(i, opt));
    } else if (opt == "--column") {
      o.columns = parse_columns(opt, value(i, opt));
    } else if (opt == "--lenient") {
      o.lenient = true;
    } else if (opt == "--max-abs") {
      o.max_abs = parse_double(opt, value(i, opt));
      if (!(o.max_abs > 0.0) || o.max_abs > 1e30)
        throw UsageError("--max-abs must be in (0, 1e30]");
    } else if (opt == "--bandpass" || opt == "--bandstop") {
      const double lo = parse_double(opt, value(i, opt));
      const double hi = parse_double(opt, value(i, opt));
      if (opt == "--bandpass") {
        set_band(BandType::kBandpass, opt);
        o.band_low = lo;
        o.band_high = hi;
      } else {
        if (o.bandstop) throw UsageError("--bandstop given twice");
        o.bandstop = std::make_pair(lo, hi);
      }
    } else if (opt == "--lowpass" || opt == "--highpass") {
      set_band(opt == "--lowpass" ? BandType::kLowpass : BandType::kHighpass, opt);
      o.band_low = parse_double(opt, value(i, opt));
    } else if (opt == "--order") {
      o.order = static_cast<int>(parse_long(opt, value(i, opt)));
    } else if (opt == "--notch") {
      o.notch = parse_double(opt, value(i, opt));
    } else if (opt == "--notch-q") {
      o.notch_q = parse_double(opt, value(i, opt));
    } else if (opt == "--bandstop-order") {
      o.bandstop_order = static_cast<int>(parse_long(opt, value(i, opt)));
    } else if (opt == "--prime") {
      o.prime = true;
    } else if (features && opt == "--window") {
      o.window = parse_long(opt, value(i, opt));
    } else if (features && opt == "--hop") {
      o.hop = parse_long(opt, value(i, opt));
    } else if (features && opt == "--features") {
      o.features = value(i, opt);
    } else if (features && opt == "--vorder") {
      o.vorder = parse_double(opt, value(i, opt));
    } else if (features && opt == "--log-floor") {
      o.log_floor = parse_double(opt, value(i, opt));
    } else if (trigger && opt == "--rest") {
      const double t0 = parse_double(opt, value(i, opt));
      const double t1 = parse_double(opt, value(i, opt));
      o.rest = std::make_pair(t0, t1);
    } else if (trigger && opt == "--k") {
      o.k = parse_double(opt, value(i, opt));
    } else if (trigger && opt == "--window-ms") {
      o.window_ms = parse_double(opt, value(i, opt));
    } else if (trigger && opt == "--need") {
      o.need = static_cast<int>(parse_long(opt, value(i, opt)));
    } else if (trigger && opt == "--of") {
      o.of = static_cast<int>(parse_long(opt, value(i, opt)));
    } else if (trigger && opt == "--rearm-ms") {
      o.rearm_ms = parse_double(opt, value(i, opt));
    } else if (trigger && opt == "--scale") {
      o.scale = parse_double(opt, value(i, opt));
    } else {
      throw UsageError("unknown option '" + opt + "' (see --help)");
    }
  }
  if (!o.fs) throw UsageError("--fs is required");
  if (!(*o.fs > 0.0)) throw UsageError("--fs must be > 0");
  if (o.order && !o.band) throw UsageError("--order needs --bandpass, --lowpass or --highpass");
  if (o.notch_q && !o.notch) throw UsageError("--notch-q needs --notch");
  if (o.bandstop_order && !o.bandstop) throw UsageError("--bandstop-order needs --bandstop");
  if (o.notch && o.bandstop) throw UsageError("use either --notch or --bandstop, not both");
  if (features) {
    if (!o.window) throw UsageError("--window is required");
    if (!o.hop) throw UsageError("--hop is required");
    if (!o.features) throw UsageError("--features is required");
    if (*o.window < 2) throw UsageError("--window must be at least 2 samples");
    if (*o.hop < 1) throw UsageError("--hop must be at least 1 sample");
  }
  if (trigger) {
    if (!o.rest) throw UsageError("--rest T0 T1 is required");
    if (!o.k) throw UsageError("--k is required");
    if (!(o.rest->first >= 0.0 && o.rest->first < o.rest->second)) {
      throw UsageError("--rest: need 0 <= T0 < T1 seconds");
    }
  }
  return o;
}

// nullopt when no filter option was given.
std::optional<FilterChainConfig> filter_config(const Options& o, int channels) {
  if (!o.band && !o.notch && !o.bandstop) return std::nullopt;
  FilterChainConfig c;
  c.fs_hz = *o.fs;
  c.channels = channels;
  c.band_enabled = o.band.has_value();
  if (o.band) {
    c.band = *o.band;
    c.band_order = o.order.value_or(4);
    c.band_low_hz = o.band_low;
    c.band_high_hz = o.band_high;
  }
  if (o.notch) {
    c.mains = MainsFilter::kNotch;
    c.notch_hz = *o.notch;
    c.notch_quality = o.notch_q.value_or(kDefaultNotchQuality);
  } else if (o.bandstop) {
    c.mains = MainsFilter::kBandstop;
    c.bandstop_low_hz = o.bandstop->first;
    c.bandstop_high_hz = o.bandstop->second;
    c.bandstop_order = o.bandstop_order.value_or(2);
  } else {
    c.mains = MainsFilter::kNone;
  }
  return c;
}

struct Table {
  std::vector<double> values;  // row-major, `channels` per row
  int channels = 0;
  std::size_t rows = 0;
};

Table read_input(std::istream& in, const Options& o) {
  TextRowParser parser(o.columns);
  Table table;
  std::string line;
  std::size_t line_no = 0;
  std::size_t ignored = 0;
  std::size_t corrupted = 0;
  std::size_t first_corrupted = 0;
  std::string first_reason;
  double row[kMaxChannels];
  while (std::getline(in, line)) {
    ++line_no;
    const LineResult r = parser.parse(line, row);
    switch (r.kind) {
      case LineKind::kData:
        for (int c = 0; c < parser.output_columns(); ++c) {
          if (!(std::fabs(row[c]) <= o.max_abs)) {
            char msg[160];
            std::snprintf(msg, sizeof msg, ": value %.6g (channel %d) beyond --max-abs %.6g",
                          row[c], c + 1, o.max_abs);
            throw InputError("stdin:" + std::to_string(line_no) + msg);
          }
        }
        table.values.insert(table.values.end(), row, row + parser.output_columns());
        ++table.rows;
        break;
      case LineKind::kBlank:
      case LineKind::kComment:
        ++ignored;
        break;
      case LineKind::kCorrupted:
        if (corrupted++ == 0) {
          first_corrupted = line_no;
          first_reason = describe(r, parser);
        }
        break;
      default:
        throw InputError("stdin:" + std::to_string(line_no) + ": " + describe(r, parser));
    }
  }
  if (corrupted > 0 && !o.lenient) {
    throw InputError("stdin:" + std::to_string(first_corrupted) + ": " + first_reason + "; " +
                     std::to_string(corrupted) +
                     " line(s) with a field that is not a number in all, refused: skipping them "
                     "would move every later sample earlier in time (--lenient skips them)");
  }
  std::fprintf(stderr, "rehab dsp: read %zu row(s) x %d channel(s); %zu corrupted line(s) skipped",
               table.rows, parser.output_columns(), corrupted);
  if (corrupted > 0) {
    std::fprintf(stderr,
                 " (first: line %zu, %s; --lenient: the samples after each skipped line are one "
                 "sample period earlier than in the file)",
                 first_corrupted, first_reason.c_str());
  }
  std::fprintf(stderr, "; %zu comment/blank line(s) ignored\n", ignored);
  if (table.rows == 0) throw InputError("stdin: no numbers in the input");
  table.channels = parser.output_columns();
  return table;
}

// Buffered %.17g CSV writer.
class CsvOut {
 public:
  CsvOut() { buf_.reserve(1 << 16); }
  ~CsvOut() { flush(); }
  void text(const char* s) { buf_ += s; }
  void number(double v) {
    char tmp[40];
    std::snprintf(tmp, sizeof tmp, "%.17g", v);
    buf_ += tmp;
  }
  void sep() { buf_ += ','; }
  void end_row() {
    buf_ += '\n';
    if (buf_.size() > (1 << 15)) flush();
  }
  void flush() {
    std::fwrite(buf_.data(), 1, buf_.size(), stdout);
    buf_.clear();
    std::fflush(stdout);
  }

 private:
  std::string buf_;
};

void apply_filter(const Options& o, Table& t) {
  const std::optional<FilterChainConfig> cfg = filter_config(o, t.channels);
  if (!cfg) return;
  FilterChain chain(*cfg);
  if (o.prime) chain.prime(t.values.data());
  const FrameStatus s = chain.process(t.values.data(), t.values.data(), t.rows);
  if (!s.ok()) throw InputError("filter: " + s.message());
}

// Builds the filter once before reading stdin so bad filter options are usage errors (exit 2).
void check_filter_options(const Options& o, int channels) {
  const std::optional<FilterChainConfig> cfg = filter_config(o, channels);
  if (!cfg) return;
  try {
    FilterChain chain(*cfg);
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
}

int run_filter(const Options& o) {
  if (!o.band && !o.notch && !o.bandstop) {
    throw UsageError("give at least one of --bandpass, --lowpass, --highpass, --notch, --bandstop");
  }
  check_filter_options(o, 1);
  Table t = read_input(std::cin, o);
  apply_filter(o, t);
  CsvOut out;
  const std::size_t nc = static_cast<std::size_t>(t.channels);
  for (std::size_t i = 0; i < t.rows; ++i) {
    for (std::size_t c = 0; c < nc; ++c) {
      if (c > 0) out.sep();
      out.number(t.values[i * nc + c]);
    }
    out.end_row();
  }
  return kExitOk;
}

int run_features(const Options& o) {
  check_filter_options(o, 1);
  FeatureExtractorConfig cfg;
  try {
    cfg.features = parse_feature_list(*o.features);
    if (o.vorder) cfg.params.v_order = *o.vorder;
    if (o.log_floor) cfg.params.log_floor = *o.log_floor;
    validate(cfg.params);
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--features/--vorder/--log-floor: ") + e.what());
  }
  cfg.window = static_cast<std::size_t>(*o.window);
  cfg.hop = static_cast<std::size_t>(*o.hop);

  Table t = read_input(std::cin, o);
  if (cfg.window > t.rows) {
    throw InputError("--window " + std::to_string(cfg.window) + " is longer than the data (" +
                     std::to_string(t.rows) + " rows)");
  }
  apply_filter(o, t);
  cfg.channels = t.channels;
  FeatureExtractor extractor(cfg);

  CsvOut out;
  out.text("start");
  for (Feature f : cfg.features) {
    for (int c = 0; c < t.channels; ++c) {
      out.sep();
      out.text((std::string(to_string(f)) + "_ch" + std::to_string(c + 1)).c_str());
    }
  }
  out.end_row();
  const std::size_t nv = cfg.features.size() * static_cast<std::size_t>(t.channels);
  const FrameStatus s = extractor.push(t.values.data(), t.rows, [&](const FeatureWindow& w) {
    out.number(static_cast<double>(w.start_sample));
    for (std::size_t i = 0; i < nv; ++i) {
      out.sep();
      out.number(w.values[i]);
    }
    out.end_row();
  });
  if (!s.ok()) throw InputError("features: " + s.message());
  return kExitOk;
}

int run_trigger(const Options& o) {
  check_filter_options(o, 1);
  const double fs = *o.fs;
  {
    // Validate detector options before reading stdin (threshold is not known yet).
    TriggerConfig probe;
    probe.fs_hz = fs;
    probe.threshold = 1.0;
    probe.window_ms = o.window_ms;
    probe.need = o.need;
    probe.of = o.of;
    probe.rearm_ms = o.rearm_ms;
    probe.threshold_scale = o.scale;
    try {
      TriggerDetector check(probe);
    } catch (const std::invalid_argument& e) {
      throw UsageError(e.what());
    }
    if (!(*o.k >= 0.0)) throw UsageError("--k must be >= 0");
  }
  Table t = read_input(std::cin, o);
  if (t.channels != 1) {
    throw InputError("trigger works on one channel, the input has " + std::to_string(t.channels) +
                     " (select one with --column K)");
  }
  apply_filter(o, t);
  const auto r0 = static_cast<std::size_t>(std::llround(o.rest->first * fs));
  const auto r1 = static_cast<std::size_t>(std::llround(o.rest->second * fs));
  if (r1 > t.rows || r0 >= r1) {
    char msg[200];
    std::snprintf(msg, sizeof msg, "--rest %g %g: outside the data (%zu rows = %g s)",
                  o.rest->first, o.rest->second, t.rows, static_cast<double>(t.rows) / fs);
    throw InputError(msg);
  }
  RestStatistics rest;
  rest.add(t.values.data() + r0, r1 - r0);
  TriggerConfig cfg;
  cfg.fs_hz = fs;
  cfg.threshold = rest.threshold(*o.k);
  cfg.window_ms = o.window_ms;
  cfg.need = o.need;
  cfg.of = o.of;
  cfg.rearm_ms = o.rearm_ms;
  cfg.threshold_scale = o.scale;
  if (!(cfg.threshold > 0.0)) {
    throw InputError("the rest segment is flat (threshold 0): nothing to compare against");
  }
  TriggerDetector detector(cfg);
  CsvOut out;
  std::size_t count = 0;
  const FrameStatus s = detector.push(t.values.data(), t.rows, [&](const TriggerEvent& e) {
    out.number(static_cast<double>(e.start_sample) / fs);
    out.end_row();
    ++count;
  });
  if (!s.ok()) throw InputError("trigger: " + s.message());
  std::fprintf(stderr,
               "rehab dsp trigger: threshold %.6g = rest mean %.6g + %g x SD %.6g (x scale %g); "
               "%zu trigger(s)\n",
               cfg.threshold, rest.mean(), *o.k, rest.sd(), o.scale, count);
  return kExitOk;
}

bool wants_help(int argc, char** argv) {
  for (int i = 2; i < argc; ++i) {
    if (std::strcmp(argv[i], "--help") == 0 || std::strcmp(argv[i], "-h") == 0) return true;
  }
  return false;
}

}  // namespace

int cli_main(int argc, char** argv) {
  if (argc < 2) {
    std::fputs(kMainHelp, stderr);
    return kExitUsage;
  }
  const std::string verb_name = argv[1];
  if (verb_name == "--help" || verb_name == "-h" || verb_name == "help") {
    std::fputs(kMainHelp, stdout);
    return kExitOk;
  }
  Verb verb;
  const char* help = nullptr;
  if (verb_name == "filter") {
    verb = Verb::kFilter;
    help = kFilterHelp;
  } else if (verb_name == "features") {
    verb = Verb::kFeatures;
    help = kFeaturesHelp;
  } else if (verb_name == "trigger") {
    verb = Verb::kTrigger;
    help = kTriggerHelp;
  } else {
    std::fprintf(stderr, "rehab dsp: unknown verb '%s' (filter, features or trigger)\n",
                 verb_name.c_str());
    return kExitUsage;
  }
  if (wants_help(argc, argv)) {
    std::printf("%s\n%s\n%s", help, kFilterOptionsHelp, kInputHelp);
    return kExitOk;
  }
  try {
    const Options o = parse_options(verb, argc, argv);
    switch (verb) {
      case Verb::kFilter:
        return run_filter(o);
      case Verb::kFeatures:
        return run_features(o);
      case Verb::kTrigger:
        return run_trigger(o);
    }
  } catch (const UsageError& e) {
    std::fprintf(stderr, "rehab dsp %s: %s\n", verb_name.c_str(), e.what());
    return kExitUsage;
  } catch (const InputError& e) {
    std::fprintf(stderr, "rehab dsp %s: %s\n", verb_name.c_str(), e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rehab dsp %s: %s\n", verb_name.c_str(), e.what());
    return kExitBadInput;
  }
  return kExitBadInput;
}

}  // namespace rehab::dsp
