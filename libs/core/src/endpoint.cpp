// ZeroMQ endpoint syntax and locality (see endpoint.hpp).
#include "fgmcal/core/endpoint.hpp"

#include <arpa/inet.h>
#include <net/if.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace fgmcal::endpoint {
namespace {

[[noreturn]] void bad(const std::string& e, const std::string& why) {
  throw std::invalid_argument("endpoint '" + e + "': " + why);
}

bool loopback_in6(const in6_addr& a) {
  if (IN6_IS_ADDR_LOOPBACK(&a)) return true;
  return IN6_IS_ADDR_V4MAPPED(&a) && a.s6_addr[12] == 127;
}

// Every address `name` resolves to is loopback (false when it does not resolve).
bool resolves_to_loopback_only(const std::string& name) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  if (::getaddrinfo(name.c_str(), nullptr, &hints, &res) != 0 || res == nullptr) return false;
  bool all = true;
  for (const addrinfo* p = res; p != nullptr; p = p->ai_next) {
    if (p->ai_family == AF_INET) {
      all = all && (ntohl(reinterpret_cast<const sockaddr_in*>(p->ai_addr)->sin_addr.s_addr) >> 24) == 127;
    } else if (p->ai_family == AF_INET6) {
      all = all && loopback_in6(reinterpret_cast<const sockaddr_in6*>(p->ai_addr)->sin6_addr);
    } else {
      all = false;
    }
  }
  ::freeaddrinfo(res);
  return all;
}

// One address; a source may leave out its port (tcp://SOURCE;ADDRESS:PORT).
Address address(const std::string& e, const std::string& part, bool port_optional) {
  if (part.empty()) bad(e, "an empty address");
  Address a;
  std::string::size_type colon;
  if (part.front() == '[') {
    const auto close = part.find(']');
    if (close == std::string::npos) bad(e, "'[' without ']'");
    a.host = part.substr(1, close - 1);
    if (close + 1 == part.size() && port_optional) {
      colon = std::string::npos;
    } else if (close + 1 >= part.size() || part[close + 1] != ':') {
      bad(e, "no ':PORT' after the bracketed address");
    } else {
      colon = close + 1;
    }
    in6_addr v6{};
    if (::inet_pton(AF_INET6, a.host.c_str(), &v6) != 1) bad(e, "'" + a.host + "' is not an IPv6 address");
    a.numeric = true;
    a.loopback = loopback_in6(v6);
  } else {
    colon = part.rfind(':');
    if (colon == std::string::npos && !port_optional) bad(e, "no ':PORT'");
    a.host = part.substr(0, colon);
    if (a.host.find(':') != std::string::npos) bad(e, "an IPv6 address must be in brackets");
    in_addr v4{};
    if (::inet_pton(AF_INET, a.host.c_str(), &v4) == 1) {
      a.numeric = true;
      a.loopback = (ntohl(v4.s_addr) >> 24) == 127;
    } else if (a.host != "*" && !a.host.empty()) {
      a.interface = ::if_nametoindex(a.host.c_str()) != 0;
      a.loopback = !a.interface && resolves_to_loopback_only(a.host);
    }
  }
  if (a.host.empty()) bad(e, "an empty host");
  if (colon == std::string::npos) return a;  // a source without a port
  a.port = part.substr(colon + 1);
  if (a.port != "*") {
    if (a.port.empty() || a.port.size() > 5 || a.port.find_first_not_of("0123456789") != std::string::npos) {
      bad(e, "the port '" + a.port + "' is not a number");
    }
    const int p = std::stoi(a.port);
    if (p < 1 || p > 65535) bad(e, "the port " + a.port + " is not in 1-65535");
  }
  return a;
}

}  // namespace

Parsed parse(const std::string& e) {
  const auto sep = e.find("://");
  if (sep == std::string::npos) bad(e, "no transport (tcp://, ipc://, inproc://)");
  Parsed p;
  p.transport = e.substr(0, sep);
  const std::string rest = e.substr(sep + 3);
  if (p.transport == "ipc" || p.transport == "inproc") {
    if (rest.empty()) bad(e, "an empty " + p.transport + " name");
    return p;
  }
  if (p.transport != "tcp") bad(e, "the transport '" + p.transport + "' is not tcp, ipc or inproc");
  const auto semi = rest.find(';');
  if (semi != std::string::npos) {
    if (rest.find(';', semi + 1) != std::string::npos) bad(e, "more than one ';'");
    p.addresses.push_back(address(e, rest.substr(0, semi), true));
    p.addresses.push_back(address(e, rest.substr(semi + 1), false));
  } else {
    p.addresses.push_back(address(e, rest, false));
  }
  return p;
}

bool is_local(const Parsed& p) noexcept {
  return std::all_of(p.addresses.begin(), p.addresses.end(), [](const Address& a) { return a.loopback; });
}

bool is_local(const std::string& e) noexcept {
  try {
    return is_local(parse(e));
  } catch (...) {
    return false;
  }
}

}  // namespace fgmcal::endpoint
