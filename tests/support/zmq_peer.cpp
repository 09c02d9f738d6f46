// A bus peer written against libzmq's C API directly (not through fgmcal::bus),
// as a ground station's sender or a centre's monitoring subscriber would be:
//   zmq-peer push ENDPOINT FILE [SERVER_PUBLIC CLIENT_PUBLIC CLIENT_SECRET]
//     sends FILE as tm.raw messages of 64 KiB (the bus's four frames);
//   zmq-peer sub ENDPOINT TOPIC SECONDS [SERVER_PUBLIC CLIENT_PUBLIC CLIENT_SECRET]
//     waits up to SECONDS for one message of TOPIC; prints "received N".
// Keys are Z85 strings; without them the peer uses no security at all.
#include <zmq.h>

#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

namespace {
void keys(void* s, int argc, char** argv, int at) {
  if (argc < at + 3) return;
  zmq_setsockopt(s, ZMQ_CURVE_SERVERKEY, argv[at], 40);
  zmq_setsockopt(s, ZMQ_CURVE_PUBLICKEY, argv[at + 1], 40);
  zmq_setsockopt(s, ZMQ_CURVE_SECRETKEY, argv[at + 2], 40);
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 4) {
    std::fprintf(stderr, "usage: zmq-peer push ENDPOINT FILE [keys] | sub ENDPOINT TOPIC SECONDS [keys]\n");
    return 2;
  }
  void* ctx = zmq_ctx_new();
  const std::string mode = argv[1];
  if (mode == "push") {
    void* s = zmq_socket(ctx, ZMQ_PUSH);
    keys(s, argc, argv, 4);
    int linger = 10000;  // what was accepted is delivered before the peer exits
    zmq_setsockopt(s, ZMQ_LINGER, &linger, sizeof linger);
    int immediate = 1;  // queue only to a peer whose handshake (and CURVE authentication) succeeded
    zmq_setsockopt(s, ZMQ_IMMEDIATE, &immediate, sizeof immediate);
    if (zmq_connect(s, argv[2]) != 0) return 1;
    std::ifstream in(argv[3], std::ios::binary);
    const std::vector<char> raw((std::istreambuf_iterator<char>(in)), {});
    const std::string topic = "tm.raw", schema = "fgmcal-bus/1";
    std::size_t sent = 0;
    // A PUSH socket without an accepted peer cannot send: wait at most 5 s for the first message.
    const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    for (std::size_t at = 0, seq = 1; at < raw.size(); ++seq) {
      const std::string header = "{\"producer\":\"ground-station\",\"sequence\":" + std::to_string(seq) +
                                 ",\"sample_time\":0.0,\"publish_utc\":\"2023-11-21T00:00:00.000Z\"}";
      const std::size_t n = std::min<std::size_t>(65536, raw.size() - at);
      if (zmq_send(s, topic.data(), topic.size(), ZMQ_SNDMORE | ZMQ_DONTWAIT) < 0) {
        if (sent == 0 && std::chrono::steady_clock::now() > give_up) break;
        zmq_pollitem_t item{s, 0, ZMQ_POLLOUT, 0};
        zmq_poll(&item, 1, 100);
        continue;  // not accepted (yet): the same chunk again
      }
      zmq_send(s, schema.data(), schema.size(), ZMQ_SNDMORE | ZMQ_DONTWAIT);  // the rest of a message goes with its first frame
      zmq_send(s, header.data(), header.size(), ZMQ_SNDMORE | ZMQ_DONTWAIT);
      zmq_send(s, raw.data() + at, n, ZMQ_DONTWAIT);
      ++sent;
      at += n;
    }
    std::printf("queued %zu messages\n", sent);
    zmq_close(s);
  } else if (mode == "sub" && argc >= 5) {
    void* s = zmq_socket(ctx, ZMQ_SUB);
    keys(s, argc, argv, 5);
    zmq_setsockopt(s, ZMQ_SUBSCRIBE, argv[3], std::strlen(argv[3]));
    if (zmq_connect(s, argv[2]) != 0) return 1;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(std::atoi(argv[4]));
    int received = 0;
    while (std::chrono::steady_clock::now() < deadline && received == 0) {
      zmq_pollitem_t item{s, 0, ZMQ_POLLIN, 0};
      if (zmq_poll(&item, 1, 200) <= 0) continue;
      zmq_msg_t m;
      zmq_msg_init(&m);
      while (zmq_msg_recv(&m, s, 0) >= 0 && zmq_msg_more(&m)) {
      }
      zmq_msg_close(&m);
      ++received;
    }
    std::printf("received %d\n", received);
    int linger = 0;
    zmq_setsockopt(s, ZMQ_LINGER, &linger, sizeof linger);
    zmq_close(s);
  } else {
    return 2;
  }
  zmq_ctx_term(ctx);
  return 0;
}
