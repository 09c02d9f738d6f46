// SHC and COF readers, SHC writer.
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <array>
#include <sstream>
#include <string_view>

#include "fgmcal/core/text.hpp"
#include "fgmcal/geomag/io.hpp"

namespace fgmcal::geomag {
namespace {

using text::split_ws;

bool to_double(std::string_view s, double& v) { return text::parse_double(s, v) && std::isfinite(v); }
bool to_int(std::string_view s, int& v) { return text::parse_int(s, v); }

struct Lines {
  std::string path;
  std::vector<std::pair<int, std::string>> content;  // (line number, text) of non-comment, non-blank lines

  static Lines read(const std::string& path) {
    std::ifstream in(path);
    if (!in) throw ModelFileError(path + ": cannot open model file");
    Lines l{path, {}};
    std::string line;
    int no = 0;
    while (std::getline(in, line)) {
      ++no;
      const auto first = line.find_first_not_of(" \t\r");
      if (first == std::string::npos || line[first] == '#') continue;
      l.content.emplace_back(no, line);
    }
    return l;
  }
  [[noreturn]] void fail(int line, const std::string& what) const {
    throw ModelFileError(path + ":" + std::to_string(line) + ": " + what);
  }
};

}  // namespace

ShModel read_shc(const std::string& path, const ShcReadOptions& options) {
  const Lines lines = Lines::read(path);
  if (lines.content.empty()) throw ModelFileError(path + ": no header line (empty or all comments)");
  std::size_t at = 0;
  const auto& [hline, htext] = lines.content[at++];
  const auto h = split_ws(htext);
  if (h.size() != 5 && h.size() != 7) {
    lines.fail(hline, "header must be 'N_min N_max N_times order step [t_start t_end]', found " +
                          std::to_string(h.size()) + " fields");
  }
  int nmin = 0, nmax = 0, ntimes = 0, order = 0, step = 0;
  if (!to_int(h[0], nmin) || !to_int(h[1], nmax) || !to_int(h[2], ntimes) || !to_int(h[3], order) ||
      !to_int(h[4], step)) {
    lines.fail(hline, "header fields 1-5 must be integers");
  }
  if (nmin < 1 || nmax < nmin || nmax > 1000) lines.fail(hline, "bad degree range");
  if (ntimes < 1) lines.fail(hline, "N_times must be at least 1");
  if (order < 1 || order > 20) lines.fail(hline, "spline order must be in 1..20, got " + std::to_string(order));
  if (step < 0 || step > std::max(order, 1)) lines.fail(hline, "step must be in 0..order, got " + std::to_string(step));
  // What the header asks for must fit in the file: every coefficient row has 2 + N_times
  // fields of at least one character and a separator each. Checked before anything is allocated.
  {
    std::error_code ec;
    const double octets = static_cast<double>(std::filesystem::file_size(path, ec));
    const double rows = static_cast<double>(coefficient_count(nmax) - coefficient_count(nmin - 1));
    if (ec || rows * (2.0 + ntimes) * 2.0 > octets) {
      lines.fail(hline, "the header asks for degrees " + std::to_string(nmin) + "-" + std::to_string(nmax) + " at " +
                            std::to_string(ntimes) + " epochs, more than the file's " +
                            std::to_string(static_cast<long long>(octets)) + " octets can hold");
    }
    // The model holds every degree from 1 (zeros below N_min) at every epoch, and its
    // piecewise polynomial `order` terms per interval: that memory, not the rows, must stay
    // within a small multiple of the file (16x, and 16 MiB for the smallest files) — a
    // header of high degrees and few rows would otherwise ask for gigabytes.
    const double held = 8.0 * static_cast<double>(coefficient_count(nmax)) * ntimes * (ntimes > 1 ? order + 1 : 1);
    if (held > 16.0 * octets + 16.0 * 1024 * 1024) {
      lines.fail(hline, "the header's degrees 1-" + std::to_string(nmax) + " at " + std::to_string(ntimes) +
                            " epochs (order " + std::to_string(order) + ") would take " +
                            std::to_string(static_cast<long long>(held / 1048576.0)) + " MiB, beyond 16 times the file's " +
                            std::to_string(static_cast<long long>(octets)) + " octets");
    }
  }
  std::optional<double> t_start, t_end;
  if (h.size() == 7) {
    double a = 0.0, b = 0.0;
    if (!to_double(h[5], a) || !to_double(h[6], b) || !(b >= a)) lines.fail(hline, "bad validity window");
    t_start = a;
    t_end = b;
  }

  // Epochs (may wrap over several lines).
  std::vector<double> epochs;
  while (static_cast<int>(epochs.size()) < ntimes) {
    if (at >= lines.content.size()) throw ModelFileError(path + ": file ends before the epochs line");
    const auto& [no, text] = lines.content[at++];
    for (auto tok : split_ws(text)) {
      double v = 0.0;
      if (!to_double(tok, v)) lines.fail(no, "epoch '" + std::string(tok) + "' is not a number");
      epochs.push_back(v);
    }
    if (static_cast<int>(epochs.size()) > ntimes) {
      lines.fail(no, "expected " + std::to_string(ntimes) + " epochs, found " + std::to_string(epochs.size()));
    }
  }

  const int count = coefficient_count(nmax);
  std::vector<double> samples(static_cast<std::size_t>(ntimes) * count, 0.0);
  std::vector<char> seen(count, 0);
  int n_seen = 0;
  for (; at < lines.content.size(); ++at) {
    const auto& [no, text] = lines.content[at];
    const auto t = split_ws(text);
    if (static_cast<int>(t.size()) != 2 + ntimes) {
      lines.fail(no, "expected 'n m' and " + std::to_string(ntimes) + " values, found " +
                         std::to_string(t.size()) + " fields");
    }
    int n = 0, m = 0;
    if (!to_int(t[0], n) || !to_int(t[1], m)) lines.fail(no, "n and m must be integers");
    if (n < nmin || n > nmax || std::abs(m) > n) {
      lines.fail(no, "coefficient n=" + std::to_string(n) + " m=" + std::to_string(m) + " outside the header's degrees " +
                         std::to_string(nmin) + "-" + std::to_string(nmax));
    }
    const int k = coefficient_index(n, m);
    if (seen[k]) lines.fail(no, "duplicate coefficient n=" + std::to_string(n) + " m=" + std::to_string(m));
    seen[k] = 1;
    ++n_seen;
    for (int i = 0; i < ntimes; ++i) {
      double v = 0.0;
      if (!to_double(t[2 + i], v)) lines.fail(no, "value '" + std::string(t[2 + i]) + "' is not a finite number");
      samples[static_cast<std::size_t>(i) * count + k] = v;
    }
  }
  const int expected = count - coefficient_count(nmin - 1);
  if (n_seen != expected) {
    throw ModelFileError(path + ": " + std::to_string(n_seen) + " coefficients for degrees " + std::to_string(nmin) +
                         "-" + std::to_string(nmax) + ", expected " + std::to_string(expected));
  }

  ShModel model;
  const auto slash = path.find_last_of('/');
  model.name = slash == std::string::npos ? path : path.substr(slash + 1);
  model.source = options.source;
  model.nmin = nmin;
  model.nmax = nmax;
  if (ntimes == 1) {
    model.tdep = PiecewisePolynomial::constant(std::move(samples));
    model.years = options.years.value_or(YearConvention::calendar);
    return model;
  }
  model.years = options.years.value_or(order > 2 ? YearConvention::days_365_25 : YearConvention::calendar);
  try {
    model.tdep = PiecewisePolynomial::from_spline_samples(epochs, samples, count, order, step);
  } catch (const std::invalid_argument& e) {
    lines.fail(hline, e.what());
  }
  model.valid_from = t_start.value_or(epochs.front());
  model.valid_to = t_end.value_or(epochs.back());
  return model;
}

ShModel read_cof(const std::string& path) {
  const Lines lines = Lines::read(path);
  if (lines.content.empty()) throw ModelFileError(path + ": empty COF file");
  const auto& [hline, htext] = lines.content[0];
  const auto h = split_ws(htext);
  double epoch = 0.0;
  if (h.size() < 2 || !to_double(h[0], epoch)) lines.fail(hline, "COF header must start with the epoch");
  int nmax = 0;
  std::vector<std::array<double, 4>> rows;
  std::vector<std::pair<int, int>> nm;
  for (std::size_t i = 1; i < lines.content.size(); ++i) {
    const auto& [no, text] = lines.content[i];
    if (text.find("9999999999") != std::string::npos) break;  // end marker
    const auto t = split_ws(text);
    if (t.size() != 6) lines.fail(no, "expected 'n m g h gdot hdot', found " + std::to_string(t.size()) + " fields");
    int n = 0, m = 0;
    std::array<double, 4> v{};
    if (!to_int(t[0], n) || !to_int(t[1], m)) lines.fail(no, "n and m must be integers");
    for (int j = 0; j < 4; ++j)
      if (!to_double(t[2 + j], v[j])) lines.fail(no, "value '" + std::string(t[2 + j]) + "' is not a number");
    if (n < 1 || m < 0 || m > n || n > 100) lines.fail(no, "bad degree/order");
    nmax = std::max(nmax, n);
    rows.push_back(v);
    nm.emplace_back(n, m);
  }
  if (rows.empty()) throw ModelFileError(path + ": no coefficient rows");
  const int count = coefficient_count(nmax);
  std::vector<double> values(count, 0.0), rates(count, 0.0);
  std::vector<char> seen(count, 0);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto [n, m] = nm[i];
    const int kg = coefficient_index(n, m);
    if (seen[kg]) throw ModelFileError(path + ": duplicate coefficient n=" + std::to_string(n) + " m=" + std::to_string(m));
    seen[kg] = 1;
    values[kg] = rows[i][0];
    rates[kg] = rows[i][2];
    if (m > 0) {
      values[coefficient_index(n, -m)] = rows[i][1];
      rates[coefficient_index(n, -m)] = rows[i][3];
    }
  }
  if (static_cast<int>(rows.size()) != nmax * (nmax + 3) / 2) {
    throw ModelFileError(path + ": " + std::to_string(rows.size()) + " rows, expected " +
                         std::to_string(nmax * (nmax + 3) / 2) + " for degree " + std::to_string(nmax));
  }
  ShModel model;
  const auto slash = path.find_last_of('/');
  model.name = slash == std::string::npos ? path : path.substr(slash + 1);
  model.source = Source::internal;
  model.nmin = 1;
  model.nmax = nmax;
  model.years = YearConvention::calendar;
  model.valid_from = epoch;
  model.valid_to = epoch + 5.0;
  model.tdep = PiecewisePolynomial::linear(epoch, 5.0, std::move(values), std::move(rates));
  return model;
}

