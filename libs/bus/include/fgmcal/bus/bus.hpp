// The message bus between the pipeline services, over ZeroMQ (cppzmq).
//
// One schema, defined here only. Every message has four frames:
//   [topic] [schema+version] [header] [payload]
// so that SUB sockets filter on the topic before anything is decoded. The
// schema frame is "fgmcal-bus/<version>"; a reader rejects (and counts) a
// message whose schema or version it does not understand. The header is
// JSON: producer, sequence number, sample time (TAI seconds since 1958 of the
// data the message is about), publish time (UTC ISO-8601). The payload is
// topic-specific: raw CCSDS packets (ICD §3) for telemetry, JSON of a
// payload struct of payloads.hpp for notifications.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "fgmcal/bus/curve.hpp"
#include "fgmcal/bus/payloads.hpp"

namespace fgmcal::bus {

inline constexpr int kVersion = 1;

/// Resource bounds. A message's payload is at most kMaxPayloadOctets (larger
/// payloads are refused by send(); packets are published in chunks of at most
/// that size); a subscriber drops the connection of a peer that sends more than
/// kMaxMessageOctets in one frame. Queues hold at most kQueueMessages messages
/// per peer, so a queue never holds more than kQueueMessages × kMaxMessageOctets.
inline constexpr std::size_t kMaxPayloadOctets = 256 * 1024;
inline constexpr std::int64_t kMaxMessageOctets = 512 * 1024;
inline constexpr int kQueueMessages = 1024;
inline constexpr const char* kSchemaPrefix = "fgmcal-bus/";

struct Header {
  std::string producer;
  std::uint64_t sequence = 0;
  double sample_time = 0.0;  //!< [s] TAI since 1958 of the data concerned (0: none)
  std::string publish_utc;
};

struct Message {
  std::string topic;
  Header header;
  std::vector<std::uint8_t> payload;
  [[nodiscard]] nlohmann::json json() const;  ///< payload parsed as JSON
  /// The payload as the struct of its topic; throws PayloadError naming the topic and key.
  template <class T>
  [[nodiscard]] T as() const {
    if (topic != T::topic) throw PayloadError("message of topic '" + topic + "' read as '" + T::topic + "'");
    try {
      return from_json<T>(json());
    } catch (const nlohmann::json::exception& e) {
      throw PayloadError(topic + ": payload is not JSON: " + e.what());
    }
  }
};

/// Frames of a message, and back. decode() returns nullopt for a message of
/// another schema or version, or with a malformed header (the reason in `why`).
std::vector<zmq::message_t> encode(const Message& m);
std::optional<Message> decode(std::vector<zmq::message_t>& frames, std::string* why = nullptr);

/// Any thread may publish: a lock serialises every use of the socket (libzmq lets a socket
/// pass from thread to thread across a full memory barrier, which the lock provides).
class Publisher {
 public:
  /// Binds a PUB socket (tcp://127.0.0.1:port, ipc://path or inproc://name;
  /// tcp://127.0.0.1:* picks a free port, see endpoint()). A tcp endpoint that is
  /// not loopback is a CURVE server with `curve`'s key pair (required then).
  Publisher(zmq::context_t& ctx, const std::string& endpoint, std::string producer, const Curve* curve = nullptr);
  /// The bound endpoint (with the port chosen for a wildcard).
  [[nodiscard]] std::string endpoint() const {
    std::lock_guard lock(mutex_);
    return socket_.get(zmq::sockopt::last_endpoint);
  }
  void send(const std::string& topic, const std::vector<std::uint8_t>& payload, double sample_time = 0.0);
  void send_json(const std::string& topic, const nlohmann::json& payload, double sample_time = 0.0);
  /// A notification: the payload struct's topic and fields.
  template <class T>
  void publish(const T& payload, double sample_time = 0.0) {
    send_json(T::topic, to_json(payload), sample_time);
  }
  [[nodiscard]] std::uint64_t sent() const {
    std::lock_guard lock(mutex_);
    return sequence_;
  }
  /// Failed CURVE handshakes on this publisher since it was made (0 without CURVE).
  [[nodiscard]] std::uint64_t handshakes_failed() const;
  /// Concatenated CCSDS packets of any length, as tm.packets messages of at most
  /// kMaxPayloadOctets each, cut at packet boundaries.
  void send_packets(const std::vector<std::uint8_t>& packets, double sample_time);

 private:
  mutable std::mutex mutex_;  // guards socket_ and sequence_
  zmq::socket_t socket_;
  std::unique_ptr<HandshakeWatch> watch_;  // a CURVE server's failed handshakes (destroyed before socket_)
  std::string producer_;
  std::uint64_t sequence_ = 0;
};

struct SubscriberStats {
  std::uint64_t received = 0;
  std::uint64_t rejected = 0;       ///< wrong schema/version or malformed (each logged, rate-limited, by the caller's log)
  std::uint64_t sequence_gaps = 0;  ///< per producer: messages lost in transit (PUB/SUB drops)
};

class Subscriber {
 public:
  /// Connects a SUB socket to each endpoint and subscribes to the topic prefixes; a
  /// tcp endpoint that is not loopback is reached as a CURVE client with `curve`.
  Subscriber(zmq::context_t& ctx, const std::vector<std::string>& endpoints, const std::vector<std::string>& topics,
             const Curve* curve = nullptr);
  /// Next message, waiting at most `timeout`; nullopt on time-out. Rejected messages are counted and skipped.
  std::optional<Message> receive(std::chrono::milliseconds timeout);
  [[nodiscard]] const SubscriberStats& stats() const { return stats_; }
  zmq::socket_t& socket() { return socket_; }
  /// Called with the reason of every message rejected (to log it).
  void on_reject(std::function<void(const std::string&)> f) { on_reject_ = std::move(f); }

 private:
  zmq::socket_t socket_;
  SubscriberStats stats_;
  std::map<std::string, std::uint64_t> last_sequence_;
  std::function<void(const std::string&)> on_reject_;
};

}  // namespace fgmcal::bus
