// Argument helpers shared by the subcommands.
#include "commands.hpp"
#include "fgmcal/core/text.hpp"

#include <algorithm>
#include <filesystem>
#include <sstream>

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

namespace {

constexpr std::size_t kHelpWidth = 100;

// Lines of `text` (its own line breaks kept) wrapped to `width`, joined by '\n' (CLI11 indents
// what follows a line break to the description column).
std::string wrapped(const std::string& text, std::size_t width) {
  std::string out;
  std::size_t at = 0;
  while (at <= text.size()) {
    std::size_t nl = text.find('\n', at);
    if (nl == std::string::npos) nl = text.size();
    std::string w = wrap(text.substr(at, nl - at), 0, 0, std::max<std::size_t>(width, 30));
    if (!w.empty() && w.back() == '\n') w.pop_back();
    out += (out.empty() ? "" : "\n") + w;
    at = nl + 1;
  }
  return out;
}

class NarrowFormatter : public CLI::Formatter {
 public:
  std::string make_option_desc(const CLI::Option* o) const override {
    return wrapped(CLI::Formatter::make_option_desc(o), kHelpWidth - get_column_width());
  }
  std::string make_subcommand(const CLI::App* sub) const override {
    std::stringstream out;
    CLI::detail::format_help(out, sub->get_display_name(true), wrapped(sub->get_description(), kHelpWidth - get_column_width()),
                             get_column_width());
    return out.str();
  }
  std::string make_description(const CLI::App* app) const override {
    return wrap(CLI::Formatter::make_description(app), 0, 0, kHelpWidth);
  }
  std::string make_footer(const CLI::App* app) const override {
    // An example command too long for a line goes on in the next, after a shell continuation.
    std::string out;
    std::istringstream in(CLI::Formatter::make_footer(app));
    for (std::string line; std::getline(in, line);) {
      while (line.size() > kHelpWidth) {
        std::size_t cut = line.rfind(' ', kHelpWidth - 2);
        if (cut == std::string::npos || cut < 8) break;
        out += line.substr(0, cut) + " \\\n";
        line = "    " + line.substr(cut + 1);
      }
      out += line + "\n";
    }
    return out;
  }
};

}  // namespace

std::shared_ptr<CLI::Formatter> narrow_formatter() { return std::make_shared<NarrowFormatter>(); }

std::string near(const std::string& path) {
  namespace fs = std::filesystem;
  const fs::path a = fs::absolute(path), r = a.lexically_relative(fs::current_path());
  return r.empty() || r.begin()->string() == ".." ? a.string() : r.string();
}

}  // namespace fgmcal::cli
