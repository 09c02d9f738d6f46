// The calibration report (see report.hpp). The figures follow the source
// paper: Fig. 1 the daily scalar parameters and temperatures, Table 1 their
// trends, Fig. 2 the Euler angles and the local time of the ascending node with
// the periodograms, Figs. 3 and 4 the residual histograms against the model and
// the VFM, and for stored inversions the data distribution, the B_r residual
// histograms (Fig. 6), the spectra and degree correlations (Fig. 7) and tables.
#include "fgmcal/report/report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>

#include "fgmcal/calib/daily.hpp"
#include "fgmcal/core/files.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/euler/run.hpp"
#include "fgmcal/report/gnuplot.hpp"
#include "fgmcal/report/series.hpp"
#include "fgmcal/version.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace fgmcal::report {
namespace {

constexpr const char* kColours[3] = {"#1f77b4", "#d62728", "#2ca02c"};  // axis 1, 2, 3 (and α, β, γ)

std::string fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

std::string html_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '&': o += "&amp;"; break;
      case '"': o += "&quot;"; break;
      default: o += c;
    }
  }
  return o;
}

// A gnuplot time value: "YYYY-MM-DDTHH:MM:SS" for `set timefmt "%Y-%m-%dT%H:%M:%S"`.
std::string gp_time(double mjd2000) {
  std::string s = time::TaiTime::from_mjd2000_utc(mjd2000).iso_utc(0);
  if (!s.empty() && s.back() == 'Z') s.pop_back();
  return s;
}

// Stacked panels share the time axis: dates under the last panel only; keys above each panel.
const char* kTimeAxis =
    "set xdata time\nset timefmt '%Y-%m-%dT%H:%M:%S'\nset format x ''\nset xtics font ',9'\n"
    "set grid lc rgb '#dddddd'\nset key tmargin center horizontal font ',9'\nset lmargin 12\nset rmargin 10\n"
    "set offsets 0, 0, graph 0.08, graph 0.08\n";
const char* kLastTimePanel = "set format x '%Y-%m-%d'\nset xtics rotate by -30\nset xlabel 'UTC'\n";

// Time tics a whole number of days apart (a date is never printed twice): every day up to two
// weeks, every week up to three months, else gnuplot's choice (weeks or more).
std::string day_tics(double span_days) {
  if (span_days <= 14.0) return "set xtics 86400\n";
  if (span_days <= 92.0) return "set xtics 604800\n";
  return "";
}

// Pooled statistics and summed histogram of residual accumulators stored per segment.
struct Pooled {
  double n = 0, sum = 0, sum2 = 0;
  double bin_min = 0, bin_width = 0;
  std::vector<double> counts;
  double below = 0, above = 0;
  void add(const json& a) {
    const double k = a.value("n", 0.0);
    if (k <= 0) return;
    const double m = a.value("mean", 0.0), sd = a.value("std", 0.0);
    n += k;
    sum += k * m;
    sum2 += (k - 1.0) * sd * sd + k * m * m;
    if (a.contains("histogram")) {
      const json& h = a["histogram"];
      const auto c = h.at("counts").get<std::vector<double>>();
      if (counts.empty()) {
        bin_min = h.at("bin_min_nT").get<double>();
        bin_width = h.at("bin_width_nT").get<double>();
        counts.assign(c.size(), 0.0);
      }
      for (std::size_t i = 0; i < c.size() && i < counts.size(); ++i) counts[i] += c[i];
      below += h.value("below", 0.0);
      above += h.value("above", 0.0);
    }
  }
  [[nodiscard]] double mean() const { return n > 0 ? sum / n : NAN; }
  [[nodiscard]] double sd() const { return n > 1 ? std::sqrt(std::max(0.0, (sum2 - n * mean() * mean()) / (n - 1.0))) : NAN; }
};

// Mean square from the pooled sums: Σx² / n, with Σx² = (n−1)s² + nμ² summed over the parts.
double pooled_rms(const Pooled& p) { return p.n > 0 ? std::sqrt(p.sum2 / p.n) : NAN; }

// Half the x range of a histogram: symmetric about 0, over the central bins that hold
// 99.9 % of the values, at least 2 nT.
double central_half_width(const Pooled& p) {
  double total = 0;
  for (double v : p.counts) total += v;
  double acc = 0;
  std::size_t first = 0, last = p.counts.size() - 1;
  for (std::size_t i = 0; i < p.counts.size(); ++i) {
    acc += p.counts[i];
    if (acc < 0.0005 * total) first = i + 1;
    if (acc <= 0.9995 * total) last = i + 1;
  }
  last = std::min(last, p.counts.size() - 1);
  const double lo = p.bin_min + first * p.bin_width, hi = p.bin_min + (last + 1) * p.bin_width;
  return std::max({5.0 * p.bin_width, std::abs(lo), std::abs(hi)});  // the data's range, at least five bins either side
}

