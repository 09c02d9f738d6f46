// CCSDS packets of ICD §3: encoding, decoding and the CRC.
#include "fgmcal/telemetry/packets.hpp"

#include <bit>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace fgmcal::telemetry {
namespace {

// Byte-wise table of the CRC polynomial 0x1021 (MSB first).
constexpr std::array<std::uint16_t, 256> make_crc_table() {
  std::array<std::uint16_t, 256> t{};
  for (int i = 0; i < 256; ++i) {
    std::uint16_t c = static_cast<std::uint16_t>(i << 8);
    for (int k = 0; k < 8; ++k) c = (c & 0x8000) ? static_cast<std::uint16_t>((c << 1) ^ 0x1021) : static_cast<std::uint16_t>(c << 1);
    t[i] = c;
  }
  return t;
}
constexpr auto kCrcTable = make_crc_table();

// Slicing-by-8: kSlices[k][b] is the CRC contribution of octet b followed by
// k zero octets, so that eight octets fold into the CRC with eight lookups
// and no serial dependency between them.
constexpr std::array<std::array<std::uint16_t, 256>, 8> make_slices() {
  std::array<std::array<std::uint16_t, 256>, 8> t{};
  t[0] = kCrcTable;
  for (int k = 1; k < 8; ++k)
    for (int i = 0; i < 256; ++i) {
      const std::uint16_t prev = t[k - 1][i];
      t[k][i] = static_cast<std::uint16_t>((prev << 8) ^ kCrcTable[(prev >> 8) & 0xFF]);
    }
  return t;
}
constexpr auto kSlices = make_slices();

// Big-endian writers and readers.
// Big-endian stores at a cursor into a packet sized beforehand (one resize a packet, no
// growth checks per octet); each returns the cursor past what it wrote.
std::uint8_t* put16(std::uint8_t* o, std::uint16_t v) {
  o[0] = static_cast<std::uint8_t>(v >> 8);
  o[1] = static_cast<std::uint8_t>(v);
  return o + 2;
}
std::uint8_t* put32(std::uint8_t* o, std::uint32_t v) {
  v = __builtin_bswap32(v);
  std::memcpy(o, &v, 4);
  return o + 4;
}
std::uint8_t* put64(std::uint8_t* o, std::uint64_t v) {
  v = __builtin_bswap64(v);
  std::memcpy(o, &v, 8);
  return o + 8;
}
std::uint8_t* putf64(std::uint8_t* o, double v) { return put64(o, std::bit_cast<std::uint64_t>(v)); }
std::uint8_t* putf32(std::uint8_t* o, float v) { return put32(o, std::bit_cast<std::uint32_t>(v)); }

std::uint16_t get16(const std::uint8_t* p) { return static_cast<std::uint16_t>((p[0] << 8) | p[1]); }
std::uint32_t get32(const std::uint8_t* p) {
  return (std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) | (std::uint32_t{p[2]} << 8) | p[3];
}
std::uint64_t get64(const std::uint8_t* p) { return (std::uint64_t{get32(p)} << 32) | get32(p + 4); }
double getf64(const std::uint8_t* p) { return std::bit_cast<double>(get64(p)); }
float getf32(const std::uint8_t* p) { return std::bit_cast<float>(get32(p)); }

}  // namespace

std::string_view apid_name(Apid a) {
  switch (a) {
    case Apid::fgm: return "FGM";
    case Apid::cdsm: return "CDSM";
    case Apid::asc: return "ASC";
    case Apid::gps: return "GPS";
    case Apid::vfm: return "VFM";
    case Apid::hk: return "HK";
  }
  return "?";
}

std::optional<Apid> apid_from_code(std::uint16_t code) {
  for (Apid a : kAllApids)
    if (static_cast<std::uint16_t>(a) == code) return a;
  return std::nullopt;
}

std::optional<Apid> apid_from_name(std::string_view name) {
  for (Apid a : kAllApids)
    if (apid_name(a) == name) return a;
  return std::nullopt;
}

int apid_index(Apid a) {
  for (int i = 0; i < static_cast<int>(kAllApids.size()); ++i)
    if (kAllApids[i] == a) return i;
  return -1;
}

std::size_t payload_octets(Apid a) {
  switch (a) {
    case Apid::fgm: return 3 * 8 + 2 * 4 + 2;  // 34
    case Apid::cdsm: return 8 + 2;             // 10
    case Apid::asc: return 4 * 8 + 2;          // 34
    case Apid::gps: return 6 * 8 + 2;          // 50
    case Apid::vfm: return 3 * 8 + 2;          // 26
    case Apid::hk: return 5 * 4 + 2;           // 22
  }
  return 0;
}

Apid apid_of(const Payload& p) {
  static constexpr Apid order[] = {Apid::fgm, Apid::cdsm, Apid::asc, Apid::gps, Apid::vfm, Apid::hk};
  return order[p.index()];
}

std::uint16_t Packet::status() const {
  return std::visit([](const auto& v) { return v.status; }, payload);
}

