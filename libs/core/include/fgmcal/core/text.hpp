// Small text helpers shared by the file readers: whitespace and comma
// splitting, and strict number parsing (the whole field must be a number).
#pragma once

#include <charconv>
#include <string_view>
#include <vector>

namespace fgmcal::text {

/// Fields separated by blanks, tabs or carriage returns.
inline std::vector<std::string_view> split_ws(std::string_view s) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r')) ++i;
    std::size_t j = i;
    while (j < s.size() && s[j] != ' ' && s[j] != '\t' && s[j] != '\r') ++j;
    if (j > i) out.push_back(s.substr(i, j - i));
    i = j;
  }
  return out;
}

/// The field without surrounding blanks.
inline std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

/// Fields separated by commas, empty fields kept; with `trim_fields`, blanks
/// around each field are dropped.
inline std::vector<std::string_view> split_csv(std::string_view s, bool trim_fields = false) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t c = s.find(',', start);
    const std::string_view f = s.substr(start, c == std::string_view::npos ? std::string_view::npos : c - start);
    out.push_back(trim_fields ? trim(f) : f);
    if (c == std::string_view::npos) break;
    start = c + 1;
  }
  return out;
}

/// Parses the whole (trimmed) field as a real; false when it is not one.
inline bool parse_double(std::string_view s, double& v) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc{} && r.ptr == s.data() + s.size();
}

/// Parses the whole (trimmed) field as an integer; false when it is not one.
inline bool parse_int(std::string_view s, int& v) {
  s = trim(s);
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  if (s.empty()) return false;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  return r.ec == std::errc{} && r.ptr == s.data() + s.size();
}

}  // namespace fgmcal::text
