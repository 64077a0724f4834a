#include "rehab/common/serial_port.hpp"

#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace rehab::serial {
namespace {

std::string sys_error(const std::string& what) { return what + ": " + std::strerror(errno); }

speed_t speed_of(int baud) {
  switch (baud) {
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 460800:
      return B460800;
    case 500000:
      return B500000;
    case 921600:
      return B921600;
    case 1000000:
      return B1000000;
    case 2000000:
      return B2000000;
    case 3000000:
      return B3000000;
    case 4000000:
      return B4000000;
    default:
      return 0;
  }
}

void make_raw(int fd, const Settings* s, const std::string& where) {
  termios t{};
  if (::tcgetattr(fd, &t) != 0) throw LinkError(sys_error(where + ": not a serial port"));
  ::cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  t.c_cc[VMIN] = 0;
  t.c_cc[VTIME] = 0;
  if (s != nullptr) {
    const speed_t speed = speed_of(s->baud);
    if (speed == 0)
      throw LinkError(where + ": baud rate " + std::to_string(s->baud) + " not supported");
    ::cfsetispeed(&t, speed);
    ::cfsetospeed(&t, speed);
    t.c_cflag &= ~static_cast<tcflag_t>(CSIZE | PARENB | PARODD | CSTOPB | CRTSCTS);
    t.c_cflag |= CS8;
    if (s->parity == 'E') t.c_cflag |= PARENB;
    if (s->parity == 'O') t.c_cflag |= PARENB | PARODD;
    if (s->stop_bits == 2) t.c_cflag |= CSTOPB;
    if (s->rtscts) t.c_cflag |= CRTSCTS;
  }
  if (::tcsetattr(fd, TCSANOW, &t) == 0) return;
  // A pseudo-terminal has no parity (the kernel clears the bit, and glibc then refuses a request
  // for it again): on a pty slave (a fake device's) the line is set without it.
  struct stat st {};
  if (errno == EINVAL && (t.c_cflag & PARENB) != 0 && ::fstat(fd, &st) == 0 &&
      S_ISCHR(st.st_mode) && major(st.st_rdev) >= 136 && major(st.st_rdev) <= 143) {
    t.c_cflag &= ~static_cast<tcflag_t>(PARENB | PARODD);
    if (::tcsetattr(fd, TCSANOW, &t) == 0) return;
  }
  throw LinkError(sys_error(where + ": line settings"));
}

}  // namespace

std::string describe(const Settings& s) {
  return std::to_string(s.baud) + " 8" + std::string(1, s.parity) + std::to_string(s.stop_bits) +
         (s.rtscts ? " RTS/CTS" : "");
}

Port::Port(const std::string& path, const Settings& settings) : path_(path) {
  if (settings.parity != 'N' && settings.parity != 'E' && settings.parity != 'O')
    throw LinkError(path + ": parity '" + std::string(1, settings.parity) + "' (N, E or O)");
  if (settings.stop_bits != 1 && settings.stop_bits != 2)
    throw LinkError(path + ": " + std::to_string(settings.stop_bits) + " stop bits (1 or 2)");
  fd_ = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw LinkError(sys_error("cannot open " + path));
  try {
    // One process per device: a second bridge on the same port is refused, not interleaved.
    if (::ioctl(fd_, TIOCEXCL) != 0) throw LinkError(sys_error(path + ": exclusive access"));
    make_raw(fd_, &settings, path);
    ::tcflush(fd_, TCIOFLUSH);
  } catch (...) {
    ::close(fd_);
    fd_ = -1;
    throw;
  }
}

Port::~Port() {
  if (fd_ < 0) return;
  ::ioctl(fd_, TIOCNXCL);  // the flag outlives this descriptor while another holds the tty
  ::close(fd_);
}