// A 2 × 2 panel figure of N, E, C, F histograms with μ, σ and n printed on each.
void histogram_figure(Gnuplot& gp, const std::string& stem, const std::string& title,
                             const std::map<std::string, Pooled>& comps) {
  std::ostringstream c;
  c << "set multiplot layout 2,2 title " << quoted(title) << " font ',13'\n"
    << "set style fill solid 0.6 border lc rgb '#444444'\nset grid lc rgb '#dddddd'\nunset key\n"
    << "set xlabel 'residual [nT]'\nset ylabel 'count'\n";
  for (const char* k : {"N", "E", "C", "F"}) {
    const auto it = comps.find(k);
    std::ostringstream d;
    double lo = -5, hi = 5;
    if (it != comps.end() && !it->second.counts.empty()) {
      const Pooled& p = it->second;
      hi = central_half_width(p);
      lo = -hi;
      for (std::size_t i = 0; i < p.counts.size(); ++i) d << p.bin_min + (i + 0.5) * p.bin_width << ' ' << p.counts[i] << '\n';
      const std::string file = gp.data(stem + "_" + k + ".dat", d.str());
      c << "set title '" << k << "'\nset xrange [" << lo << ":" << hi << "]\nset yrange [0:*]\n"
        << "set label 1 " << text("μ = " + fmt("%.3f", p.mean()) + " nT\nσ = " + fmt("%.3f", p.sd()) + " nT\nn = " +
                                   fmt("%.0f", p.n) + (p.below + p.above > 0 ? "\noutside: " + fmt("%.0f", p.below + p.above) : ""))
        << " at graph 0.03, graph 0.92 left front font ',9'\n"
        << "plot " << file << " using 1:2:(" << p.bin_width << ") with boxes lc rgb '" << kColours[0] << "'\n";
    } else {
      c << "set title '" << k << " (no residuals stored)'\nset xrange [-1:1]\nset yrange [0:1]\nunset label 1\n"
        << "plot 2 notitle\n";
    }
  }
  c << "unset multiplot\n";
  gp.figure(stem, c.str(), 1000, 760);
}

struct Html {
  std::ostringstream b;
  void h2(const std::string& t) { b << "<h2>" << html_escape(t) << "</h2>\n"; }
  void p(const std::string& t) { b << "<p>" << html_escape(t) << "</p>\n"; }
  void figure(const std::string& stem, const std::string& caption) {
    b << "<figure id=\"" << stem << "\"><a href=\"" << stem << ".png\"><img src=\"" << stem << ".svg\" alt=\""
      << html_escape(caption) << "\"></a><figcaption>" << html_escape(caption) << " (<a href=\"" << stem
      << ".svg\">SVG</a>, <a href=\"" << stem << ".png\">PNG</a>)</figcaption></figure>\n";
  }
  void table(const std::string& id, const std::string& caption, const std::vector<std::string>& head,
             const std::vector<std::vector<std::string>>& rows) {
    b << "<table id=\"" << id << "\"><caption>" << html_escape(caption) << "</caption>\n<thead><tr>";
    for (const auto& h : head) b << "<th>" << html_escape(h) << "</th>";
    b << "</tr></thead>\n<tbody>\n";
    for (const auto& r : rows) {
      b << "<tr>";
      for (std::size_t i = 0; i < r.size(); ++i) b << (i == 0 ? "<th scope=\"row\">" : "<td>") << html_escape(r[i]) << (i == 0 ? "</th>" : "</td>");
      b << "</tr>\n";
    }
    b << "</tbody></table>\n";
  }
};

}  // namespace

