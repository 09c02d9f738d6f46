// Argument helpers shared by the subcommands.
#include "commands.hpp"
#include "fgmcal/core/text.hpp"

#include <filesystem>

namespace fgmcal::cli {

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  for (const auto f : text::split_csv(s))
    if (!f.empty()) out.emplace_back(f);
  return out;
}

std::string wrap(const std::string& text, std::size_t first, std::size_t indent, std::size_t width) {
  std::string out;
  std::size_t col = first;
  bool line_empty = true;  // nothing on the current line yet
  for (std::size_t i = 0; i <= text.size();) {
    std::size_t j = text.find(' ', i);
    if (j == std::string::npos) j = text.size();
    const std::size_t len = j - i;
    if (!line_empty && col + 1 + len > width) {
      out += "\n" + std::string(indent, ' ');
      col = indent;
      line_empty = true;
    }
    if (!line_empty) {
      out += ' ';
      ++col;
    }
    out.append(text, i, len);
    col += len;
    line_empty = false;
    i = j + 1;
  }
  return out + "\n";
}

std::string near(const std::string& path) {
  namespace fs = std::filesystem;
  const fs::path a = fs::absolute(path), r = a.lexically_relative(fs::current_path());
  return r.empty() || r.begin()->string() == ".." ? a.string() : r.string();
}

}  // namespace fgmcal::cli
