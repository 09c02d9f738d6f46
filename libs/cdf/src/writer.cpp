// CDF version 3 writer (see writer.hpp). Record layouts from the CDF Internal
// Format Description; every offset field is 8 octets, every other integer 4,
// all big-endian. Values are in network encoding (declared in the CDR).
#include "fgmcal/cdf/writer.hpp"

#include <algorithm>
#include <bit>
#include <cstring>
#include <stdexcept>

#include "fgmcal/core/files.hpp"
#include "fgmcal/core/sha256.hpp"

namespace fgmcal::cdf {
namespace {

constexpr std::int32_t kCdr = 1, kGdr = 2, kAdr = 4, kAgrEdr = 5, kVxr = 6, kVvr = 7, kZvdr = 8, kAzEdr = 9;
constexpr std::int64_t kCdrSize = 56 + 256;   // fixed fields + copyright text
constexpr std::int64_t kGdrSize = 84;         // no rVariable dimensions
constexpr std::int64_t kAdrSize = 68 + 256;
constexpr std::int64_t kAedrBase = 56;
constexpr std::int64_t kZvdrBase = 88 + 256;  // + 8 per dimension (size and variance)
constexpr std::int64_t kVxrSize = 28 + 16;    // one entry
constexpr std::int64_t kVvrBase = 12;
constexpr std::size_t kNameLength = 256;

// A growing buffer of big-endian fields.
struct Out {
  std::vector<unsigned char> b;
  void i32(std::int32_t v) { be(static_cast<std::uint32_t>(v)); }
  void i64(std::int64_t v) {
    be(static_cast<std::uint32_t>(static_cast<std::uint64_t>(v) >> 32));
    be(static_cast<std::uint32_t>(static_cast<std::uint64_t>(v)));
  }
  void be(std::uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) b.push_back(static_cast<unsigned char>(v >> s));
  }
  void name(const std::string& s) {
    b.insert(b.end(), s.begin(), s.end());
    b.insert(b.end(), kNameLength - s.size(), 0);
  }
  void raw(const std::vector<unsigned char>& v) { b.insert(b.end(), v.begin(), v.end()); }
};

void check_name(const std::string& what, const std::string& n) {
  if (n.empty() || n.size() >= kNameLength) throw std::invalid_argument("CDF " + what + " name '" + n + "': 1 to 255 characters");
}

template <class T>
void put_be(unsigned char* p, T v) {
  std::uint64_t u = 0;
  std::memcpy(&u, &v, sizeof(T));
  for (std::size_t k = 0; k < sizeof(T); ++k) p[k] = static_cast<unsigned char>(u >> (8 * (sizeof(T) - 1 - k)));
}

template <class T>
Value encoded(Type t, const std::vector<T>& x) {
  Value v;
  v.type = t;
  v.elements = static_cast<std::int32_t>(x.size());
  v.bytes.resize(sizeof(T) * x.size());
  for (std::size_t k = 0; k < x.size(); ++k) put_be(v.bytes.data() + sizeof(T) * k, x[k]);
  return v;
}

}  // namespace

std::size_t element_size(Type t) {
  switch (t) {
    case Type::int4:
    case Type::uint4: return 4;
    case Type::double_:
    case Type::epoch: return 8;
    case Type::char_: return 1;
  }
  throw std::invalid_argument("unknown CDF type");
}

Value Value::text(const std::string& s) {
  Value v;
  v.type = Type::char_;
  v.bytes.assign(s.begin(), s.end());
  if (v.bytes.empty()) v.bytes.push_back(' ');  // an entry holds at least one element
  v.elements = static_cast<std::int32_t>(v.bytes.size());
  return v;
}

Value Value::real(Type t, const std::vector<double>& x) {
  if (t != Type::double_ && t != Type::epoch) throw std::invalid_argument("Value::real: CDF_DOUBLE or CDF_EPOCH");
  return encoded(t, x);
}

Value Value::uint4(const std::vector<std::uint32_t>& x) { return encoded(Type::uint4, x); }

Value Value::int4(const std::vector<std::int32_t>& x) { return encoded(Type::int4, x); }

double epoch_from_mjd2000(double mjd2000) {
  // 2000-01-01T00:00:00 is 730485 days after 0000-01-01 in CDF's proleptic calendar.
  return 63113904000000.0 + mjd2000 * 86400000.0;
}

