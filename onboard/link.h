// Byte transports to the autopilot: UDP (POSIX sockets) and serial (termios).
//
// Link specifications (the --link option of quadland-onboard):
//   udp:HOST:PORT[:LOCAL_PORT]  datagrams to HOST:PORT (an IPv4 address or a name that
//                               resolves to one) from a socket bound to LOCAL_PORT on all
//                               interfaces (0 or absent: any free port); replies come back to
//                               that socket. PX4 SITL listens on 14580 for an onboard computer;
//                               ArduPilot SITL on its --out ports.
//   serial:DEVICE:BAUD          a serial port (e.g. /dev/ttyAMA0, /dev/ttyACM0) in raw 8N1
//                               mode, no flow control, at one of the standard termios rates
//                               (9600 .. 4000000).
//   off                         no link (ParseLinkSpec gives kind kOff; OpenLink returns null).
// Errors: a malformed specification throws std::invalid_argument; a link that cannot be
// opened (no such device, bad address, permission) throws LinkError naming it and errno's
// text. Send never blocks for long; Receive waits at most its timeout.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace quadland::onboard {

class LinkError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct LinkSpec {
  enum class Kind { kOff, kUdp, kSerial };
  Kind kind = Kind::kOff;
  std::string host;    // kUdp
  int port = 0;        // kUdp: remote port, 1..65535
  int local_port = 0;  // kUdp: 0 = any
  std::string device;  // kSerial
  int baud = 0;        // kSerial
  std::string text;    // as given
};

// Parses a specification (see above); throws std::invalid_argument naming what is wrong.
LinkSpec ParseLinkSpec(const std::string& text);

class Link {
 public:
  virtual ~Link() = default;
  // Sends one message's bytes (one datagram on UDP). Returns false when the bytes could not be
  // handed to the OS now (full buffer, no route); the caller counts it and goes on.
  virtual bool Send(const std::vector<std::uint8_t>& bytes) = 0;
  // Waits up to timeout_ms (0: do not wait) for input and appends what arrived to *out.
  // datagram: set when the bytes are one whole datagram (for mavlink::Parser::PushDatagram).
  // Returns the number of bytes appended (0 on timeout).
  virtual std::size_t Receive(std::vector<std::uint8_t>* out, int timeout_ms, bool* datagram) = 0;
  virtual std::string Describe() const = 0;
  // The OS file descriptor (for poll()).
  virtual int fd() const = 0;
};

class UdpLink : public Link {
 public:
  explicit UdpLink(const LinkSpec& spec);  // throws LinkError
  ~UdpLink() override;
  UdpLink(const UdpLink&) = delete;
  UdpLink& operator=(const UdpLink&) = delete;
  bool Send(const std::vector<std::uint8_t>& bytes) override;
  std::size_t Receive(std::vector<std::uint8_t>* out, int timeout_ms, bool* datagram) override;
  std::string Describe() const override;
  int fd() const override { return fd_; }
  int local_port() const { return local_port_; }

 private:
  int fd_ = -1;
  int local_port_ = 0;
  std::vector<std::uint8_t> remote_;  // sockaddr_in bytes
  std::string text_;
};

class SerialLink : public Link {
 public:
  explicit SerialLink(const LinkSpec& spec);  // throws LinkError
  ~SerialLink() override;
  SerialLink(const SerialLink&) = delete;
  SerialLink& operator=(const SerialLink&) = delete;
  bool Send(const std::vector<std::uint8_t>& bytes) override;
  std::size_t Receive(std::vector<std::uint8_t>* out, int timeout_ms, bool* datagram) override;
  std::string Describe() const override;
  int fd() const override { return fd_; }

 private:
  int fd_ = -1;
  std::string text_;
};

// Opens the link of a specification; nullptr for kOff. Throws LinkError.
std::unique_ptr<Link> OpenLink(const LinkSpec& spec);

}  // namespace quadland::onboard