bool Packet::has_non_finite() const {
  return std::visit(
      [](const auto& v) {
        using T = std::decay_t<decltype(v)>;
        auto bad = [](double x) { return !std::isfinite(x); };
        if constexpr (std::is_same_v<T, FgmPayload>) {
          return bad(v.f_raw_nT[0]) || bad(v.f_raw_nT[1]) || bad(v.f_raw_nT[2]) || bad(v.t_sensor_degC) ||
                 bad(v.t_electronics_degC);
        } else if constexpr (std::is_same_v<T, CdsmPayload>) {
          return bad(v.f_nT);
        } else if constexpr (std::is_same_v<T, AscPayload>) {
          return bad(v.q_crf_to_asc[0]) || bad(v.q_crf_to_asc[1]) || bad(v.q_crf_to_asc[2]) || bad(v.q_crf_to_asc[3]);
        } else if constexpr (std::is_same_v<T, GpsPayload>) {
          for (int i = 0; i < 3; ++i)
            if (bad(v.r_itrf_m[i]) || bad(v.v_itrf_m_s[i])) return true;
          return false;
        } else if constexpr (std::is_same_v<T, VfmPayload>) {
          return bad(v.b_vfm_nT[0]) || bad(v.b_vfm_nT[1]) || bad(v.b_vfm_nT[2]);
        } else {
          return bad(v.solar_array_current_A) || bad(v.battery_current_A) || bad(v.mtq_dipole_Am2[0]) ||
                 bad(v.mtq_dipole_Am2[1]) || bad(v.mtq_dipole_Am2[2]);
        }
      },
      payload);
}

std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> data) {
  std::uint16_t c = 0xFFFF;
  const std::uint8_t* p = data.data();
  std::size_t n = data.size();
  while (n >= 8) {
    // The CRC register meets the first two octets; the other six enter by their own tables.
    const std::uint16_t x = static_cast<std::uint16_t>(c ^ ((p[0] << 8) | p[1]));
    c = static_cast<std::uint16_t>(kSlices[7][x >> 8] ^ kSlices[6][x & 0xFF] ^ kSlices[5][p[2]] ^ kSlices[4][p[3]] ^
                                   kSlices[3][p[4]] ^ kSlices[2][p[5]] ^ kSlices[1][p[6]] ^ kSlices[0][p[7]]);
    p += 8;
    n -= 8;
  }
  for (; n > 0; --n, ++p) c = static_cast<std::uint16_t>((c << 8) ^ kCrcTable[((c >> 8) ^ *p) & 0xFF]);
  return c;
}

void encode(const Packet& p, std::vector<std::uint8_t>& out) {
  const Apid apid = apid_of(p.payload);
  if (apid != p.apid) throw std::invalid_argument("packet APID does not match its payload");
  const std::size_t start = out.size();
  const std::size_t total = packet_octets(apid);
  out.resize(start + total);
  std::uint8_t* o = out.data() + start;
  // version 0 (3 bits), type 0, secondary header flag 1, APID (11 bits)
  o = put16(o, static_cast<std::uint16_t>(0x0800 | (static_cast<std::uint16_t>(apid) & 0x7FF)));
  o = put16(o, static_cast<std::uint16_t>(0xC000 | (p.sequence_count & 0x3FFF)));
  o = put16(o, static_cast<std::uint16_t>(total - kPrimaryHeaderOctets - 1));
  o = put32(o, p.time.coarse);
  o = put16(o, p.time.fine);
  *o++ = kPayloadFormatVersion;
  *o++ = 0;
  std::visit(
      [&](const auto& v) {
        using T = std::decay_t<decltype(v)>;
        if constexpr (std::is_same_v<T, FgmPayload>) {
          for (double x : v.f_raw_nT) o = putf64(o, x);
          o = putf32(o, v.t_sensor_degC);
          o = putf32(o, v.t_electronics_degC);
        } else if constexpr (std::is_same_v<T, CdsmPayload>) {
          o = putf64(o, v.f_nT);
        } else if constexpr (std::is_same_v<T, AscPayload>) {
          for (double x : v.q_crf_to_asc) o = putf64(o, x);
        } else if constexpr (std::is_same_v<T, GpsPayload>) {
          for (double x : v.r_itrf_m) o = putf64(o, x);
          for (double x : v.v_itrf_m_s) o = putf64(o, x);
        } else if constexpr (std::is_same_v<T, VfmPayload>) {
          for (double x : v.b_vfm_nT) o = putf64(o, x);
        } else {
          o = putf32(o, v.solar_array_current_A);
          o = putf32(o, v.battery_current_A);
          for (float x : v.mtq_dipole_Am2) o = putf32(o, x);
        }
        o = put16(o, v.status);
      },
      p.payload);
  if (o != out.data() + start + total - kCrcOctets) throw std::logic_error("packet encoding does not fill its ICD §3 length");
  put16(o, crc16_ccitt_false(std::span(out.data() + start, total - kCrcOctets)));
}

std::vector<std::uint8_t> encode(const Packet& p) {
  std::vector<std::uint8_t> v;
  encode(p, v);
  return v;
}