std::size_t Writer::attr_index(const std::string& name, bool global) {
  for (std::size_t k = 0; k < attrs_.size(); ++k) {
    if (attrs_[k].name != name) continue;
    if (attrs_[k].global != global) throw std::invalid_argument("CDF attribute '" + name + "' is used with both scopes");
    return k;
  }
  check_name("attribute", name);
  attrs_.push_back({name, global, {}, {}});
  return attrs_.size() - 1;
}

void Writer::global(const std::string& name, std::vector<Value> entries) {
  Attr& a = attrs_[attr_index(name, true)];
  for (auto& e : entries) a.g_entries.push_back(std::move(e));
}

Writer::VarId Writer::variable(const std::string& name, Type type, std::vector<std::int32_t> dims,
                               std::int64_t records) {
  check_name("variable", name);
  for (const auto& v : vars_)
    if (v.name == name) throw std::invalid_argument("CDF variable '" + name + "' defined twice");
  if (records < 0 || records > INT32_MAX) throw std::invalid_argument("CDF variable '" + name + "': bad record count");
  for (auto d : dims)
    if (d <= 0) throw std::invalid_argument("CDF variable '" + name + "': dimension sizes must be positive");
  vars_.push_back({name, type, std::move(dims), records, nullptr, 1, true, {}});
  return vars_.size() - 1;
}

Writer::VarId Writer::text_variable(const std::string& name, const std::vector<std::string>& values) {
  if (values.empty()) throw std::invalid_argument("CDF text variable '" + name + "': no values");
  std::size_t len = 1;
  for (const auto& s : values) len = std::max(len, s.size());
  const VarId id = variable(name, Type::char_, {static_cast<std::int32_t>(values.size())}, 1);
  Var& v = vars_[id];
  v.num_elems = static_cast<std::int32_t>(len);
  v.record_variance = false;
  for (const auto& s : values) {
    v.owned.insert(v.owned.end(), s.begin(), s.end());
    v.owned.insert(v.owned.end(), len - s.size(), ' ');
  }
  v.values = v.owned.data();
  return id;
}

void Writer::attribute(VarId v, const std::string& name, Value value) {
  if (v >= vars_.size()) throw std::out_of_range("CDF attribute '" + name + "' for an unknown variable");
  Attr& a = attrs_[attr_index(name, false)];
  for (const auto& e : a.z_entries)
    if (e.first == v) throw std::invalid_argument("CDF attribute '" + name + "' set twice for " + vars_[v].name);
  a.z_entries.emplace_back(v, std::move(value));
}

void Writer::data(VarId v, const void* values) {
  if (v >= vars_.size()) throw std::out_of_range("CDF data for an unknown variable");
  vars_[v].values = values;
}

