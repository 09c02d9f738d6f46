// CCSDS Space Packets of the spacecraft telemetry, exactly as ICD §3.
//
// Each packet: 6-octet primary header (version 0, type 0 = telemetry,
// secondary-header flag 1, 11-bit APID; sequence flags 0b11 and a 14-bit
// count per APID; data length = data-field octets − 1), a secondary header
// with the CUC time (4 + 2 octets), the payload format version (1) and a
// spare octet (0), the payload of the APID, and a CRC-16/CCITT-FALSE over
// every preceding octet. All fields big-endian, reals IEEE-754.
//
// This header is the one definition of the packet formats: the encoder, the
// decoder, the simulator and the services all use it.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string_view>
#include <variant>
#include <vector>

#include "fgmcal/core/time.hpp"

namespace fgmcal::telemetry {

enum class Apid : std::uint16_t {
  fgm = 0x110,
  cdsm = 0x111,
  asc = 0x112,
  gps = 0x113,
  vfm = 0x114,
  hk = 0x120,
};
inline constexpr std::array<Apid, 6> kAllApids{Apid::fgm, Apid::cdsm, Apid::asc, Apid::gps, Apid::vfm, Apid::hk};

std::string_view apid_name(Apid a);  ///< "FGM", "CDSM", "ASC", "GPS", "VFM", "HK"
std::optional<Apid> apid_from_code(std::uint16_t code);
std::optional<Apid> apid_from_name(std::string_view name);
int apid_index(Apid a);  ///< 0..5 in the order of kAllApids

inline constexpr std::uint8_t kPayloadFormatVersion = 1;
inline constexpr std::size_t kPrimaryHeaderOctets = 6;
inline constexpr std::size_t kHeaderOctets = 14;  ///< primary + CUC + version + spare
inline constexpr std::size_t kCrcOctets = 2;
inline constexpr std::uint16_t kSequenceModulo = 16384;

/// Status word: bit 0 set = sample valid; other bits are instrument flags, preserved.
inline constexpr std::uint16_t kStatusValid = 0x0001;

/// FGM sample: raw sensor axes at nominal scale, uncalibrated.
struct FgmPayload {
  std::array<double, 3> f_raw_nT{};  //!< [nT] sensor output, raw axes
  float t_sensor_degC = 0.0f;        //!< [°C]
  float t_electronics_degC = 0.0f;   //!< [°C]
  std::uint16_t status = kStatusValid;
};
/// CDSM scalar magnetometer: field magnitude.
struct CdsmPayload {
  double f_nT = 0.0;  //!< [nT]
  std::uint16_t status = kStatusValid;
};
/// ASC star tracker: quaternion CRF → ASC, scalar first (ICD §2).
struct AscPayload {
  std::array<double, 4> q_crf_to_asc{1.0, 0.0, 0.0, 0.0};
  std::uint16_t status = kStatusValid;
};
/// GPS: position and velocity in ITRF.
struct GpsPayload {
  std::array<double, 3> r_itrf_m{};    //!< [m]
  std::array<double, 3> v_itrf_m_s{};  //!< [m/s]
  std::uint16_t status = kStatusValid;
};
/// VFM: calibrated field in the VFM frame.
struct VfmPayload {
  std::array<double, 3> b_vfm_nT{};  //!< [nT]
  std::uint16_t status = kStatusValid;
};
/// Housekeeping currents and magnetorquer dipoles.
struct HkPayload {
  float solar_array_current_A = 0.0f;          //!< [A]
  float battery_current_A = 0.0f;              //!< [A]
  std::array<float, 3> mtq_dipole_Am2{};       //!< [A·m²] x, y, z
  std::uint16_t status = kStatusValid;
};

using Payload = std::variant<FgmPayload, CdsmPayload, AscPayload, GpsPayload, VfmPayload, HkPayload>;

/// Payload octets per APID (ICD §3 table).
std::size_t payload_octets(Apid a);
/// Total packet octets per APID.
inline std::size_t packet_octets(Apid a) { return kHeaderOctets + payload_octets(a) + kCrcOctets; }

struct Packet {
  Apid apid = Apid::fgm;
  std::uint16_t sequence_count = 0;  ///< 14 bits
  time::Cuc time;                    ///< time of validity (TAI)
  Payload payload;

  [[nodiscard]] std::uint16_t status() const;
  /// True when a payload real is NaN or infinite.
  [[nodiscard]] bool has_non_finite() const;
};

/// The APID a payload belongs to.
Apid apid_of(const Payload& p);

/// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor.
std::uint16_t crc16_ccitt_false(std::span<const std::uint8_t> data);

/// Appends the encoded packet to `out`.
void encode(const Packet& p, std::vector<std::uint8_t>& out);
std::vector<std::uint8_t> encode(const Packet& p);

/// Why a byte sequence is not an acceptable packet.
enum class DecodeStatus {
  ok,
  truncated,  ///< fewer octets than the header or the declared length
  header,     ///< version/type/secondary-header flag/sequence flags not as ICD §3
  apid,       ///< CRC valid, APID unknown
  length,     ///< CRC valid, data length not that of the APID
  crc,        ///< CRC mismatch
  version,    ///< CRC valid, payload format version (or spare) not as ICD §3
  time,       ///< (the stream reader's verdict) CRC valid, time tag implausible
};
std::string_view status_name(DecodeStatus s);

struct DecodeResult {
  DecodeStatus status = DecodeStatus::truncated;
  std::size_t octets = 0;  ///< packet length from the header (when the header could be read)
};

/// Decodes one packet at the start of `data` (CRC, length, version and APID checked).
DecodeResult decode(std::span<const std::uint8_t> data, Packet& out);

/// The identity of a packet for duplicate checks: APID and time tag in one number.
inline std::uint64_t packet_key(Apid a, const time::Cuc& t) {
  return (static_cast<std::uint64_t>(apid_index(a)) << 48) | (static_cast<std::uint64_t>(t.coarse) << 16) | t.fine;
}
/// The content of an encoded packet for duplicate checks: a 32-bit hash of its payload octets
/// (between the secondary header and the CRC; the sequence count is not content).
std::uint32_t payload_hash(std::span<const std::uint8_t> packet);

}  // namespace fgmcal::telemetry
