// A small driver for the libFuzzer entry points when the compiler has no libFuzzer (GCC, the
// default build): every file of the corpus folders, then random mutations of them (bit flips,
// byte changes, inserts, deletions, duplicated runs, truncations, splices of two inputs), bounded
// in count and time, from a fixed seed so a run repeats. The address space is limited, so an
// allocation sized by a corrupt count fails (std::bad_alloc) instead of paging the machine.
// An input that crashes, aborts or throws out of the entry point is written to
// crash-<name>-<hash>.bin in the working folder before the process dies. libFuzzer (clang) is
// the tool for long, coverage-guided runs: tests/fuzz/README.md.
#include <fcntl.h>
#include <signal.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

const char* g_name = "fuzz";
std::vector<std::uint8_t> g_current;  // the input being run, saved by the crash handler

void save_current() {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a: a stable name for the input
  for (const auto b : g_current) h = (h ^ b) * 1099511628211ull;
  char path[256];
  std::snprintf(path, sizeof path, "crash-%s-%016llx.bin", g_name,
                static_cast<unsigned long long>(h));
  const int fd = ::open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd >= 0) {
    if (::write(fd, g_current.data(), g_current.size()) < 0) {
    }
    ::close(fd);
  }
  const char msg[] = "fuzz driver: the input that failed was saved as crash-*.bin\n";
  if (::write(2, msg, sizeof msg - 1) < 0) {
  }
}

void on_fatal(int sig) {
  save_current();
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

void usage() {
  std::fprintf(
      stderr,
      "usage: %s [--runs N] [--seconds S] [--max-len L] [--seed X] [--memory-mb M] CORPUS...\n"
      "Runs every file of the CORPUS folders (or files), then N random mutations of them (default\n"
      "2000), stopping after S seconds (default 20); inputs at most L bytes (default 4096); "
      "address\n"
      "space limited to M MiB (default 2048). Exit 0 when every input was handled.\n",
      g_name);
}

}  // namespace

