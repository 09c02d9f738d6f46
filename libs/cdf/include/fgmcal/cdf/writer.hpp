// A CDF version 3 file writer (NASA Common Data Format, CDF Internal Format
// Description 3.x): one file, uncompressed, row-major, network (big-endian)
// encoding, zVariables only, each written as one VVR indexed by one VXR.
//
// The layout is decided before a byte is written, so the data are streamed
// from the caller's columns straight into the file (no copy of a day in
// memory): magic numbers, CDR, GDR, then the ADRs each followed by its
// AEDRs, then each zVDR followed by its VXR, then the VVRs.
//
//   cdf::Writer w;
//   w.global("Project", {cdf::Value::text("MSS-1")});
//   const auto b = w.variable("B_NEC", cdf::Type::double_, {3}, n);
//   w.attribute(b, "UNITS", cdf::Value::text("nT"));
//   w.data(b, column.data());            // n × 3 doubles, row-major, kept by pointer
//   const auto sha = w.write("day.cdf");  // temporary name, fsync, rename; SHA-256 of the bytes
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace fgmcal::cdf {

/// CDF data types (the codes of the format).
enum class Type : std::int32_t {
  int4 = 4,
  uint4 = 14,
  double_ = 45,
  epoch = 31,  ///< CDF_EPOCH: milliseconds since 0000-01-01T00:00:00 (double)
  char_ = 51,
};

/// Size of one element of a type [octets].
std::size_t element_size(Type t);

/// An attribute entry: a typed value of one or more elements (a string is one entry of chars).
struct Value {
  Type type = Type::char_;
  std::int32_t elements = 0;
  std::vector<unsigned char> bytes;  ///< encoded (big-endian)
  static Value text(const std::string& s);
  static Value real(Type t, const std::vector<double>& v);  ///< double_ or epoch
  static Value uint4(const std::vector<std::uint32_t>& v);
  static Value int4(const std::vector<std::int32_t>& v);
};

/// CDF_EPOCH of a UTC instant given as days since 2000-01-01T00:00:00 UTC (MJD2000).
double epoch_from_mjd2000(double mjd2000);

class Writer {
 public:
  using VarId = std::size_t;

  /// A global attribute with its entries (numbered 0, 1, …).
  void global(const std::string& name, std::vector<Value> entries);
  /// A record-varying zVariable of `records` records of `dims` (empty: scalar) elements of `type`.
  VarId variable(const std::string& name, Type type, std::vector<std::int32_t> dims, std::int64_t records);
  /// A CDF_CHAR zVariable without record variance (one record): one string per element of a
  /// one-dimensional array, each padded with blanks to the longest (ISTP's label variables).
  VarId text_variable(const std::string& name, const std::vector<std::string>& values);
  /// The entry of variable attribute `name` for a variable (attributes are created on first use).
  void attribute(VarId v, const std::string& name, Value value);
  /// The data of a variable: records × product(dims) elements, row-major, of the variable's
  /// type (double for double_/epoch, std::uint32_t for uint4, std::int32_t for int4);
  /// the pointer must stay valid until write() returns.
  void data(VarId v, const void* values);
  /// Writes the file (temporary name beside it, fsync, rename, folder fsync); returns the
  /// SHA-256 of its bytes in hex. Throws naming the file on any failure.
  std::string write(const std::string& path) const;

 private:
  struct Attr {
    std::string name;
    bool global = false;
    std::vector<Value> g_entries;                          // global: entry k
    std::vector<std::pair<std::size_t, Value>> z_entries;  // variable: (variable number, value)
  };
  struct Var {
    std::string name;
    Type type;
    std::vector<std::int32_t> dims;
    std::int64_t records = 0;
    const void* values = nullptr;
    std::int32_t num_elems = 1;        // characters per element (CDF_CHAR)
    bool record_variance = true;
    std::vector<unsigned char> owned;  // the values of a text variable
  };
  std::size_t attr_index(const std::string& name, bool global);
  std::vector<Attr> attrs_;
  std::vector<Var> vars_;
};

}  // namespace fgmcal::cdf
