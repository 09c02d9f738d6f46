// The bus framing over ZeroMQ: encode/decode of the four frames, the publisher
// and the subscriber with reject and loss counts (see bus.hpp).
#include "fgmcal/bus/bus.hpp"

#include <algorithm>
#include <cerrno>
#include <stdexcept>
#include <map>
#include <spdlog/spdlog.h>
#include <zmq_addon.hpp>

#include "fgmcal/core/time.hpp"

namespace fgmcal::bus {

nlohmann::json Message::json() const { return nlohmann::json::parse(payload.begin(), payload.end()); }

std::vector<zmq::message_t> encode(const Message& m) {
  std::vector<zmq::message_t> f;
  f.emplace_back(m.topic.data(), m.topic.size());
  const std::string schema = kSchemaPrefix + std::to_string(kVersion);
  f.emplace_back(schema.data(), schema.size());
  const std::string header = nlohmann::json{{"producer", m.header.producer},
                                            {"sequence", m.header.sequence},
                                            {"sample_time", m.header.sample_time},
                                            {"publish_utc", m.header.publish_utc}}
                                 .dump();
  f.emplace_back(header.data(), header.size());
  f.emplace_back(m.payload.data(), m.payload.size());
  return f;
}

std::optional<Message> decode(std::vector<zmq::message_t>& f, std::string* why) {
  auto fail = [&](const std::string& w) -> std::optional<Message> {
    if (why) *why = w;
    return std::nullopt;
  };
  if (f.size() != 4) return fail("expected 4 frames, got " + std::to_string(f.size()));
  const std::string schema = f[1].to_string();
  if (schema != kSchemaPrefix + std::to_string(kVersion)) return fail("schema '" + schema + "' not understood");
  Message m;
  m.topic = f[0].to_string();
  try {
    const auto h = nlohmann::json::parse(f[2].to_string());
    m.header.producer = h.at("producer").get<std::string>();
    m.header.sequence = h.at("sequence").get<std::uint64_t>();
    m.header.sample_time = h.at("sample_time").get<double>();
    m.header.publish_utc = h.at("publish_utc").get<std::string>();
  } catch (const nlohmann::json::exception& e) {
    return fail(std::string("malformed header: ") + e.what());
  }
  const auto* p = static_cast<const std::uint8_t*>(f[3].data());
  m.payload.assign(p, p + f[3].size());
  return m;
}

namespace {
// A socket that binds to or connects to a non-local endpoint needs CURVE keys.
void require_curve(const std::string& endpoint, const Curve* curve) {
  if (!is_local_endpoint(endpoint) && !curve) {
    throw std::invalid_argument("bus endpoint " + endpoint + " is not on this host: it needs CURVE keys (security.key)");
  }
}
}  // namespace

Publisher::Publisher(zmq::context_t& ctx, const std::string& endpoint, std::string producer, const Curve* curve)
    : socket_(ctx, zmq::socket_type::pub), producer_(std::move(producer)) {
  require_curve(endpoint, curve);
  if (!is_local_endpoint(endpoint)) {
    make_curve_server(socket_, curve->own);
    watch_ = std::make_unique<HandshakeWatch>(ctx, socket_, [p = producer_](const std::string& what) {
      spdlog::warn("event=curve_unauthenticated service={} {}", p, what);
    });
  }
  socket_.set(zmq::sockopt::sndhwm, kQueueMessages);  // beyond it PUB drops: consumers catch up from the store
  socket_.set(zmq::sockopt::linger, 1000);
  socket_.bind(endpoint);
}

void Publisher::send(const std::string& t, const std::vector<std::uint8_t>& payload, double sample_time) {
  if (payload.size() > kMaxPayloadOctets) {
    throw std::length_error("bus: a " + t + " payload of " + std::to_string(payload.size()) + " octets exceeds the limit of " +
                            std::to_string(kMaxPayloadOctets));
  }
  Message m;
  m.topic = t;
  m.payload = payload;
  std::lock_guard lock(mutex_);
  m.header = {producer_, ++sequence_, sample_time, time::now_utc()};
  auto frames = encode(m);
  zmq::send_multipart(socket_, frames);
}

std::uint64_t Publisher::handshakes_failed() const { return watch_ ? watch_->failed() : 0; }

void Publisher::send_packets(const std::vector<std::uint8_t>& b, double sample_time) {
  std::size_t from = 0, at = 0;
  while (at < b.size()) {
    // Each packet's length is in its primary header: data length + 7 octets (ICD §3).
    const std::size_t len = at + 6 <= b.size() ? static_cast<std::size_t>((b[at + 4] << 8) | b[at + 5]) + 7 : b.size() - at;
    if (at + len - from > kMaxPayloadOctets && at > from) {
      send(topic::packets, std::vector<std::uint8_t>(b.begin() + static_cast<std::ptrdiff_t>(from), b.begin() + static_cast<std::ptrdiff_t>(at)), sample_time);
      from = at;
    }
    at = std::min(b.size(), at + len);
  }
  if (at > from) send(topic::packets, std::vector<std::uint8_t>(b.begin() + static_cast<std::ptrdiff_t>(from), b.end()), sample_time);
}

void Publisher::send_json(const std::string& t, const nlohmann::json& payload, double sample_time) {
  const std::string s = payload.dump();
  send(t, std::vector<std::uint8_t>(s.begin(), s.end()), sample_time);
}

Subscriber::Subscriber(zmq::context_t& ctx, const std::vector<std::string>& endpoints, const std::vector<std::string>& topics,
                       const Curve* curve)
    : socket_(ctx, zmq::socket_type::sub) {
  // CURVE is a property of the socket: its endpoints are all on this host, or all reached with CURVE.
  const auto remote = std::count_if(endpoints.begin(), endpoints.end(), [](const auto& e) { return !is_local_endpoint(e); });
  if (remote > 0) {
    if (static_cast<std::size_t>(remote) != endpoints.size()) {
      throw std::invalid_argument("bus: a subscriber's endpoints must be all on this host or all remote (CURVE)");
    }
    require_curve(endpoints.front(), curve);
    make_curve_client(socket_, curve->own, curve->server_public);
  }
  socket_.set(zmq::sockopt::rcvhwm, kQueueMessages);
  socket_.set(zmq::sockopt::maxmsgsize, kMaxMessageOctets);
  for (const auto& t : topics) socket_.set(zmq::sockopt::subscribe, t);
  for (const auto& e : endpoints) socket_.connect(e);
}

std::optional<Message> Subscriber::receive(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    try {
      if (zmq::poll(&item, 1, std::max(left, std::chrono::milliseconds(0))) == 0) return std::nullopt;
    } catch (const zmq::error_t& e) {
      if (e.num() == EINTR) return std::nullopt;  // a signal (e.g. SIGTERM): let the caller look at its flags
      throw;
    }
    std::vector<zmq::message_t> frames;
    if (!zmq::recv_multipart(socket_, std::back_inserter(frames), zmq::recv_flags::dontwait)) continue;
    std::string why;
    auto m = decode(frames, &why);
    if (!m) {
      ++stats_.rejected;
      if (on_reject_) on_reject_(why);
      continue;
    }
    ++stats_.received;
    auto it = last_sequence_.find(m->header.producer);
    if (it != last_sequence_.end() && m->header.sequence > it->second + 1) {
      stats_.sequence_gaps += m->header.sequence - it->second - 1;
    }
    last_sequence_[m->header.producer] = m->header.sequence;
    return m;
  }
}

}  // namespace fgmcal::bus
