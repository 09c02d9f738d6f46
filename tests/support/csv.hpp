// Small readers for the reference tables of ../shared/data/reference (tests only).
#pragma once

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace fgmcal::test {

inline std::string shared_data(const std::string& rel) { return std::string(FGMCAL_SHARED_DATA_DIR) + "/" + rel; }

/// Rows of a comma-separated file with a header; '#' lines skipped. Fields as strings.
struct Table {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
  [[nodiscard]] int col(const std::string& name) const {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return static_cast<int>(i);
    throw std::runtime_error("no column " + name);
  }
};

inline std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string f;
  std::istringstream s(line);
  while (std::getline(s, f, sep)) {
    while (!f.empty() && (f.back() == '\r' || f.back() == ' ')) f.pop_back();
    while (!f.empty() && f.front() == ' ') f.erase(f.begin());
    out.push_back(f);
  }
  return out;
}

inline Table read_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  Table t;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (t.header.empty()) {
      t.header = split(line, ',');
    } else {
      t.rows.push_back(split(line, ','));
    }
  }
  return t;
}

/// Whitespace-separated numeric rows ('#' lines skipped).
inline std::vector<std::vector<double>> read_numbers(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::vector<std::vector<double>> rows;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    std::istringstream s(line);
    std::vector<double> r;
    std::string w;
    while (s >> w) r.push_back(w == "NaN" ? 0.0 / 0.0 : std::stod(w));
    if (!r.empty()) rows.push_back(r);
  }
  return rows;
}

}  // namespace fgmcal::test
