// Figures drawn by gnuplot (Debian's gnuplot-nox), driven from the program:
// data and scripts are written to a private temporary folder, gnuplot runs once
// for all figures of a report, and each figure comes out as SVG and PNG
// (cairo), all of them also as the pages of one PDF. gnuplot's warnings are
// collected: a figure that gnuplot had to draw without its data is a defect the
// caller reports, not a picture to show.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace fgmcal::report {

class Gnuplot {
 public:
  /// `program`: the gnuplot executable (looked up on PATH when it has no slash).
  explicit Gnuplot(std::string program = "gnuplot");
  ~Gnuplot();
  Gnuplot(const Gnuplot&) = delete;
  Gnuplot& operator=(const Gnuplot&) = delete;

  /// Writes a data file into the temporary folder; returns its path quoted for a script.
  std::string data(const std::string& name, const std::string& content);

  /// A figure: gnuplot commands without terminal or output (they start from `reset`).
  void figure(const std::string& stem, const std::string& commands, int width_px, int height_px);

  /// Renders every figure into `out` as <stem>.svg and <stem>.png, and all of them as
  /// the pages of `pdf_name` when it is not empty. Throws std::runtime_error with
  /// gnuplot's messages when it fails; returns its warnings otherwise.
  std::vector<std::string> render(const std::filesystem::path& out, const std::string& pdf_name);

 private:
  struct Figure {
    std::string stem, commands;
    int width, height;
  };
  std::string program_;
  std::filesystem::path dir_;
  std::vector<Figure> figures_;
};

/// A string as a gnuplot single-quoted literal (paths, names: taken as written).
std::string quoted(const std::string& s);
/// A string as a gnuplot double-quoted literal, newlines kept as line breaks (labels).
std::string text(const std::string& s);

}  // namespace fgmcal::report
