// UDP and serial transports (see link.h).
#include "onboard/link.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

namespace quadland::onboard {
namespace {

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  parts.push_back(cur);
  return parts;
}

int ParseInt(const std::string& s, int lo, int hi, const std::string& what,
             const std::string& spec) {
  if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos) {
    throw std::invalid_argument("link '" + spec + "': " + what + " '" + s +
                                "' is not a whole number");
  }
  const int v = std::stoi(s);
  if (v < lo || v > hi) {
    throw std::invalid_argument("link '" + spec + "': " + what + " " + s + " is outside " +
                                std::to_string(lo) + ".." + std::to_string(hi));
  }
  return v;
}

// termios speed constant of a baud rate; B0 when not a standard rate.
speed_t BaudConstant(int baud) {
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
    case 576000:
      return B576000;
    case 921600:
      return B921600;
    case 1000000:
      return B1000000;
    case 1500000:
      return B1500000;
    case 2000000:
      return B2000000;
    case 3000000:
      return B3000000;
    case 4000000:
      return B4000000;
    default:
      return B0;
  }
}

std::string Errno() { return std::strerror(errno); }

// Waits for input on fd up to timeout_ms; true when readable.
bool WaitReadable(int fd, int timeout_ms) {
  pollfd p{fd, POLLIN, 0};
  int r;
  do {
    r = ::poll(&p, 1, timeout_ms);
  } while (r < 0 && errno == EINTR);
  return r > 0 && (p.revents & (POLLIN | POLLHUP | POLLERR)) != 0;
}

}  // namespace

LinkSpec ParseLinkSpec(const std::string& text) {
  LinkSpec spec;
  spec.text = text;
  if (text == "off") return spec;
  const std::vector<std::string> parts = Split(text, ':');
  if (parts[0] == "udp") {
    if (parts.size() != 3 && parts.size() != 4) {
      throw std::invalid_argument("link '" + text + "': expected udp:HOST:PORT[:LOCAL_PORT]");
    }
    if (parts[1].empty()) throw std::invalid_argument("link '" + text + "': empty host");
    spec.kind = LinkSpec::Kind::kUdp;
    spec.host = parts[1];
    spec.port = ParseInt(parts[2], 1, 65535, "port", text);
    if (parts.size() == 4) spec.local_port = ParseInt(parts[3], 0, 65535, "local port", text);
    return spec;
  }
  if (parts[0] == "serial") {
    // The device path may not contain ':' (Linux device names do not).
    if (parts.size() != 3 || parts[1].empty()) {
      throw std::invalid_argument("link '" + text + "': expected serial:DEVICE:BAUD");
    }
    spec.kind = LinkSpec::Kind::kSerial;
    spec.device = parts[1];
    spec.baud = ParseInt(parts[2], 1, 4000000, "baud rate", text);
    if (BaudConstant(spec.baud) == B0) {
      throw std::invalid_argument("link '" + text + "': baud rate " + parts[2] +
                                  " is not a standard rate (9600, 19200, 38400, 57600, 115200, "
                                  "230400, 460800, 500000, 576000, 921600, 1000000, 1500000, "
                                  "2000000, 3000000, 4000000)");
    }
    return spec;
  }
  throw std::invalid_argument("link '" + text +
                              "': expected udp:HOST:PORT[:LOCAL_PORT], serial:DEVICE:BAUD or off");
}

// ---- UDP --------------------------------------------------------------------------------

UdpLink::UdpLink(const LinkSpec& spec) : text_(spec.text) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  const int rc = ::getaddrinfo(spec.host.c_str(), std::to_string(spec.port).c_str(), &hints, &res);
  if (rc != 0 || res == nullptr) {
    throw LinkError("link '" + text_ + "': cannot resolve host '" + spec.host +
                    "': " + ::gai_strerror(rc));
  }
  const auto* a = reinterpret_cast<const std::uint8_t*>(res->ai_addr);
  remote_.assign(a, a + res->ai_addrlen);
  ::freeaddrinfo(res);

  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw LinkError("link '" + text_ + "': socket: " + Errno());
  sockaddr_in local{};
  local.sin_family = AF_INET;
  local.sin_addr.s_addr = htonl(INADDR_ANY);
  local.sin_port = htons(static_cast<std::uint16_t>(spec.local_port));
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&local), sizeof(local)) != 0) {
    const std::string e = Errno();
    ::close(fd_);
    throw LinkError("link '" + text_ + "': cannot bind local port " +
                    std::to_string(spec.local_port) + ": " + e);
  }
  socklen_t len = sizeof(local);
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&local), &len);
  local_port_ = ntohs(local.sin_port);
}