ShModel read_model(const std::string& path, const ShcReadOptions& options) {
  std::ifstream in(path);
  if (!in) throw ModelFileError(path + ": cannot open model file");
  std::string line;
  while (std::getline(in, line)) {
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    const auto t = split_ws(line);
    double v = 0.0;
    int i = 0;
    // COF: "epoch name date"; SHC: 5 or 7 numeric fields.
    if (t.size() == 3 && to_double(t[0], v) && !to_int(t[0], i) && !to_double(t[1], v)) return read_cof(path);
    return read_shc(path, options);
  }
  throw ModelFileError(path + ": empty model file");
}

void write_shc(const std::string& path, const std::vector<double>& c, int nmin, int nmax, double epoch,
               const std::string& comment) {
  if (static_cast<int>(c.size()) < coefficient_count(nmax) || nmin < 1 || nmin > nmax) {
    throw std::invalid_argument("write_shc: coefficient set does not match the degrees");
  }
  std::ofstream out(path);
  if (!out) throw ModelFileError(path + ": cannot write");
  std::istringstream cs(comment);
  std::string line;
  while (std::getline(cs, line)) out << "# " << line << "\n";
  char buf[96];
  std::snprintf(buf, sizeof buf, "%d %d 1 1 1\n", nmin, nmax);
  out << buf;
  std::snprintf(buf, sizeof buf, "%.10f\n", epoch);
  out << buf;
  for (int n = nmin; n <= nmax; ++n) {
    for (int m = 0; m <= n; ++m) {
      // 17 significant digits: the file reads back to the same doubles.
      std::snprintf(buf, sizeof buf, "%d %d %.17g\n", n, m, c[coefficient_index(n, m)]);
      out << buf;
      if (m > 0) {
        std::snprintf(buf, sizeof buf, "%d %d %.17g\n", n, -m, c[coefficient_index(n, -m)]);
        out << buf;
      }
    }
  }
  if (!out) throw ModelFileError(path + ": write failed");
}

}  // namespace fgmcal::geomag