std::string Writer::write(const std::string& path) const {
  for (const auto& v : vars_)
    if (v.records > 0 && !v.values) throw std::logic_error("CDF variable '" + v.name + "' has no data");
  // ---- Offsets of every record, decided first.
  const std::int64_t cdr_at = 8, gdr_at = cdr_at + kCdrSize;
  std::int64_t at = gdr_at + kGdrSize;
  std::vector<std::int64_t> adr_at(attrs_.size());
  std::vector<std::vector<std::int64_t>> gedr_at(attrs_.size()), zedr_at(attrs_.size());
  auto aedr_size = [](const Value& v) { return kAedrBase + static_cast<std::int64_t>(v.bytes.size()); };
  std::vector<std::vector<std::pair<std::size_t, Value>>> zsorted(attrs_.size());
  for (std::size_t a = 0; a < attrs_.size(); ++a) {
    adr_at[a] = at;
    at += kAdrSize;
    for (const auto& e : attrs_[a].g_entries) {
      gedr_at[a].push_back(at);
      at += aedr_size(e);
    }
    zsorted[a] = attrs_[a].z_entries;
    std::sort(zsorted[a].begin(), zsorted[a].end(), [](const auto& x, const auto& y) { return x.first < y.first; });
    for (const auto& e : zsorted[a]) {
      zedr_at[a].push_back(at);
      at += aedr_size(e.second);
    }
  }
  std::vector<std::int64_t> vdr_at(vars_.size()), vxr_at(vars_.size()), vvr_at(vars_.size()), rec_size(vars_.size());
  for (std::size_t v = 0; v < vars_.size(); ++v) {
    std::int64_t n = 1;
    for (auto d : vars_[v].dims) n *= d;
    rec_size[v] = n * static_cast<std::int64_t>(element_size(vars_[v].type)) * vars_[v].num_elems;
    vdr_at[v] = at;
    at += kZvdrBase + 8 * static_cast<std::int64_t>(vars_[v].dims.size());
    vxr_at[v] = vars_[v].records > 0 ? at : 0;
    if (vars_[v].records > 0) at += kVxrSize;
  }
  for (std::size_t v = 0; v < vars_.size(); ++v) {
    vvr_at[v] = vars_[v].records > 0 ? at : 0;
    if (vars_[v].records > 0) at += kVvrBase + vars_[v].records * rec_size[v];
  }
  const std::int64_t eof = at;

  // ---- The header records.
  Out o;
  o.be(0xCDF30001u);
  o.be(0x0000FFFFu);  // uncompressed
  // CDR
  o.i64(kCdrSize);
  o.i32(kCdr);
  o.i64(gdr_at);
  o.i32(3);  // version
  o.i32(9);  // release
  o.i32(1);  // encoding: network (XDR, big-endian)
  o.i32(0x3);  // flags: row-major, single file, no checksum
  o.i32(0);
  o.i32(0);
  o.i32(0);   // increment
  o.i32(2);   // identifier
  o.i32(-1);
  {
    std::string c = "\nCommon Data Format (CDF)\nhttps://cdf.gsfc.nasa.gov\n";
    c.resize(256, '\0');
    o.b.insert(o.b.end(), c.begin(), c.end());
  }
  // GDR
  o.i64(kGdrSize);
  o.i32(kGdr);
  o.i64(0);                                   // rVDRhead
  o.i64(vars_.empty() ? 0 : vdr_at[0]);       // zVDRhead
  o.i64(attrs_.empty() ? 0 : adr_at[0]);      // ADRhead
  o.i64(eof);
  o.i32(0);                                   // NrVars
  o.i32(static_cast<std::int32_t>(attrs_.size()));
  o.i32(-1);                                  // rMaxRec
  o.i32(0);                                   // rNumDims
  o.i32(static_cast<std::int32_t>(vars_.size()));
  o.i64(0);                                   // UIRhead
  o.i32(0);
  o.i32(20170101);                            // leap second table last updated
  o.i32(-1);
  // ADRs, each followed by its entries
  for (std::size_t a = 0; a < attrs_.size(); ++a) {
    const Attr& A = attrs_[a];
    o.i64(kAdrSize);
    o.i32(kAdr);
    o.i64(a + 1 < attrs_.size() ? adr_at[a + 1] : 0);
    o.i64(gedr_at[a].empty() ? 0 : gedr_at[a][0]);
    o.i32(A.global ? 1 : 2);
    o.i32(static_cast<std::int32_t>(a));
    o.i32(static_cast<std::int32_t>(A.g_entries.size()));
    o.i32(static_cast<std::int32_t>(A.g_entries.size()) - 1);
    o.i32(0);
    o.i64(zedr_at[a].empty() ? 0 : zedr_at[a][0]);
    o.i32(static_cast<std::int32_t>(zsorted[a].size()));
    o.i32(zsorted[a].empty() ? -1 : static_cast<std::int32_t>(zsorted[a].back().first));
    o.i32(-1);
    o.name(A.name);
    auto entry = [&](std::int32_t type, std::int64_t next, std::int32_t num, const Value& v) {
      o.i64(aedr_size(v));
      o.i32(type);
      o.i64(next);
      o.i32(static_cast<std::int32_t>(a));
      o.i32(static_cast<std::int32_t>(v.type));
      o.i32(num);
      o.i32(v.elements);
      o.i32(0);  // NumStrings
      o.i32(0);
      o.i32(0);
      o.i32(-1);
      o.i32(-1);
      o.raw(v.bytes);
    };
    for (std::size_t k = 0; k < A.g_entries.size(); ++k)
      entry(kAgrEdr, k + 1 < gedr_at[a].size() ? gedr_at[a][k + 1] : 0, static_cast<std::int32_t>(k), A.g_entries[k]);
    for (std::size_t k = 0; k < zsorted[a].size(); ++k)
      entry(kAzEdr, k + 1 < zedr_at[a].size() ? zedr_at[a][k + 1] : 0, static_cast<std::int32_t>(zsorted[a][k].first),
            zsorted[a][k].second);
  }
  // zVDRs, each followed by its VXR
  for (std::size_t v = 0; v < vars_.size(); ++v) {
    const Var& V = vars_[v];
    const auto nd = static_cast<std::int64_t>(V.dims.size());
    o.i64(kZvdrBase + 8 * nd);
    o.i32(kZvdr);
    o.i64(v + 1 < vars_.size() ? vdr_at[v + 1] : 0);
    o.i32(static_cast<std::int32_t>(V.type));
    o.i32(static_cast<std::int32_t>(V.records - 1));  // MaxRec
    o.i64(vxr_at[v]);                                  // VXRhead
    o.i64(vxr_at[v]);                                  // VXRtail
    o.i32(V.record_variance ? 0x1 : 0x0);              // flags: record variance (or none), no pad value
    o.i32(0);                                          // sRecords: no sparse records
    o.i32(0);
    o.i32(-1);
    o.i32(-1);
    o.i32(V.num_elems);                                // NumElems
    o.i32(static_cast<std::int32_t>(v));
    o.i64(-1);                                         // no CPR/SPR
    o.i32(static_cast<std::int32_t>(std::max<std::int64_t>(V.records, 1)));  // blocking factor
    o.name(V.name);
    o.i32(static_cast<std::int32_t>(nd));
    for (auto d : V.dims) o.i32(d);
    for (std::int64_t d = 0; d < nd; ++d) o.i32(-1);   // every dimension varies
    if (V.records > 0) {
      o.i64(kVxrSize);
      o.i32(kVxr);
      o.i64(0);  // next VXR
      o.i32(1);  // entries
      o.i32(1);  // used
      o.i32(0);  // first record
      o.i32(static_cast<std::int32_t>(V.records - 1));
      o.i64(vvr_at[v]);
    }
  }
  std::int64_t header_end = eof;
  for (std::size_t v = 0; v < vars_.size(); ++v)
    if (vvr_at[v] != 0) {
      header_end = vvr_at[v];
      break;
    }
  if (static_cast<std::int64_t>(o.b.size()) != header_end)
    throw std::logic_error("CDF writer: header layout mismatch");

  // ---- Stream it: header, then each variable's VVR converted in blocks.
  files::AtomicFile f(path);
  sha256::Hasher h;
  auto put = [&](const void* p, std::size_t n) {
    f.write(p, n);
    h.update(p, n);
  };
  put(o.b.data(), o.b.size());
  std::vector<unsigned char> block;
  for (std::size_t v = 0; v < vars_.size(); ++v) {
    const Var& V = vars_[v];
    if (V.records == 0) continue;
    Out head;
    head.i64(kVvrBase + V.records * rec_size[v]);
    head.i32(kVvr);
    put(head.b.data(), head.b.size());
    const std::size_t es = element_size(V.type);
    const std::size_t n = static_cast<std::size_t>(V.records * rec_size[v]) / es;
    const auto* src = static_cast<const unsigned char*>(V.values);
    constexpr std::size_t kBlock = 1 << 16;  // elements per conversion block
    for (std::size_t i = 0; i < n; i += kBlock) {
      const std::size_t m = std::min(kBlock, n - i);
      block.resize(m * es);
      if constexpr (std::endian::native == std::endian::little) {
        const unsigned char* s = src + i * es;
        unsigned char* d = block.data();
        if (es == 8) {
          for (std::size_t k = 0; k < m; ++k) {
            std::uint64_t u;
            std::memcpy(&u, s + 8 * k, 8);
            u = __builtin_bswap64(u);
            std::memcpy(d + 8 * k, &u, 8);
          }
        } else if (es == 4) {
          for (std::size_t k = 0; k < m; ++k) {
            std::uint32_t u;
            std::memcpy(&u, s + 4 * k, 4);
            u = __builtin_bswap32(u);
            std::memcpy(d + 4 * k, &u, 4);
          }
        } else {
          std::memcpy(d, s, m * es);  // one-octet elements
        }
      } else {
        std::memcpy(block.data(), src + i * es, m * es);
      }
      put(block.data(), block.size());
    }
  }
  if (static_cast<std::int64_t>(f.size()) != eof) throw std::logic_error("CDF writer: size mismatch in " + path);
  f.commit();
  return h.hex();
}

}  // namespace fgmcal::cdf
