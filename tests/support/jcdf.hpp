// Reading a CDF file with the users' reader, jcdf (Debian's libjcdf-java):
// `CdfList -data FILE` lists every global attribute, every variable with its
// type, dimensions, attributes and records; this parses that listing (tests only).
#pragma once

#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "process.hpp"

namespace fgmcal::test {

struct JcdfVariable {
  std::string name, type;   ///< type as jcdf names it: DOUBLE, EPOCH, UINT4, INT4, CHAR
  std::string dims;         ///< e.g. "1:[3]", "0:[]"
  std::map<std::string, std::string> attrs;  ///< attribute → its entry as jcdf prints it
  std::vector<std::string> records;          ///< each record as printed (values joined by ", ")
};

struct JcdfListing {
  std::map<std::string, std::vector<std::string>> globals;  ///< global attribute → its entries
  std::vector<JcdfVariable> variables;
  std::string raw;  ///< the whole listing (attribute values of several lines are whole only here)
  [[nodiscard]] const JcdfVariable& var(const std::string& n) const {
    for (const auto& v : variables)
      if (v.name == n) return v;
    throw std::runtime_error("jcdf listing has no variable " + n);
  }
};

inline std::string jcdf_jar() { return "/usr/share/java/jcdf.jar"; }

/// Runs `CdfList -data` on a file; throws with jcdf's output if it fails.
inline JcdfListing jcdf_list(const std::string& path) {
  const RunResult r = run_command("java -cp " + jcdf_jar() + " uk.ac.bristol.star.cdf.util.CdfList -data " + path, false);
  if (r.status != 0) throw std::runtime_error("jcdf CdfList failed on " + path + ":\n" + r.out);
  JcdfListing out;
  out.raw = r.out;
  std::istringstream in(r.out);
  std::string line;
  enum { none, globals, variable } section = none;
  std::string gname;
  while (std::getline(in, line)) {
    if (line == "Global Attributes") {
      section = globals;
      continue;
    }
    if (line.rfind("Variable ", 0) == 0) {
      // "Variable 0: Timestamp  ---  EPOCH (z) 0:[] T/"
      section = variable;
      JcdfVariable v;
      const auto colon = line.find(": "), dash = line.find("  ---  ");
      v.name = line.substr(colon + 2, dash - colon - 2);
      std::istringstream rest(line.substr(dash + 7));
      std::string z;
      rest >> v.type >> z >> v.dims;
      out.variables.push_back(v);
      continue;
    }
    if (line.empty() || line.find_first_not_of('-') == std::string::npos) continue;
    if (section == globals) {
      if (line.rfind("        ", 0) == 0) {
        out.globals[gname].push_back(line.substr(8));
      } else if (line.rfind("    ", 0) == 0) {
        gname = line.substr(4);
        out.globals[gname];
      }
    } else if (section == variable) {
      const auto tab = line.find('\t');
      if (tab == std::string::npos) continue;
      const std::string key = line.substr(0, tab - 1);  // before ":"
      const std::string value = line.substr(tab + 1);
      const auto first = key.find_first_not_of(' ');
      const std::string k = key.substr(first);
      if (line.rfind("    ", 0) == 0 && k.find_first_not_of("0123456789") != std::string::npos) {
        out.variables.back().attrs[k] = value;
      } else {
        out.variables.back().records.push_back(value);
      }
    }
  }
  return out;
}

/// The values of a record (", "-separated) as numbers.
inline std::vector<double> jcdf_numbers(const std::string& record) {
  std::vector<double> v;
  std::size_t at = 0;
  while (at < record.size()) {
    const auto next = record.find(", ", at);
    v.push_back(std::stod(record.substr(at, next - at)));
    if (next == std::string::npos) break;
    at = next + 2;
  }
  return v;
}

}  // namespace fgmcal::test