int main(int argc, char** argv) {
  g_name = argv[0];
  if (const char* slash = std::strrchr(argv[0], '/')) g_name = slash + 1;
  long runs = 2000, seconds = 20, max_len = 4096, memory_mb = 2048;
  unsigned long seed = 1;
  std::vector<std::string> corpus_paths;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto number = [&](long lo, long hi) {
      if (i + 1 >= argc) {
        usage();
        std::exit(2);
      }
      char* end = nullptr;
      const long v = std::strtol(argv[++i], &end, 10);
      if (*end != '\0' || v < lo || v > hi) {
        std::fprintf(stderr, "%s: %s: '%s' is not an integer in [%ld, %ld]\n", g_name, a.c_str(),
                     argv[i], lo, hi);
        std::exit(2);
      }
      return v;
    };
    if (a == "--help" || a == "-h") {
      usage();
      return 0;
    } else if (a == "--runs") {
      runs = number(0, 100'000'000);
    } else if (a == "--seconds") {
      seconds = number(1, 86'400);
    } else if (a == "--max-len") {
      max_len = number(1, 1 << 24);
    } else if (a == "--seed") {
      seed = static_cast<unsigned long>(number(0, 1'000'000'000));
    } else if (a == "--memory-mb") {
      memory_mb = number(64, 1 << 20);
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "%s: unknown option '%s'\n", g_name, a.c_str());
      usage();
      return 2;
    } else {
      corpus_paths.push_back(a);
    }
  }
  rlimit as{};
  as.rlim_cur = as.rlim_max = static_cast<rlim_t>(memory_mb) << 20;
  ::setrlimit(RLIMIT_AS, &as);
  for (int sig : {SIGSEGV, SIGABRT, SIGBUS, SIGFPE, SIGILL}) ::signal(sig, on_fatal);

  std::vector<std::vector<std::uint8_t>> corpus;
  for (const auto& p : corpus_paths) {
    namespace fs = std::filesystem;
    std::error_code ec;
    std::vector<fs::path> files;
    if (fs::is_directory(p, ec)) {
      for (const auto& e : fs::recursive_directory_iterator(p, ec)) {
        if (e.is_regular_file()) files.push_back(e.path());
      }
    } else if (fs::is_regular_file(p, ec)) {
      files.emplace_back(p);
    } else {
      std::fprintf(stderr, "%s: corpus '%s' is neither a folder nor a file\n", g_name, p.c_str());
      return 2;
    }
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      std::ifstream in(f, std::ios::binary);
      std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                      std::istreambuf_iterator<char>());
      if (static_cast<long>(bytes.size()) > max_len)
        bytes.resize(static_cast<std::size_t>(max_len));
      corpus.push_back(std::move(bytes));
    }
  }
  if (corpus.empty()) corpus.emplace_back();
  const auto run_one = [&](const std::vector<std::uint8_t>& input) {
    g_current = input;
    LLVMFuzzerTestOneInput(g_current.data(), g_current.size());
  };
  const auto t0 = std::chrono::steady_clock::now();
  for (const auto& c : corpus) run_one(c);

  std::mt19937_64 rng(seed);
  const auto pick = [&](std::size_t n) {
    return n == 0 ? std::size_t{0} : static_cast<std::size_t>(rng() % n);
  };
  long done = 0;
  std::vector<std::uint8_t> x;
  for (; done < runs; ++done) {
    if (std::chrono::steady_clock::now() - t0 > std::chrono::seconds(seconds)) break;
    x = corpus[pick(corpus.size())];
    const int steps = 1 + static_cast<int>(pick(4));
    for (int s = 0; s < steps; ++s) {
      switch (pick(7)) {
        case 0:  // flip a bit
          if (!x.empty()) x[pick(x.size())] ^= static_cast<std::uint8_t>(1u << pick(8));
          break;
        case 1:  // an interesting byte
          if (!x.empty()) {
            static const std::uint8_t kBytes[] = {0x00, 0xff, 0x7f, 0x80, '0', '9',
                                                  '-',  '.',  'e',  '"',  '{', '['};
            x[pick(x.size())] = kBytes[pick(sizeof kBytes)];
          }
          break;
        case 2:  // insert a byte
          if (static_cast<long>(x.size()) < max_len)
            x.insert(x.begin() + static_cast<long>(pick(x.size() + 1)),
                     static_cast<std::uint8_t>(rng()));
          break;
        case 3:  // delete a run
          if (!x.empty()) {
            const std::size_t at = pick(x.size());
            const std::size_t n = 1 + pick(std::min<std::size_t>(16, x.size() - at));
            x.erase(x.begin() + static_cast<long>(at), x.begin() + static_cast<long>(at + n));
          }
          break;
        case 4:  // duplicate a run
          if (!x.empty() && static_cast<long>(x.size()) < max_len) {
            const std::size_t at = pick(x.size());
            const std::size_t n = 1 + pick(std::min<std::size_t>(64, x.size() - at));
            std::vector<std::uint8_t> run(x.begin() + static_cast<long>(at),
                                          x.begin() + static_cast<long>(at + n));
            x.insert(x.begin() + static_cast<long>(pick(x.size() + 1)), run.begin(), run.end());
          }
          break;
        case 5:  // truncate
          x.resize(pick(x.size() + 1));
          break;
        default: {  // splice with another input
          const auto& other = corpus[pick(corpus.size())];
          const std::size_t cut = pick(x.size() + 1);
          x.resize(cut);
          x.insert(x.end(), other.begin() + static_cast<long>(pick(other.size() + 1)), other.end());
          break;
        }
      }
    }
    if (static_cast<long>(x.size()) > max_len) x.resize(static_cast<std::size_t>(max_len));
    run_one(x);
  }
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%s: %zu corpus inputs and %ld mutations in %.1f s, every one handled\n", g_name,
              corpus.size(), done, took);
  return 0;
}
