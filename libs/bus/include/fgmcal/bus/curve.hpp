// Authentication of the bus with ZeroMQ's CURVE (libzmq, built with libsodium
// in Debian). Loopback tcp, ipc and inproc stay unauthenticated, as the bus
// of one host; any other tcp endpoint needs CURVE:
//  * a binding socket is a CURVE server with this host's key pair;
//  * a ZAP handler (one per ZeroMQ context) admits only the clients whose
//    public keys are listed, and logs every refusal;
//  * a connecting socket is a CURVE client with its own key pair and the
//    server's public key.
// Key files: NAME.key holds the public key, NAME.key_secret both (mode 0600),
// Z85-encoded, as written by `fgmcal keygen DIR`.
#pragma once

#include <atomic>
#include <chrono>
#include <functional>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

namespace fgmcal::bus {

struct KeyPair {
  std::string public_z85, secret_z85;  ///< 40 characters each
};

KeyPair generate_key_pair();
/// Writes DIR/NAME.key and DIR/NAME.key_secret (0600); returns their paths. Either file
/// existing already is an error (std::runtime_error naming it) unless `overwrite`: a pair
/// replaced by mistake locks out every peer that admitted the old public key.
std::pair<std::string, std::string> write_key_pair(const std::string& dir, const std::string& name, const KeyPair& k,
                                                   bool overwrite = false);
/// Reads a key pair from a NAME.key_secret file; throws naming the file and what is wrong.
KeyPair read_key_pair(const std::string& secret_file);
/// Reads the public key of a NAME.key (or NAME.key_secret) file.
std::string read_public_key(const std::string& file);

/// The keys of one process: its key pair (as server for what it binds, as client
/// for what it connects to) and the public key of the servers it connects to.
struct Curve {
  KeyPair own;
  std::string server_public;
};

/// ipc://, inproc:// and tcp:// whose every address (source and destination) is loopback:
/// no authentication needed (fgmcal::endpoint::is_local, the one rule).
bool is_local_endpoint(const std::string& endpoint);

/// Makes `s` a CURVE server (before bind): ZAP domain "fgmcal".
void make_curve_server(zmq::socket_t& s, const KeyPair& server);
/// Makes `s` a CURVE client of the server with public key `server_public` (before connect).
void make_curve_client(zmq::socket_t& s, const KeyPair& client, const std::string& server_public);

/// The ZAP handler of a context: admits CURVE clients with a listed public key.
class Authenticator {
 public:
  Authenticator(zmq::context_t& ctx, std::vector<std::string> allowed_public_z85,
                std::function<void(const std::string&)> log_refusal);
  ~Authenticator();
  Authenticator(const Authenticator&) = delete;
  Authenticator& operator=(const Authenticator&) = delete;
  [[nodiscard]] std::uint64_t admitted() const { return admitted_; }
  [[nodiscard]] std::uint64_t refused() const { return refused_; }

 private:
  void serve();
  zmq::socket_t socket_;
  std::vector<std::string> allowed_;
  std::function<void(const std::string&)> log_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> admitted_{0}, refused_{0};
  std::chrono::steady_clock::time_point window_{};  // rate limit of the refusal log (handler thread only)
  int logged_ = 0;
  std::thread thread_;
};

/// The handshakes that fail on a CURVE server socket before the ZAP handler sees them: a
/// peer without keys (the NULL mechanism against CURVE) or speaking another protocol. A
/// socket monitor read on a thread of its own; each failure counted, logged at most 10 times
/// a minute with the total. Destroy it before the socket it watches.
class HandshakeWatch {
 public:
  HandshakeWatch(zmq::context_t& ctx, zmq::socket_t& watched, std::function<void(const std::string&)> log);
  ~HandshakeWatch();
  HandshakeWatch(const HandshakeWatch&) = delete;
  HandshakeWatch& operator=(const HandshakeWatch&) = delete;
  [[nodiscard]] std::uint64_t failed() const { return failed_; }

 private:
  void serve();
  zmq::socket_t& watched_;
  zmq::socket_t pair_;
  std::function<void(const std::string&)> log_;
  std::atomic<bool> stop_{false};
  std::atomic<std::uint64_t> failed_{0};
  std::chrono::steady_clock::time_point window_{};
  int logged_ = 0;
  std::thread thread_;
};

}  // namespace fgmcal::bus