std::string_view status_name(DecodeStatus s) {
  switch (s) {
    case DecodeStatus::ok: return "ok";
    case DecodeStatus::truncated: return "truncated";
    case DecodeStatus::header: return "header";
    case DecodeStatus::apid: return "apid";
    case DecodeStatus::length: return "length";
    case DecodeStatus::crc: return "crc";
    case DecodeStatus::version: return "version";
    case DecodeStatus::time: return "time";
  }
  return "?";
}

DecodeResult decode(std::span<const std::uint8_t> data, Packet& out) {
  if (data.size() < kPrimaryHeaderOctets) return {DecodeStatus::truncated, 0};
  const std::uint8_t* b = data.data();
  const std::uint16_t w0 = get16(b), w1 = get16(b + 2), len = get16(b + 4);
  const std::size_t total = static_cast<std::size_t>(len) + 7;
  // version 0, type 0 (telemetry), secondary header present, sequence flags 0b11
  if ((w0 & 0xF800) != 0x0800 || (w1 & 0xC000) != 0xC000 || total < kHeaderOctets + kCrcOctets) {
    return {DecodeStatus::header, total};
  }
  if (data.size() < total) return {DecodeStatus::truncated, total};
  const std::uint16_t crc = get16(b + total - 2);
  if (crc16_ccitt_false(data.first(total - 2)) != crc) return {DecodeStatus::crc, total};
  const auto apid = apid_from_code(w0 & 0x7FF);
  if (!apid) return {DecodeStatus::apid, total};
  if (total != packet_octets(*apid)) return {DecodeStatus::length, total};
  if (b[12] != kPayloadFormatVersion || b[13] != 0) return {DecodeStatus::version, total};

  out.apid = *apid;
  out.sequence_count = w1 & 0x3FFF;
  out.time = {get32(b + 6), get16(b + 10)};
  const std::uint8_t* q = b + kHeaderOctets;
  // Each payload is written in place (no temporary copied in: the copy stalls on its own stores).
  switch (*apid) {
    case Apid::fgm: {
      auto& v = out.payload.emplace<FgmPayload>();
      for (int i = 0; i < 3; ++i) v.f_raw_nT[i] = getf64(q + 8 * i);
      v.t_sensor_degC = getf32(q + 24);
      v.t_electronics_degC = getf32(q + 28);
      v.status = get16(q + 32);
      break;
    }
    case Apid::cdsm: {
      auto& v = out.payload.emplace<CdsmPayload>();
      v.f_nT = getf64(q);
      v.status = get16(q + 8);
      break;
    }
    case Apid::asc: {
      auto& v = out.payload.emplace<AscPayload>();
      for (int i = 0; i < 4; ++i) v.q_crf_to_asc[i] = getf64(q + 8 * i);
      v.status = get16(q + 32);
      break;
    }
    case Apid::gps: {
      auto& v = out.payload.emplace<GpsPayload>();
      for (int i = 0; i < 3; ++i) {
        v.r_itrf_m[i] = getf64(q + 8 * i);
        v.v_itrf_m_s[i] = getf64(q + 24 + 8 * i);
      }
      v.status = get16(q + 48);
      break;
    }
    case Apid::vfm: {
      auto& v = out.payload.emplace<VfmPayload>();
      for (int i = 0; i < 3; ++i) v.b_vfm_nT[i] = getf64(q + 8 * i);
      v.status = get16(q + 24);
      break;
    }
    case Apid::hk: {
      auto& v = out.payload.emplace<HkPayload>();
      v.solar_array_current_A = getf32(q);
      v.battery_current_A = getf32(q + 4);
      for (int i = 0; i < 3; ++i) v.mtq_dipole_Am2[i] = getf32(q + 8 + 4 * i);
      v.status = get16(q + 20);
      break;
    }
  }
  return {DecodeStatus::ok, total};
}

std::uint32_t payload_hash(std::span<const std::uint8_t> packet) {
  // Eight octets at a time, each word mixed by a multiply (a 64-bit multiplicative hash,
  // folded to 32 bits); the tail is zero-padded. Only equal payloads must hash equal.
  std::uint64_t h = 0x243F6A8885A308D3ull;
  if (packet.size() < kHeaderOctets + kCrcOctets) return static_cast<std::uint32_t>(h);
  const std::uint8_t* p = packet.data() + kHeaderOctets;
  std::size_t n = packet.size() - kHeaderOctets - kCrcOctets;
  auto mix = [&](std::uint64_t w) {
    h = (h ^ w) * 0x9E3779B97F4A7C15ull;
    h ^= h >> 29;
  };
  for (; n >= 8; n -= 8, p += 8) {
    std::uint64_t w;
    std::memcpy(&w, p, 8);
    mix(w);
  }
  if (n > 0) {
    std::uint64_t w = 0;
    std::memcpy(&w, p, n);
    mix(w ^ (static_cast<std::uint64_t>(n) << 56));
  }
  return static_cast<std::uint32_t>(h ^ (h >> 32));
}

}  // namespace fgmcal::telemetry
