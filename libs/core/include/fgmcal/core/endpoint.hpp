// ZeroMQ endpoints read the way libzmq reads them (zmq_tcp(7), zmq_ipc(7),
// zmq_inproc(7)), to decide whether an endpoint stays on this host: the one
// rule behind the configuration check and the bus's choice of CURVE.
#pragma once

#include <string>
#include <vector>

namespace fgmcal::endpoint {

/// One address of a tcp:// endpoint: `host` as written (brackets of an IPv6
/// address removed), `port` as written ("*" or digits; empty for a source
/// written without one).
struct Address {
  std::string host;
  std::string port;
  bool numeric = false;    ///< host is a numeric IPv4 or IPv6 address
  bool interface = false;  ///< host is the name of a network interface of this host (e.g. eth0, lo)
  bool loopback = false;   ///< a numeric loopback address, or a host name that resolves to loopback only
};

/// An endpoint taken apart: transport "tcp", "ipc" or "inproc"; for tcp, the
/// destination and, in ZeroMQ's `tcp://SOURCE;DESTINATION` form, the source
/// (both bound or connected by libzmq, so both count).
struct Parsed {
  std::string transport;
  std::vector<Address> addresses;  ///< tcp only: the source (if any), then the destination
};

/// Parses `endpoint`; throws std::invalid_argument naming what is wrong (unknown
/// transport, no port, a port that is not 1–65535 or "*", unbalanced brackets,
/// more than one ';', an empty host). Host names are resolved (getaddrinfo):
/// `loopback` is true only if every address the name has is a loopback one.
Parsed parse(const std::string& endpoint);

/// True when every address of a parsed endpoint is loopback (ipc and inproc have none).
bool is_local(const Parsed& parsed) noexcept;

/// True when every address the endpoint binds or connects to is provably this
/// host: ipc:// and inproc://, or tcp:// whose every address is loopback —
/// 127.0.0.0/8, ::1, ::ffff:127.0.0.0/104, or a name that resolves only to those.
/// "*", 0.0.0.0, an interface name (even lo) and any other address are not. A malformed
/// endpoint is not local (parse() says why).
bool is_local(const std::string& endpoint) noexcept;

}  // namespace fgmcal::endpoint