UdpLink::~UdpLink() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpLink::Send(const std::vector<std::uint8_t>& bytes) {
  const ssize_t n = ::sendto(fd_, bytes.data(), bytes.size(), 0,
                             reinterpret_cast<const sockaddr*>(remote_.data()),
                             static_cast<socklen_t>(remote_.size()));
  return n == static_cast<ssize_t>(bytes.size());
}

std::size_t UdpLink::Receive(std::vector<std::uint8_t>* out, int timeout_ms, bool* datagram) {
  if (datagram != nullptr) *datagram = true;
  if (!WaitReadable(fd_, timeout_ms)) return 0;
  std::uint8_t buf[65536];
  // Datagrams from any sender are taken: the autopilot answers from its own port, which a
  // PX4/ArduPilot setup does not always make the same as the one we send to.
  const ssize_t n = ::recv(fd_, buf, sizeof(buf), 0);
  if (n <= 0) return 0;  // ECONNREFUSED after an ICMP port unreachable, EAGAIN: nothing
  out->insert(out->end(), buf, buf + n);
  return static_cast<std::size_t>(n);
}

std::string UdpLink::Describe() const {
  return text_ + " (local port " + std::to_string(local_port_) + ")";
}

// ---- Serial -----------------------------------------------------------------------------

SerialLink::SerialLink(const LinkSpec& spec) : text_(spec.text) {
  fd_ = ::open(spec.device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) throw LinkError("link '" + text_ + "': cannot open " + spec.device + ": " + Errno());
  termios tio{};
  if (::tcgetattr(fd_, &tio) != 0) {
    const std::string e = Errno();
    ::close(fd_);
    throw LinkError("link '" + text_ + "': " + spec.device + " is not a serial port: " + e);
  }
  ::cfmakeraw(&tio);  // no echo, no line discipline, 8 bits
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cflag &= ~(CSTOPB | PARENB | CRTSCTS);  // 8N1, no hardware flow control
  tio.c_iflag &= ~(IXON | IXOFF | IXANY);       // no software flow control
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  const speed_t speed = BaudConstant(spec.baud);
  if (::cfsetispeed(&tio, speed) != 0 || ::cfsetospeed(&tio, speed) != 0 ||
      ::tcsetattr(fd_, TCSANOW, &tio) != 0) {
    const std::string e = Errno();
    ::close(fd_);
    throw LinkError("link '" + text_ + "': cannot set " + std::to_string(spec.baud) +
                    " baud 8N1 raw on " + spec.device + ": " + e);
  }
  ::tcflush(fd_, TCIOFLUSH);
}

SerialLink::~SerialLink() {
  if (fd_ >= 0) ::close(fd_);
}

bool SerialLink::Send(const std::vector<std::uint8_t>& bytes) {
  std::size_t done = 0;
  // A short write happens when the driver's buffer fills; wait briefly for it to drain rather
  // than splitting a frame (a partial frame costs the receiver a resync).
  for (int tries = 0; done < bytes.size() && tries < 50; ++tries) {
    const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
    } else if (n < 0 && errno != EAGAIN && errno != EINTR) {
      return false;
    } else {
      pollfd p{fd_, POLLOUT, 0};
      ::poll(&p, 1, 2);
    }
  }
  return done == bytes.size();
}

std::size_t SerialLink::Receive(std::vector<std::uint8_t>* out, int timeout_ms, bool* datagram) {
  if (datagram != nullptr) *datagram = false;
  if (!WaitReadable(fd_, timeout_ms)) return 0;
  std::uint8_t buf[4096];
  const ssize_t n = ::read(fd_, buf, sizeof(buf));
  if (n <= 0) return 0;
  out->insert(out->end(), buf, buf + n);
  return static_cast<std::size_t>(n);
}

std::string SerialLink::Describe() const { return text_; }

std::unique_ptr<Link> OpenLink(const LinkSpec& spec) {
  switch (spec.kind) {
    case LinkSpec::Kind::kUdp:
      return std::make_unique<UdpLink>(spec);
    case LinkSpec::Kind::kSerial:
      return std::make_unique<SerialLink>(spec);
    case LinkSpec::Kind::kOff:
      break;
  }
  return nullptr;
}

}  // namespace quadland::onboard