ReportResult write_report(store::Store& st, const fs::path& out, const ReportOptions& o) {
  ReportResult res;
  // Nothing stored in the period: nothing is written (no page that claims a report).
  if (st.scalar_days(o.from, o.to).empty() && st.euler_segments(o.from, o.to).empty() && st.inversions(o.from, o.to).empty()) {
    const std::string period = (o.from.empty() ? std::string("the start") : o.from) + " to " + (o.to.empty() ? std::string("the end") : o.to);
    throw NoData("no scalar days, Euler segments or inversions stored from " + period + " in " + st.path());
  }
  fs::create_directories(out);
  Gnuplot gp(o.gnuplot);
  Html h;
  json tables;

  // ---- The scalar parameters: Fig. 1 and Table 1 ----------------------------------------
  std::map<std::string, Series> ser;
  for (const auto& p : parameter_names()) ser.emplace(p, parameter_series(st, p, o.from, o.to, o.model));
  const bool spline = o.model == "spline";
  const auto scalar_records = spline ? st.scalar_spline_days(o.from, o.to) : st.scalar_days(o.from, o.to);
  std::size_t n_scalar_days = scalar_records.size(), n_scalar_usable = ser.at("b1").day.size();
  h.h2(spline ? "1. Scalar calibration: the B-spline curve at 12:00 UTC of each day" : "1. Scalar calibration: daily parameters");
  h.p(std::to_string(n_scalar_usable) + " usable days of " + std::to_string(n_scalar_days) +
      " fitted. Each parameter as its deviation from its mean over the period (mean in the key); lines: the linear trend.");
  json t1 = json::array();
  std::vector<std::vector<std::string>> t1_rows;
  if (n_scalar_usable >= 3) {
    // Group scale: b in nT, S in ppm, u in arcsec (of the deviations).
    struct Group {
      char g;
      const char* label;
      double scale;
      const char* unit;
    };
    const Group groups[3] = {{'b', "offsets b", 1.0, "nT"}, {'S', "sensitivities S", 1e6, "ppm"}, {'u', "non-orthogonality u", 3600.0, "arcsec"}};
    std::ostringstream d, tr;
    const Series& ref = ser.at("b1");
    std::map<std::string, calib::Trend> trends;
    std::map<std::string, double> tbar;
    for (const auto& p : {"b1", "b2", "b3", "S1", "S2", "S3", "u1", "u2", "u3"}) {
      trends[p] = trend_of(ser.at(p));
      double s = 0;
      for (double x : ser.at(p).day) s += x;
      tbar[p] = s / ser.at(p).day.size();
    }
    for (std::size_t i = 0; i < ref.day.size(); ++i) {
      d << gp_time(ref.day[i] + 0.5);
      for (const auto& g : groups)
        for (int k = 1; k <= 3; ++k) {
          const std::string p = std::string(1, g.g) + std::to_string(k);
          d << ' ' << (ser.at(p).value[i] - trends[p].mean) * g.scale;
        }
      d << ' ' << ref.t_sensor[i] << ' ' << ref.t_electronics[i];
      for (const auto& g : groups)  // the σ of each (columns 13–21)
        for (int k = 1; k <= 3; ++k) d << ' ' << ser.at(std::string(1, g.g) + std::to_string(k)).sigma[i] * g.scale;
      d << '\n';
    }
    for (double x : {ref.day.front(), ref.day.back()}) {
      tr << gp_time(x + 0.5);
      for (const auto& g : groups)
        for (int k = 1; k <= 3; ++k) {
          const std::string p = std::string(1, g.g) + std::to_string(k);
          tr << ' ' << trends[p].slope_per_day * (x - tbar[p]) * g.scale;
        }
      tr << '\n';
    }
    const std::string df = gp.data("fig1.dat", d.str()), tf = gp.data("fig1_trend.dat", tr.str());
    // Over the points, the other model (the curve over the daily fits, or the daily fits under the
    // curve) as a line with its ±σ band: the products apply either, by the rule of docs/calibration.md.
    std::map<std::string, Series> other;
    for (const auto& p : {"b1", "b2", "b3", "S1", "S2", "S3", "u1", "u2", "u3"})
      other.emplace(p, parameter_series(st, p, o.from, o.to, spline ? "daily" : "spline"));
    std::string of;
    if (other.at("b1").day.size() >= 2) {
      std::ostringstream d2;
      for (std::size_t i = 0; i < other.at("b1").day.size(); ++i) {
        d2 << gp_time(other.at("b1").day[i] + 0.5);
        for (const auto& g : groups)
          for (int k = 1; k <= 3; ++k) {
            const std::string p = std::string(1, g.g) + std::to_string(k);
            d2 << ' ' << (other.at(p).value[i] - trends[p].mean) * g.scale << ' ' << other.at(p).sigma[i] * g.scale;
          }
        d2 << '\n';
      }
      of = gp.data("fig1_other.dat", d2.str());
    }
    std::ostringstream c;
    c << kTimeAxis << day_tics(ref.day.back() - ref.day.front()) << "set multiplot layout 4,1 title '"
      << (spline ? "Fig. 1  Scalar calibration (B-spline curve at 12:00 UTC, ± 1σ) and temperatures"
                 : "Fig. 1  Daily scalar calibration parameters (± 1σ) and temperatures")
      << "' font ',13'\n"
      ;
    int col = 2, ocol = 2;
    for (const auto& g : groups) {
      c << "set ylabel " << quoted(std::string("Δ") + g.label + " [" + g.unit + "]") << "\nplot ";
      if (!of.empty())
        for (int k = 1; k <= 3; ++k, ocol += 2)
          c << of << " using 1:($" << ocol << "-$" << ocol + 1 << "):($" << ocol << "+$" << ocol + 1
            << ") with filledcurves fc rgb '" << kColours[k - 1] << "' fs transparent solid 0.15 noborder notitle, \\\n  " << of
            << " using 1:" << ocol << " with lines lw 1.2 lc rgb '" << kColours[k - 1] << "' "
            << (k == 1 ? std::string("title ") + quoted(spline ? "daily fits ± σ" : "curve ± σ") : std::string("notitle"))
            << ", \\\n  ";
      for (int k = 1; k <= 3; ++k, ++col) {
        const std::string p = std::string(1, g.g) + std::to_string(k);
        const double mean = trends[p].mean;
        const std::string key = p + " (mean " + (g.g == 'S' ? fmt("%.8f", mean) : g.g == 'b' ? fmt("%.3f nT", mean) : fmt("%.5f°", mean)) + ")";
        c << df << " using 1:" << col << ":" << col + 11 << " with yerrorlines pt 7 ps 0.5 lc rgb '" << kColours[k - 1]
          << "' title " << quoted(key)
          << ", " << tf << " using 1:" << col << " with lines dt 2 lw 1.5 lc rgb '" << kColours[k - 1] << "' notitle";
        c << (k < 3 ? ", \\\n  " : "\n");
      }
    }
    c << kLastTimePanel << "set ylabel 'temperature [°C]'\nplot " << df << " using 1:" << col << " with linespoints pt 7 ps 0.5 lc rgb '" << kColours[0]
      << "' title 'sensor', " << df << " using 1:" << col + 1 << " with linespoints pt 7 ps 0.5 lc rgb '" << kColours[1]
      << "' title 'electronics'\nunset multiplot\n";
    gp.figure("fig1_parameters", c.str(), 1000, 1300);
    h.figure("fig1_parameters", "Fig. 1: the nine daily parameters and the sensor and electronics temperatures");
    for (const auto& p : {"b1", "b2", "b3", "S1", "S2", "S3", "u1", "u2", "u3"}) {
      const calib::Trend& t = trends[p];
      t1.push_back({{"param", p}, {"n", t.n}, {"mean", t.mean}, {"slope_per_day", t.slope_per_day},
                    {"slope_sigma_per_day", t.slope_sigma}, {"std_about_trend", t.std_about_trend},
                    {"correlation_t_sensor", t.corr_t_sensor}, {"correlation_t_electronics", t.corr_t_electronics}});
      const char g = p[0];
      // Shown: b in nT, S with its scatter and slope in ppm, u in degrees.
      const double sc = g == 'S' ? 1e6 : 1.0;
      const std::string mean = g == 'S' ? fmt("%.8f", t.mean) : g == 'b' ? fmt("%.4f", t.mean) : fmt("%.6f", t.mean);
      const std::string u = g == 'S' ? " ppm" : g == 'b' ? " nT" : "°";
      t1_rows.push_back({p, mean + (g == 'S' ? "" : u) + " ± " + fmt(g == 'u' ? "%.6f" : "%.4f", t.std_about_trend * sc) + u,
                         fmt("%.3g", t.slope_per_day * sc) + " ± " + fmt("%.2g", t.slope_sigma * sc) + u + "/day",
                         fmt("%.3f", t.corr_t_sensor), fmt("%.3f", t.corr_t_electronics), std::to_string(t.n)});
    }
    h.table("table1", "Table 1: mean ± standard deviation about the linear trend, the trend, and the correlation with temperature",
            {"parameter", "mean ± std about trend", "trend", "corr. T sensor", "corr. T electronics", "days"}, t1_rows);
    // Two temperatures that move together cannot be told apart by a correlation: said, not hidden.
    const double r_te = calib::pearson(ref.t_sensor, ref.t_electronics);
    tables["temperature_correlation"] = r_te;
    if (std::abs(r_te) > 0.99)
      h.p("The sensor and electronics daily mean temperatures are collinear over the period (r = " + fmt("%.4f", r_te) +
          "): their two correlations with each parameter are the same number and cannot say which temperature a "
          "parameter follows.");
  } else {
    res.notes.push_back("Fig. 1 and Table 1: " + std::to_string(n_scalar_usable) + " usable scalar days, at least 3 are needed");
    h.p("Fig. 1 and Table 1 not drawn: " + res.notes.back() + ".");
  }
  tables["table1"] = t1;

  // ---- Euler angles: Fig. 2 and the periodograms ----------------------------------------
  h.h2(spline ? "2. Euler angles between the FGM and the star tracker: the B-spline curve at each segment's middle"
              : "2. Euler angles between the FGM and the star tracker");
  const auto euler_records = st.euler_segments(o.from, o.to);
  const Series& al = ser.at("alpha");
  json t2 = json::array();
  if (al.day.size() >= 3) {
    std::ostringstream d, m;
    std::map<std::string, calib::Trend> trends;
    for (const auto& p : {"alpha", "beta", "gamma"}) trends[p] = trend_of(ser.at(p));
    for (std::size_t i = 0; i < al.day.size(); ++i) {
      d << gp_time(al.day[i]);
      for (const auto& p : {"alpha", "beta", "gamma"})
        d << ' ' << (ser.at(p).value[i] - trends[p].mean) * 3600.0 << ' ' << ser.at(p).sigma[i] * 3600.0;
      d << '\n';
    }
    std::size_t n_mlt = 0;
    for (const auto& rec : euler_records) {
      const auto s = euler::read_segment_record(rec.record);
      if (!s.usable || !std::isfinite(s.ascending_node_mlt_h)) continue;
      const double a = time::TaiTime::parse_iso_utc(s.start_utc).mjd2000_utc(), b = time::TaiTime::parse_iso_utc(s.end_utc).mjd2000_utc();
      m << gp_time(0.5 * (a + b)) << ' ' << s.ascending_node_mlt_h << '\n';
      ++n_mlt;
    }
    const std::string df = gp.data("fig2.dat", d.str());
    // Over the points of the series shown, the other model as a line with its ±σ band: the
    // segments and the curve, both of which the products apply (docs/calibration.md's rule).
    const std::string other_model = spline ? "daily" : "spline";
    std::map<std::string, Series> other;
    for (const auto& p : {"alpha", "beta", "gamma"}) other.emplace(p, parameter_series(st, p, o.from, o.to, other_model));
    std::string of;
    if (other.at("alpha").day.size() >= 2) {
      std::ostringstream d2;
      for (std::size_t i = 0; i < other.at("alpha").day.size(); ++i) {
        d2 << gp_time(other.at("alpha").day[i]);
        for (const auto& p : {"alpha", "beta", "gamma"})
          d2 << ' ' << (other.at(p).value[i] - trends[p].mean) * 3600.0 << ' ' << other.at(p).sigma[i] * 3600.0;
        d2 << '\n';
      }
      of = gp.data("fig2_other.dat", d2.str());
    }
    std::ostringstream c;
    c << kTimeAxis << day_tics(al.day.back() - al.day.front()) << "set multiplot layout 4,1 title 'Fig. 2  Euler angles (3-2-3, star tracker → FGM) "
      << (spline ? "of the B-spline curve, at the middle of each segment" : "per segment") << ", ± σ"
      << (of.empty() ? "" : spline ? "; line and band: the segments" : "; line and band: the B-spline curve") << "' font ',13'\n";
    int col = 2, k = 0;
    for (const char* p : {"alpha", "beta", "gamma"}) {
      const char* greek = k == 0 ? "α" : k == 1 ? "β" : "γ";
      c << "set ylabel " << quoted(std::string("Δ") + greek + " [arcsec]") << "\nplot ";
      if (!of.empty())
        c << of << " using 1:($" << col << "-$" << col + 1 << "):($" << col << "+$" << col + 1 << ") with filledcurves fc rgb '"
          << kColours[k] << "' fs transparent solid 0.18 noborder notitle, \\\n  " << of << " using 1:" << col
          << " with lines lw 1.5 lc rgb '" << kColours[k] << "' title " << quoted(spline ? "segments ± σ" : "curve ± σ") << ", \\\n  ";
      c << df << " using 1:" << col << ":" << col + 1 << " with yerrorbars pt 7 ps 0.6 lc rgb '" << kColours[k] << "' title "
        << quoted(std::string(greek) + (spline ? " curve" : " segments") + " (mean " + fmt("%.6f°", trends[p].mean) + ", scatter " +
                  fmt("%.2f″", trends[p].std_about_trend * 3600.0) + ")")
        << "\n";
      col += 2;
      ++k;
    }
    if (n_mlt > 0) {
      const std::string mf = gp.data("fig2_mlt.dat", m.str());
      c << kLastTimePanel << "set ylabel 'MLT of ascending node [h]'\nset yrange [0:24]\nset ytics 0,6,24\nplot " << mf
        << " using 1:2 with points pt 7 ps 0.6 lc rgb '#555555' title 'magnetic local time of the ascending equator crossing'\n";
    } else {
      c << kLastTimePanel << "set ylabel 'MLT [h]'\nset yrange [0:24]\nplot 100 title 'no ascending equator crossing in the segments'\n";
    }
    c << "unset multiplot\n";
    gp.figure("fig2_euler", c.str(), 1000, 1200);
    h.figure("fig2_euler", spline ? "Fig. 2: α, β, γ of the B-spline curve at each segment's middle with σ bars (with the "
                                    "along-track correlation), and the magnetic local time of the ascending node"
                                  : "Fig. 2: α, β, γ per segment with σ bars, and the magnetic local time of the ascending node");
    for (const char* p : {"alpha", "beta", "gamma"}) {
      const auto& t = trends[p];
      json row = {{"param", p}, {"n", t.n}, {"mean", t.mean}, {"slope_per_day", t.slope_per_day},
                  {"slope_sigma_per_day", t.slope_sigma}, {"std_about_trend", t.std_about_trend}, {"periodogram", nullptr}};
      t2.push_back(row);
    }
    if (al.day.size() >= 6) {
      std::ostringstream c2;
      c2 << "set multiplot layout 3,1 title 'Fig. 2b  Lomb–Scargle periodograms of the Euler angles' font ',13'\n"
         << "set grid lc rgb '#dddddd'\nset xlabel 'period [days]'\nset ylabel 'normalised power'\nset lmargin 12\nset key top left font ',9'\n"
         << "set yrange [0:*]\n";
      for (int e = 0; e < 3; ++e) {
        const char* p = e == 0 ? "alpha" : e == 1 ? "beta" : "gamma";
        const char* greek = e == 0 ? "α" : e == 1 ? "β" : "γ";
        const euler::Periodogram pg = periodogram_of(ser.at(p));
        std::ostringstream d2;
        for (std::size_t i = 0; i < pg.periods_days.size(); ++i) d2 << pg.periods_days[i] << ' ' << pg.powers[i] << '\n';
        const std::string f = gp.data(std::string("fig2b_") + p + ".dat", d2.str());
        // The strongest period and its significance in the panel's title (no label over the curve):
        // significant at a false-alarm probability below 1 %.
        const bool significant = pg.false_alarm < 0.01;
        c2 << "set arrow 1 from " << pg.period_days << ", graph 0 to " << pg.period_days << ", graph 1 nohead dt 2 lc rgb '#888888'\n"
           << "set title " << quoted(std::string(greek) + ": strongest period " + fmt("%.1f", pg.period_days) + " days, false-alarm probability " +
                                     fmt("%.2g", pg.false_alarm) + (significant ? " (significant)" : " (not significant: no period found)"))
           << " font ',10'\n"
           << "plot " << f << " using 1:2 with lines lw 1.5 lc rgb '" << kColours[e] << "' title " << quoted(greek) << "\n";
        t2[e]["periodogram"] = {{"period_days", pg.period_days}, {"power", pg.power}, {"false_alarm", pg.false_alarm}};
      }
      c2 << "unset multiplot\n";
      gp.figure("fig2b_periodogram", c2.str(), 1000, 900);
      h.figure("fig2b_periodogram", "Fig. 2b: periodogram of each angle, the strongest period marked with its false-alarm "
                                    "probability (a period is significant below 1 %)");
    } else {
      res.notes.push_back("Fig. 2b: " + std::to_string(al.day.size()) + " usable segments, a periodogram needs 6");
      h.p("Periodograms not drawn: " + res.notes.back() + ".");
    }
    std::vector<std::vector<std::string>> rows;
    for (const auto& r : t2) {
      const json& pg = r["periodogram"];
      rows.push_back({r["param"].get<std::string>(), fmt("%.7f", r["mean"].get<double>()) + "°",
                      fmt("%.3f", r["std_about_trend"].get<double>() * 3600.0) + "″",
                      fmt("%.3g", r["slope_per_day"].get<double>() * 3600.0) + " ± " + fmt("%.2g", r["slope_sigma_per_day"].get<double>() * 3600.0) + "″/day",
                      pg.is_null() ? "-" : fmt("%.1f", pg["period_days"].get<double>()) + " d",
                      pg.is_null() ? "-" : fmt("%.2g", pg["false_alarm"].get<double>()), std::to_string(r["n"].get<std::size_t>())});
    }
    h.table("table2", "Table 2: Euler angles over the period: mean, scatter about the trend, trend, strongest period",
            {"angle", "mean", "std about trend", "trend", "strongest period", "false alarm", "segments"}, rows);
  } else {
    res.notes.push_back("Fig. 2: " + std::to_string(al.day.size()) + " usable Euler segments, at least 3 are needed");
    h.p("Fig. 2 not drawn: " + res.notes.back() + ".");
  }
  tables["table2"] = t2;

  // ---- Residuals: Figs. 3 and 4 ---------------------------------------------------------
  h.h2("3. Residuals of the calibrated data");
  std::map<std::string, std::map<std::string, Pooled>> pooled;  // kind → component
  for (const auto& rec : euler_records) {
    if (!rec.record.value("usable", false) || !rec.record.contains("residuals")) continue;
    for (const char* kind : {"model", "vfm"}) {
      if (!rec.record["residuals"].contains(kind)) continue;
      for (const auto& [comp, a] : rec.record["residuals"][kind].items()) pooled[kind][comp].add(a);
    }
  }
  json t3 = json::object();
  std::vector<std::vector<std::string>> rows3;
  for (const char* kind : {"model", "vfm"}) {
    const bool model = std::string(kind) == "model";
    const std::string stem = model ? "fig3_residuals_model" : "fig4_residuals_vfm";
    const std::string title = model ? "Fig. 3  Residuals against the reference model (N, E, C, F)"
                                    : "Fig. 4  Residuals against the VFM (N, E, C, F)";
    auto& comps = pooled[kind];
    bool any = false;
    for (const auto& [c, p] : comps) any = any || p.n > 0;
    if (!any) {
      res.notes.push_back(std::string(model ? "Fig. 3" : "Fig. 4") + ": no residuals stored against the " + (model ? "model" : "VFM"));
      h.p(res.notes.back() + ".");
      continue;
    }
    histogram_figure(gp, stem, title, comps);
    h.figure(stem, model ? "Fig. 3: residuals of the calibrated FGM data against the reference model, quiet times"
                         : "Fig. 4: residuals of the calibrated FGM data against the VFM");
    for (const char* c : {"N", "E", "C", "F"}) {
      const Pooled& p = comps[c];
      t3[kind][c] = {{"n", p.n}, {"mean", p.mean()}, {"std", p.sd()}, {"rms", pooled_rms(p)}};
      rows3.push_back({std::string(model ? "model " : "VFM ") + c, fmt("%.0f", p.n), fmt("%.3f", p.mean()), fmt("%.3f", p.sd()),
                       fmt("%.3f", pooled_rms(p))});
    }
  }
  if (!rows3.empty()) h.table("table3", "Table 3: residual statistics over all usable segments", {"residual", "n", "μ [nT]", "σ [nT]", "rms [nT]"}, rows3);
  tables["residuals"] = t3;

  // ---- Inversions: distribution maps, Figs. 6 and 7, tables -----------------------------
  const auto inversions = st.inversions(o.from, o.to);
  json t4 = json::array();
  if (inversions.empty()) {
    res.notes.push_back("Figs. 5-7 and Tables 4-5: no joint inversion stored in the period (fgmcal invert --db stores one)");
    h.p(res.notes.back() + ".");
  } else {
    h.h2("4. Joint inversions");
    std::vector<std::vector<std::string>> rows, mis_rows;
    std::ostringstream c6, c7;
    const std::size_t n_inv = inversions.size();
    c6 << "set multiplot layout " << n_inv << ",2 title 'Fig. 6  B_r residuals of the stored models' font ',13'\n"
       << "set style fill solid 0.6 border lc rgb '#444444'\nset grid lc rgb '#dddddd'\nunset key\nset xlabel 'B_r residual [nT]'\nset ylabel 'count'\n";
    c7 << "set multiplot layout 2,1 title 'Fig. 7  Lowes–Mauersberger spectra and degree correlation' font ',13'\n"
       << "set grid lc rgb '#dddddd'\nset key top right font ',9'\nset lmargin 12\n";
    std::ostringstream p7a, p7b;
    std::set<std::string> ref_labels;
    int idx = 0;
    for (const auto& inv : inversions) {
      const json& r = inv.report;
      // Named by the days its data cover (inclusive), else by the period it was configured for.
      const json dp = r.value("data_period", json::object());
      const std::string tag = inv.name + " " +
                              (dp.value("first", std::string()).empty()
                                   ? inv.period_start + "–" + inv.period_end + " (configured, end exclusive)"
                                   : dp.value("first", std::string()) + " to " + dp.value("last", std::string()));
      json row = {{"name", inv.name}, {"period_start", inv.period_start}, {"period_end", inv.period_end}, {"euler_deg", inv.euler_deg},
                  {"sigma_arcsec", inv.sigma_arcsec}, {"sigma_correlated_arcsec", r.value("sigma_correlated_arcsec", json())},
                  {"n_data", r.value("n_data", json())}, {"converged", inv.converged}};
      t4.push_back(row);
      std::string ang;
      for (int k = 0; k < 3; ++k) {
        ang += fmt("%.6f", inv.euler_deg[k]) + "° ± " + fmt("%.2f", inv.sigma_arcsec[k]) + "″";
        if (r.contains("sigma_correlated_arcsec") && r["sigma_correlated_arcsec"].is_array())
          ang += " (" + fmt("%.2f", r["sigma_correlated_arcsec"][k].get<double>()) + "″ corr.)";
        if (k < 2) ang += "; ";
      }
      const json nd = r.value("n_data", json::object());
      rows.push_back({tag, ang, std::to_string(nd.value("mss1_vector", 0)), std::to_string(nd.value("swarm_vector", 0)),
                      std::to_string(nd.value("swarm_scalar", 0)), inv.converged ? "yes" : "no"});
      if (r.contains("misfit")) {
        for (const auto& [sat, comps] : r["misfit"].items())
          for (const auto& [comp, a] : comps.items())
            mis_rows.push_back({tag + " " + sat + " " + comp, fmt("%.0f", a.value("n", 0.0)), fmt("%.3f", a.value("mean", NAN)),
                                fmt("%.3f", a.value("std", NAN)), fmt("%.3f", a.value("rms", NAN))});
      }
      // Fig. 6: MSS-1 and Swarm B_r.
      for (const char* sat : {"MSS-1", "Swarm"}) {
        Pooled p;
        if (r.contains("misfit") && r["misfit"].contains(sat) && r["misfit"][sat].contains("B_r")) p.add(r["misfit"][sat]["B_r"]);
        if (p.counts.empty() || p.n == 0) {
          c6 << "set title " << quoted(std::string(sat) + " B_r, " + tag + ": no data") << "\nunset label 1\nset xrange [-1:1]\nset yrange [0:1]\nplot 2\n";
          continue;
        }
        std::ostringstream d;
        for (std::size_t i = 0; i < p.counts.size(); ++i) d << p.bin_min + (i + 0.5) * p.bin_width << ' ' << p.counts[i] << '\n';
        const std::string f = gp.data("fig6_" + std::to_string(idx) + "_" + sat + ".dat", d.str());
        const double half = central_half_width(p);
        c6 << "set title " << quoted(std::string(sat) + " B_r, " + tag) << "\nset xrange [" << -half << ":" << half << "]\nset yrange [0:*]\n"
           << "set label 1 " << text("μ = " + fmt("%.3f", p.mean()) + " nT\nσ = " + fmt("%.3f", p.sd()) + " nT\nn = " + fmt("%.0f", p.n))
           << " at graph 0.03, graph 0.9 left front font ',9'\nplot " << f << " using 1:2:(" << p.bin_width << ") with boxes lc rgb '"
           << kColours[idx % 3] << "'\n";
      }
      // Fig. 7: R_n of the model and of the references; ρ_n against each reference.
      if (r.contains("spectrum") && r["spectrum"].is_array() && !r["spectrum"].empty()) {
        std::ostringstream d;
        std::vector<std::string> labels;
        for (const auto& [k, v] : r["spectrum"][0].items())
          if (k.rfind("R_n_", 0) == 0) labels.push_back(k.substr(4));
        for (const auto& row7 : r["spectrum"]) {
          d << row7.value("n", 0) << ' ' << row7.value("R_n", NAN);
          for (const auto& l : labels) {
            const json& v = row7.value("R_n_" + l, json());
            const json& rho = row7.value("rho_" + l, json());
            d << ' ' << (v.is_number() ? v.get<double>() : NAN) << ' ' << (rho.is_number() ? rho.get<double>() : NAN);
          }
          d << '\n';
        }
        const std::string f = gp.data("fig7_" + std::to_string(idx) + ".dat", d.str());
        p7a << (p7a.tellp() > 0 ? ", \\\n  " : "") << f << " using 1:2 with linespoints pt 7 ps 0.6 lw 1.5 lc rgb '" << kColours[idx % 3]
            << "' title " << quoted(tag);
        int col = 3, r = 0;
        static const char* kRefColours[3] = {"#444444", "#9467bd", "#8c564b"};
        for (const auto& l : labels) {
          // Each reference its own dash and colour; against it, ρ_n in the inversion's colour with that dash.
          if (!ref_labels.count(l)) {
            p7a << ", \\\n  " << f << " using 1:" << col << " with lines dt " << r + 2 << " lw 1.5 lc rgb '" << kRefColours[r % 3]
                << "' title " << quoted(l);
            ref_labels.insert(l);
          }
          p7b << (p7b.tellp() > 0 ? ", \\\n  " : "") << f << " using 1:" << col + 1 << " with linespoints dt " << r + 1
              << " pt " << 7 + 2 * r << " ps 0.7 lc rgb '" << kColours[idx % 3] << "' title " << quoted(tag + " vs " + l);
          col += 2;
          ++r;
        }
      }
      ++idx;
    }
    c6 << "unset multiplot\n";
    gp.figure("fig6_br_residuals", c6.str(), 1000, static_cast<int>(380 * n_inv + 80));
    h.figure("fig6_br_residuals", "Fig. 6: B_r residual histograms of each stored model, MSS-1 and Swarm");
    if (p7a.tellp() > 0) {
      c7 << "set logscale y\nset format y '10^{%L}'\nset xlabel 'degree n'\nset ylabel 'R_n [nT^2]'\nplot " << p7a.str() << "\n"
         << "unset logscale y\nset format y '%g'\nset yrange [*:1.001]\nset ylabel 'degree correlation ρ_n'\nplot " << p7b.str() << "\n";
      c7 << "unset multiplot\n";
      gp.figure("fig7_spectra", c7.str(), 1000, 900);
      h.figure("fig7_spectra", "Fig. 7: Lowes–Mauersberger spectra of the stored models and the reference, and their degree correlation");
    }
    // The data distribution of each inversion, from its residuals file.
    idx = 0;
    for (const auto& inv : inversions) {
      const std::string file = inv.report.value("residuals_file", std::string());
      const std::string stem = "fig5_distribution_" + std::to_string(idx++);
      if (file.empty() || !fs::exists(file)) {
        res.notes.push_back("data distribution of " + inv.name + ": residuals file " + (file.empty() ? "not recorded" : file + " missing"));
        h.p(res.notes.back() + ".");
        continue;
      }
      std::ifstream in(file);
      std::string line;
      std::getline(in, line);
      std::map<std::string, std::ostringstream> by;
      std::map<std::string, std::size_t> count;
      for (std::size_t i = 0; std::getline(in, line); ++i) {
        const auto a = line.find(','), b = line.find(',', a + 1), c = line.find(',', b + 1), d = line.find(',', c + 1);
        if (d == std::string::npos) continue;
        const std::string kind = line.substr(0, a);
        if (count[kind]++ % 4 != 0) continue;  // a quarter of the points draws the same map
        by[kind] << line.substr(c + 1, d - c - 1) << ' ' << line.substr(b + 1, c - b - 1) << '\n';
      }
      std::ostringstream c5;
      c5 << "set multiplot layout 1,3 title " << quoted("Data distribution of " + inv.name + " " + inv.period_start + "–" + inv.period_end)
         << " font ',13'\nset xrange [-180:180]\nset yrange [-90:90]\nset xtics 60\nset ytics 30\nset grid lc rgb '#dddddd'\n"
         << "set xlabel 'longitude [deg]'\nset ylabel 'latitude [deg]'\nunset key\nset size ratio 0.5\n";
      int k = 0;
      for (const auto& [kind, title] : std::vector<std::pair<std::string, std::string>>{
               {"MSS-1", "MSS-1 vector"}, {"Swarm", "Swarm vector"}, {"Swarm_F", "Swarm scalar"}}) {
        if (!by.count(kind)) {
          c5 << "set title " << quoted(title + ": none") << "\nplot 1000\n";
          continue;
        }
        const std::string f = gp.data(stem + "_" + std::to_string(k) + ".dat", by[kind].str());
        c5 << "set title " << quoted(title + " (" + std::to_string(count[kind]) + ")") << "\nplot " << f
           << " using 1:2 with dots lc rgb '" << kColours[k] << "'\n";
        ++k;
      }
      c5 << "unset multiplot\n";
      gp.figure(stem, c5.str(), 1200, 360);
      h.figure(stem, "Data distribution of " + inv.name + ": MSS-1 vector data below 41° latitude, Swarm vector and scalar data");
    }
    h.table("table4", "Table 4: Euler angles of the joint inversions (± formal σ, and σ corrected for along-track correlation)",
            {"inversion", "α; β; γ", "MSS-1 vector", "Swarm vector", "Swarm scalar", "converged"}, rows);
    if (!mis_rows.empty())
      h.table("table5", "Table 5: misfit of the joint inversions per data class", {"class", "n", "mean [nT]", "std [nT]", "rms [nT]"}, mis_rows);
  }
  tables["inversions"] = t4;

  // ---- Render, then the page ------------------------------------------------------------
  res.warnings = gp.render(out, o.pdf ? "report.pdf" : "");
  for (const auto& e : fs::directory_iterator(out)) {
    const auto ext = e.path().extension();
    if (ext == ".svg" || ext == ".png") res.figures.push_back(e.path());
  }
  std::sort(res.figures.begin(), res.figures.end());
  // The period: as asked, else the span of the stored days and segments.
  std::string first = o.from, last;
  for (const auto& r : scalar_records) {
    if (first.empty() || r.date < first) first = r.date;
    last = std::max(last, r.date);
  }
  for (const auto& r : euler_records) {
    if (first.empty() || r.start_utc.substr(0, 10) < first) first = r.start_utc.substr(0, 10);
    last = std::max(last, r.start_utc.substr(0, 10));
  }
  const std::string period = first.empty() ? std::string("no days stored")
                             : o.to.empty() ? first + " to " + last + " (inclusive)"
                                            : first + " to " + o.to + " (exclusive)";
  std::ostringstream page;
  page << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>fgmcal calibration report</title>\n<style>\n"
       << "body{font-family:'DejaVu Sans',sans-serif;max-width:1060px;margin:2em auto;color:#222;line-height:1.4}\n"
       << "h1{font-size:1.6em}h2{font-size:1.25em;margin-top:2em;border-bottom:1px solid #ccc}\n"
       << "figure{margin:1em 0}img{width:100%;border:1px solid #eee}figcaption{font-size:.9em;color:#555}\n"
       << "table{border-collapse:collapse;margin:1em 0;font-size:.9em}caption{text-align:left;font-weight:bold;padding:.3em 0}\n"
       << "th,td{border:1px solid #ccc;padding:.25em .6em}td{text-align:right;font-variant-numeric:tabular-nums}"
       << "thead th{background:#f3f3f3}\n.note{color:#8a5a00}\n</style></head><body>\n"
       << "<h1>FGM in-flight calibration report</h1>\n<p>Period: " << html_escape(period) << ". Generated "
       << html_escape(time::now_utc()) << " by " << kSoftware << " from the stored history alone. Numbers for scripts: <a href=\"report.json\">report.json</a>"
       << (o.pdf ? "; all figures as one PDF: <a href=\"report.pdf\">report.pdf</a>" : "") << ".</p>\n"
       << h.b.str();
  if (!res.notes.empty()) {
    page << "<h2>Not shown</h2>\n<ul class=\"note\">";
    for (const auto& n : res.notes) page << "<li>" << html_escape(n) << "</li>";
    page << "</ul>\n";
  }
  page << "</body></html>\n";
  res.html = out / "report.html";
  files::write_atomic(res.html.string(), page.str());
  tables["notes"] = res.notes;
  // The period as asked, else the span of the stored days and segments (to: the last day, inclusive).
  tables["period"] = {{"from", first}, {"to", o.to.empty() ? last : o.to}, {"to_inclusive", o.to.empty()}};
  res.json = out / "report.json";
  files::write_atomic(res.json.string(), tables.dump(1) + "\n");
  if (o.pdf) res.pdf = out / "report.pdf";
  res.tables = tables;
  return res;
}

}  // namespace fgmcal::report