bool Port::wait_readable(std::chrono::milliseconds timeout, int wake_fd) {
  pollfd fds[2] = {{fd_, POLLIN, 0}, {wake_fd, POLLIN, 0}};
  const int n = ::poll(fds, wake_fd >= 0 ? 2 : 1, static_cast<int>(timeout.count()));
  if (n < 0 && errno != EINTR) throw LinkError(sys_error(path_ + ": poll"));
  return n > 0 && (fds[0].revents & (POLLIN | POLLHUP | POLLERR)) != 0;
}

std::size_t Port::read_some(std::uint8_t* buffer, std::size_t capacity) {
  const auto n = ::read(fd_, buffer, capacity);
  if (n > 0) return static_cast<std::size_t>(n);
  if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, 0) > 0 && (p.revents & (POLLHUP | POLLERR)) != 0)
      throw LinkError(path_ + ": the other end hung up");
    return 0;
  }
  throw LinkError(n == 0 ? path_ + ": end of file (the device went away)"
                         : sys_error(path_ + ": read"));
}

void Port::write_all(const std::uint8_t* bytes, std::size_t n, std::chrono::milliseconds budget) {
  const auto deadline = std::chrono::steady_clock::now() + budget;
  while (n > 0) {
    const auto w = ::write(fd_, bytes, n);
    if (w > 0) {
      bytes += w;
      n -= static_cast<std::size_t>(w);
      continue;
    }
    if (w < 0 && errno != EAGAIN && errno != EINTR) throw LinkError(sys_error(path_ + ": write"));
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0)
      throw LinkError(path_ + ": write stalled for " + std::to_string(budget.count()) + " ms");
    pollfd p{fd_, POLLOUT, 0};
    ::poll(&p, 1, static_cast<int>(left.count()));
    if ((p.revents & (POLLHUP | POLLERR)) != 0) throw LinkError(path_ + ": the other end hung up");
  }
}

Pty::Pty(const std::string& link) {
  int slave = -1;
  char name[256] = {};
  if (::openpty(&master_, &slave, name, nullptr, nullptr) != 0)
    throw LinkError(sys_error("openpty"));
  slave_ = name;
  try {
    make_raw(master_, nullptr, "pty master");
    make_raw(slave, nullptr, slave_);
  } catch (...) {
    ::close(slave);
    ::close(master_);
    throw;
  }
  // The slave stays open here too: a bridge that closes and reopens the port (a reconnect) finds
  // the pty as it was, and the master never reads a hang-up between the bridge's opens.
  slave_keep_ = slave;
  ::fcntl(master_, F_SETFL, O_NONBLOCK);
  ::fcntl(master_, F_SETFD, FD_CLOEXEC);
  ::fcntl(slave_keep_, F_SETFD, FD_CLOEXEC);
  if (!link.empty()) {
    ::unlink(link.c_str());
    if (::symlink(slave_.c_str(), link.c_str()) != 0) {
      const auto why = sys_error("cannot link " + link + " to " + slave_);
      close();
      throw LinkError(why);
    }
    link_ = link;
  }
}

Pty::~Pty() {
  close();
  if (!link_.empty()) ::unlink(link_.c_str());
}

void Pty::close() {
  if (master_ >= 0) ::close(master_);
  if (slave_keep_ >= 0) ::close(slave_keep_);
  master_ = slave_keep_ = -1;
}

std::size_t Pty::read_some(std::uint8_t* buffer, std::size_t capacity) {
  if (master_ < 0) return 0;
  const auto n = ::read(master_, buffer, capacity);
  return n > 0 ? static_cast<std::size_t>(n) : 0;
}

void Pty::write_all(const std::uint8_t* bytes, std::size_t n) {
  if (master_ < 0) return;
  for (int tries = 0; n > 0 && tries < 1000; ++tries) {
    const auto w = ::write(master_, bytes, n);
    if (w > 0) {
      bytes += w;
      n -= static_cast<std::size_t>(w);
    } else if (w < 0 && errno != EAGAIN && errno != EINTR) {
      return;  // nobody on the other end: a device talks into the void
    } else {
      pollfd p{master_, POLLOUT, 0};
      ::poll(&p, 1, 1);
    }
  }
}

}  // namespace rehab::serial
