// A serial port for the device backends (termios, raw, non-blocking, opened for this process
// alone), and a pseudo-terminal for the fake devices the tests put on its other end.
//
// A Linux pseudo-terminal keeps the baud rate and RTS/CTS it is given but silently clears the
// parity bit: what a test on a pty can check is the bytes, not the line settings.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>

namespace rehab::serial {

struct Settings {
  int baud = 115200;
  char parity = 'N';  // 'N', 'E' or 'O'
  int stop_bits = 1;  // 1 or 2
  bool rtscts = false;
};
// "460800 8E1", "3000000 8N2 RTS/CTS"
std::string describe(const Settings& s);

// The other end went away (EOF, EIO, a hang-up), or the port is unusable.
class LinkError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Port {
 public:
  // Opens and configures `path` raw; throws LinkError naming the path and the system's reason
  // (missing, busy with another process, not a terminal, a baud rate the system lacks).
  Port(const std::string& path, const Settings& settings);
  ~Port();
  Port(const Port&) = delete;
  Port& operator=(const Port&) = delete;

  int fd() const { return fd_; }
  const std::string& path() const { return path_; }
  // Waits up to `timeout` for bytes (or for `wake_fd` to become readable, if >= 0); true when the
  // port has bytes or the other end hung up (read_some then says which).
  bool wait_readable(std::chrono::milliseconds timeout, int wake_fd = -1);
  // Reads what is there without blocking (0: nothing); throws LinkError when the link is gone.
  std::size_t read_some(std::uint8_t* buffer, std::size_t capacity);
  // Writes every byte within `budget`; throws LinkError on an error or when the budget runs out
  // (a stalled line: flow control held, nobody reading).
  void write_all(const std::uint8_t* bytes, std::size_t n, std::chrono::milliseconds budget);

 private:
  int fd_ = -1;
  std::string path_;
};

// The master end of a new pseudo-terminal, raw; its slave is named by slave_path(), and by a
// symbolic link at `link` if one is given (replacing a stale one; removed again on destruction).
class Pty {
 public:
  explicit Pty(const std::string& link = "");
  ~Pty();
  Pty(const Pty&) = delete;
  Pty& operator=(const Pty&) = delete;

  int fd() const { return master_; }
  const std::string& slave_path() const { return slave_; }
  const std::string& link() const { return link_; }
  // Closes the master end: the slave's reader sees the link go (an unplugged cable).
  void close();
  bool open() const { return master_ >= 0; }
  // Reads what is there (0: nothing, or no slave has the port open); never throws for a hang-up.
  std::size_t read_some(std::uint8_t* buffer, std::size_t capacity);
  void write_all(const std::uint8_t* bytes, std::size_t n);

 private:
  int master_ = -1;
  int slave_keep_ = -1;  // keeps the slave side alive between the bridge's opens
  std::string slave_, link_;
};

}  // namespace rehab::serial
