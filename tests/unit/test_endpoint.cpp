// ZeroMQ endpoints: the syntax of zmq_tcp(7) (source and destination), and which
// endpoints are provably this host.
#include <gtest/gtest.h>

#include <stdexcept>

#include "fgmcal/core/endpoint.hpp"

namespace ep = fgmcal::endpoint;

TEST(Endpoint, LocalOnlyWhenEveryAddressIsLoopback) {
  for (const char* e : {"tcp://127.0.0.1:5600", "tcp://127.255.0.9:1", "tcp://[::1]:5600", "tcp://[::ffff:127.0.0.1]:5600",
                        "tcp://127.0.0.2;127.0.0.1:5600", "tcp://127.0.0.2:4000;127.0.0.1:5600", "ipc:///run/fgmcal/bus",
                        "inproc://x"}) {
    EXPECT_TRUE(ep::is_local(e)) << e;
  }
  for (const char* e : {"tcp://0.0.0.0:5600", "tcp://*:5600", "tcp://192.0.2.7:5600", "tcp://[::]:5600",
                        "tcp://[2001:db8::1]:5600", "tcp://[::ffff:192.0.2.1]:5600",
                        // the attack: a loopback source with a destination on every interface, and the reverse
                        "tcp://127.0.0.1:5699;0.0.0.0:5600", "tcp://0.0.0.0:5699;127.0.0.1:5600",
                        // an interface, even the loopback one, is a name libzmq resolves itself
                        "tcp://lo:5600",
                        // malformed: not local
                        "tcp://127.0.0.1", "tcp://127.0.0.1:", "tcp://127.0.0.1:99999", "tcp://:5600", "tcp://[::1:5600",
                        "tcp://127.0.0.1:1;127.0.0.1:2;127.0.0.1:3", "udp://127.0.0.1:5600", "127.0.0.1:5600", "ipc://"}) {
    EXPECT_FALSE(ep::is_local(e)) << e;
  }
}

TEST(Endpoint, ParseNamesWhatIsWrong) {
  auto why = [](const std::string& e) {
    try {
      ep::parse(e);
    } catch (const std::invalid_argument& x) {
      return std::string(x.what());
    }
    return std::string();
  };
  EXPECT_NE(why("tcp://127.0.0.1").find("no ':PORT'"), std::string::npos);
  EXPECT_NE(why("tcp://127.0.0.1:0").find("not in 1-65535"), std::string::npos);
  EXPECT_NE(why("tcp://127.0.0.1:80a").find("not a number"), std::string::npos);
  EXPECT_NE(why("tcp://::1:5600").find("brackets"), std::string::npos);
  EXPECT_NE(why("tcp://[::1:5600").find("without ']'"), std::string::npos);
  EXPECT_NE(why("tcp://[x]:5600").find("not an IPv6 address"), std::string::npos);
  EXPECT_NE(why("tcp://a:1;b:2;c:3").find("more than one ';'"), std::string::npos);
  EXPECT_NE(why("pgm://eth0;239.192.1.1:5555").find("not tcp, ipc or inproc"), std::string::npos);
  EXPECT_EQ(why("tcp://127.0.0.1:5600"), "");

  const auto p = ep::parse("tcp://127.0.0.2;[::1]:5600");
  ASSERT_EQ(p.addresses.size(), 2u);
  EXPECT_EQ(p.addresses[0].host, "127.0.0.2");
  EXPECT_EQ(p.addresses[0].port, "");  // a source may leave its port out
  EXPECT_EQ(p.addresses[1].host, "::1");
  EXPECT_EQ(p.addresses[1].port, "5600");
  EXPECT_TRUE(p.addresses[1].numeric && p.addresses[1].loopback);
  EXPECT_TRUE(ep::parse("tcp://lo:5600").addresses[0].interface);
  EXPECT_FALSE(ep::parse("tcp://localhost:5600").addresses[0].numeric);
}
