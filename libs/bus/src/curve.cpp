// CURVE key pairs, key files, and the ZAP handler (see curve.hpp).
#include "fgmcal/bus/curve.hpp"

#include <sys/stat.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <zmq_addon.hpp>

#include "fgmcal/core/endpoint.hpp"

namespace fgmcal::bus {
namespace {

// The refusal logs' rate limit: true for the first 10 calls of each minute (window and count
// kept by the caller's thread).
bool ten_a_minute(std::chrono::steady_clock::time_point& window, int& logged) {
  const auto now = std::chrono::steady_clock::now();
  if (now - window > std::chrono::minutes(1)) {
    window = now;
    logged = 0;
  }
  return logged++ < 10;
}

constexpr const char* kZapEndpoint = "inproc://zeromq.zap.01";

std::string field(const std::string& file, const std::string& name) {
  std::ifstream in(file);
  if (!in) throw std::runtime_error(file + ": cannot open the key file");
  std::string line;
  int no = 0;
  while (std::getline(in, line)) {
    ++no;
    if (line.rfind(name + " = \"", 0) != 0) continue;
    const auto a = name.size() + 4, b = line.find('"', a);
    const std::string v = b == std::string::npos ? "" : line.substr(a, b - a);
    if (v.size() != 40) throw std::runtime_error(file + ":" + std::to_string(no) + ": " + name + " must be 40 Z85 characters");
    return v;
  }
  throw std::runtime_error(file + ": no " + name + " line");
}

}  // namespace

KeyPair generate_key_pair() {
  char pub[41], sec[41];
  if (zmq_curve_keypair(pub, sec) != 0) throw std::runtime_error("zmq_curve_keypair failed: libzmq without CURVE support");
  return {pub, sec};
}

std::pair<std::string, std::string> write_key_pair(const std::string& dir, const std::string& name, const KeyPair& k,
                                                   bool overwrite) {
  namespace fs = std::filesystem;
  fs::create_directories(dir);
  const std::string pub = (fs::path(dir) / (name + ".key")).string(), sec = pub + "_secret";
  for (const auto& f : {pub, sec}) {
    if (!overwrite && fs::exists(fs::symlink_status(f))) {
      throw std::runtime_error(f + ": exists; a key pair is not overwritten (--force replaces it, and every peer that "
                                   "admitted the old public key must then be given the new one)");
    }
  }
  {
    std::ofstream out(pub);
    out << "# fgmcal CURVE public key of '" << name << "' (ZeroMQ Z85): give it to the peers that admit it\n"
        << "public-key = \"" << k.public_z85 << "\"\n";
    if (!out) throw std::runtime_error(pub + ": write failed");
  }
  {
    const mode_t old = ::umask(077);
    std::ofstream out(sec);
    ::umask(old);
    out << "# fgmcal CURVE key pair of '" << name << "' (ZeroMQ Z85): keep it secret\n"
        << "public-key = \"" << k.public_z85 << "\"\n"
        << "secret-key = \"" << k.secret_z85 << "\"\n";
    if (!out) throw std::runtime_error(sec + ": write failed");
  }
  fs::permissions(sec, fs::perms::owner_read | fs::perms::owner_write);
  return {pub, sec};
}

KeyPair read_key_pair(const std::string& f) { return {field(f, "public-key"), field(f, "secret-key")}; }

std::string read_public_key(const std::string& f) { return field(f, "public-key"); }

bool is_local_endpoint(const std::string& e) { return endpoint::is_local(e); }

void make_curve_server(zmq::socket_t& s, const KeyPair& server) {
  s.set(zmq::sockopt::curve_server, 1);
  s.set(zmq::sockopt::curve_secretkey, server.secret_z85);
  s.set(zmq::sockopt::zap_domain, "fgmcal");
}

void make_curve_client(zmq::socket_t& s, const KeyPair& client, const std::string& server_public) {
  s.set(zmq::sockopt::curve_serverkey, server_public);
  s.set(zmq::sockopt::curve_publickey, client.public_z85);
  s.set(zmq::sockopt::curve_secretkey, client.secret_z85);
}

Authenticator::Authenticator(zmq::context_t& ctx, std::vector<std::string> allowed,
                             std::function<void(const std::string&)> log)
    : socket_(ctx, zmq::socket_type::rep), allowed_(std::move(allowed)), log_(std::move(log)) {
  socket_.set(zmq::sockopt::linger, 0);
  socket_.bind(kZapEndpoint);
  thread_ = std::thread([this] { serve(); });
}

Authenticator::~Authenticator() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

// ZAP (RFC 27): request [version, request id, domain, address, identity, mechanism, credentials…],
// reply [version, request id, status code, status text, user id, metadata].
void Authenticator::serve() {
  while (!stop_) {
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    try {
      if (zmq::poll(&item, 1, std::chrono::milliseconds(100)) == 0) continue;
      std::vector<zmq::message_t> req;
      if (!zmq::recv_multipart(socket_, std::back_inserter(req), zmq::recv_flags::dontwait)) continue;
      const std::string version = req.size() > 0 ? req[0].to_string() : "";
      const std::string id = req.size() > 1 ? req[1].to_string() : "";
      const std::string address = req.size() > 3 ? req[3].to_string() : "?";
      const std::string mechanism = req.size() > 5 ? req[5].to_string() : "";
      bool ok = false;
      std::string who = "no key";
      if (version == "1.0" && mechanism == "CURVE" && req.size() > 6 && req[6].size() == 32) {
        char z85[41];
        zmq_z85_encode(z85, static_cast<const std::uint8_t*>(req[6].data()), 32);
        who = z85;
        ok = std::find(allowed_.begin(), allowed_.end(), who) != allowed_.end();
      } else if (!mechanism.empty()) {
        who = "mechanism " + mechanism;
      }
      if (ok) {
        ++admitted_;
      } else {
        // Every refusal is counted; logged at most 10 times a minute, with the count since the last line.
        ++refused_;
        if (log_ && ten_a_minute(window_, logged_)) {
          log_("address=" + address + " key=" + who + " refused_total=" + std::to_string(refused_.load()));
        }
      }
      const std::string code = ok ? "200" : "400", text = ok ? "OK" : "key not admitted", user = ok ? who : "";
      std::array<zmq::const_buffer, 6> reply{zmq::str_buffer("1.0"), zmq::buffer(id),   zmq::buffer(code),
                                             zmq::buffer(text),       zmq::buffer(user), zmq::const_buffer()};
      zmq::send_multipart(socket_, reply);
    } catch (const zmq::error_t& e) {
      if (e.num() == ETERM) return;
    }
  }
}

namespace {
std::string handshake_failure(std::uint16_t event, std::uint32_t value) {
  if (event == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL) {
    if (value == ZMQ_PROTOCOL_ERROR_ZMTP_MECHANISM_MISMATCH) return "mechanism mismatch (a peer without CURVE keys)";
    return "protocol error " + std::to_string(value);
  }
  return "handshake failed (no detail, errno " + std::to_string(value) + ")";
}
}  // namespace

HandshakeWatch::HandshakeWatch(zmq::context_t& ctx, zmq::socket_t& watched, std::function<void(const std::string&)> log)
    : watched_(watched), pair_(ctx, zmq::socket_type::pair), log_(std::move(log)) {
  static std::atomic<int> counter{0};
  const std::string name = "inproc://fgmcal-handshake-watch-" + std::to_string(counter++);
  if (zmq_socket_monitor(watched_.handle(), name.c_str(),
                         ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL) != 0) {
    throw std::runtime_error("cannot monitor a CURVE socket: " + std::string(zmq_strerror(zmq_errno())));
  }
  pair_.set(zmq::sockopt::linger, 0);
  pair_.connect(name);
  thread_ = std::thread([this] { serve(); });
}

HandshakeWatch::~HandshakeWatch() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  zmq_socket_monitor(watched_.handle(), nullptr, 0);
}

void HandshakeWatch::serve() {
  while (!stop_) {
    zmq::pollitem_t item{pair_.handle(), 0, ZMQ_POLLIN, 0};
    try {
      if (zmq::poll(&item, 1, std::chrono::milliseconds(100)) == 0) continue;
      std::vector<zmq::message_t> ev;
      if (!zmq::recv_multipart(pair_, std::back_inserter(ev), zmq::recv_flags::dontwait) || ev.size() < 2 ||
          ev[0].size() < 6) {
        continue;
      }
      std::uint16_t event = 0;
      std::uint32_t value = 0;
      std::memcpy(&event, ev[0].data(), 2);
      std::memcpy(&value, static_cast<const char*>(ev[0].data()) + 2, 4);
      ++failed_;
      if (log_ && ten_a_minute(window_, logged_)) {
        log_("endpoint=" + ev[1].to_string() + " reason=\"" + handshake_failure(event, value) +
             "\" failed_total=" + std::to_string(failed_.load()));
      }
    } catch (const zmq::error_t& e) {
      if (e.num() == ETERM) return;
    }
  }
}

}  // namespace fgmcal::bus
