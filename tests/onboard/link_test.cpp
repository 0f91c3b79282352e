// UDP (loopback) and serial (a pseudo-terminal) links, and link specifications.
#include "onboard/link.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include "onboard/mavlink.h"
#include "tests/onboard/onboard_test_util.h"

namespace quadland::onboard {
namespace {

TEST(LinkSpecTest, ParsesAndRejects) {
  LinkSpec s = ParseLinkSpec("udp:127.0.0.1:14580");
  EXPECT_EQ(s.kind, LinkSpec::Kind::kUdp);
  EXPECT_EQ(s.host, "127.0.0.1");
  EXPECT_EQ(s.port, 14580);
  EXPECT_EQ(s.local_port, 0);
  s = ParseLinkSpec("udp:localhost:14580:14540");
  EXPECT_EQ(s.local_port, 14540);
  s = ParseLinkSpec("serial:/dev/ttyAMA0:921600");
  EXPECT_EQ(s.kind, LinkSpec::Kind::kSerial);
  EXPECT_EQ(s.device, "/dev/ttyAMA0");
  EXPECT_EQ(s.baud, 921600);
  EXPECT_EQ(ParseLinkSpec("off").kind, LinkSpec::Kind::kOff);
  for (const char* bad :
       {"", "udp", "udp:host", "udp::14550", "udp:h:0", "udp:h:70000", "udp:h:12x",
        "serial:/dev/ttyS0", "serial:/dev/ttyS0:12345", "tcp:h:1", "serial::115200"}) {
    EXPECT_THROW(ParseLinkSpec(bad), std::invalid_argument) << bad;
  }
  try {
    ParseLinkSpec("serial:/dev/ttyS0:12345");
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("not a standard rate"), std::string::npos);
  }
}

TEST(UdpLinkTest, SendsAndReceivesDatagramsOnLoopback) {
  testing::UdpReceiver peer;
  UdpLink link(ParseLinkSpec("udp:127.0.0.1:" + std::to_string(peer.port())));
  EXPECT_GT(link.local_port(), 0);
  mavlink::Encoder enc(1, 191);
  ASSERT_TRUE(link.Send(enc.Encode(mavlink::Heartbeat{})));
  const auto got = peer.Drain(500);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0][0], mavlink::kStx);
  // The peer answers to our local port.
  mavlink::Encoder ap(1, 1);
  const auto reply = ap.Encode(mavlink::Attitude{5, 0.1f, 0, 0, 0, 0, 0});
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  to.sin_port = htons(static_cast<std::uint16_t>(link.local_port()));
  ASSERT_EQ(::sendto(peer.fd(), reply.data(), reply.size(), 0, reinterpret_cast<sockaddr*>(&to),
                     sizeof(to)),
            static_cast<ssize_t>(reply.size()));
  std::vector<std::uint8_t> in;
  bool datagram = false;
  ASSERT_EQ(link.Receive(&in, 1000, &datagram), reply.size());
  EXPECT_TRUE(datagram);
  mavlink::Parser p;
  const auto frames = p.PushDatagram(in.data(), in.size());
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(mavlink::DecodeAttitude(frames[0])->time_boot_ms, 5u);
  // Nothing more: Receive returns 0 after its timeout.
  EXPECT_EQ(link.Receive(&in, 10, &datagram), 0u);
}

TEST(UdpLinkTest, ClearErrors) {
  EXPECT_THROW(UdpLink(ParseLinkSpec("udp:no-such-host.invalid:14550")), LinkError);
  // A local port that is taken.
  testing::UdpReceiver taken;
  try {
    UdpLink l(ParseLinkSpec("udp:127.0.0.1:9:" + std::to_string(taken.port())));
    FAIL() << "bound a port that is in use";
  } catch (const LinkError& e) {
    EXPECT_NE(std::string(e.what()).find("cannot bind"), std::string::npos) << e.what();
  }
}

TEST(SerialLinkTest, RawBytesThroughAPseudoTerminal) {
  const int master = ::posix_openpt(O_RDWR | O_NOCTTY);
  ASSERT_GE(master, 0);
  ASSERT_EQ(::grantpt(master), 0);
  ASSERT_EQ(::unlockpt(master), 0);
  const std::string slave = ::ptsname(master);
  SerialLink link(ParseLinkSpec("serial:" + slave + ":115200"));
  mavlink::Encoder enc(1, 191);
  const auto hb = enc.Encode(mavlink::Heartbeat{});
  ASSERT_TRUE(link.Send(hb));
  std::vector<std::uint8_t> got(256);
  pollfd pfd{master, POLLIN, 0};
  ASSERT_GT(::poll(&pfd, 1, 1000), 0);
  const ssize_t n = ::read(master, got.data(), got.size());
  ASSERT_EQ(n, static_cast<ssize_t>(hb.size()));  // raw: no byte translated (0x0A, 0x0D, ...)
  got.resize(static_cast<std::size_t>(n));
  EXPECT_EQ(got, hb);
  // The other way, split in two writes: the stream parser joins them.
  mavlink::Encoder ap(1, 1);
  const auto att = ap.Encode(mavlink::Attitude{9, 0, 0, 0, 0, 0, 0.5f});
  ASSERT_EQ(::write(master, att.data(), 7), 7);
  std::vector<std::uint8_t> in;
  bool datagram = true;
  mavlink::Parser p;
  ASSERT_GT(link.Receive(&in, 1000, &datagram), 0u);
  EXPECT_FALSE(datagram);
  EXPECT_TRUE(p.Push(in).empty());
  ASSERT_EQ(::write(master, att.data() + 7, att.size() - 7), static_cast<ssize_t>(att.size() - 7));
  in.clear();
  ASSERT_GT(link.Receive(&in, 1000, &datagram), 0u);
  const auto frames = p.Push(in);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(mavlink::DecodeAttitude(frames[0])->time_boot_ms, 9u);
  ::close(master);
}

TEST(SerialLinkTest, ClearErrors) {
  try {
    SerialLink l(ParseLinkSpec("serial:/dev/no-such-tty:57600"));
    FAIL();
  } catch (const LinkError& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/no-such-tty"), std::string::npos);
  }
  // A file that is not a terminal.
  EXPECT_THROW(SerialLink(ParseLinkSpec("serial:/dev/null:57600")), LinkError);
}

}  // namespace
}  // namespace quadland::onboard
