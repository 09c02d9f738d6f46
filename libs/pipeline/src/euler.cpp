// The Euler-estimation service (see euler.hpp).
#include "fgmcal/pipeline/euler.hpp"

#include <map>

#include "dates.hpp"
#include "fgmcal/geomag/io.hpp"
#include "fgmcal/version.hpp"

namespace fgmcal::pipeline {

Euler::Euler(const config::Config& c, zmq::context_t* shared)
    : Service(c, "euler", c.endpoints.euler, {c.endpoints.scalar, c.endpoints.ingest},
              {bus::topic::scalar_done, bus::topic::indices}, shared),
      pre_(auxdata::Preflight::read(c.paths.preflight)),
      model_(geomag::FieldModel::load(geomag::resolve_models(c.euler.models, c.paths.models))) {
  o_.segment_days = c.euler.segment_days;
  o_.selection = euler::Selection::preset(c.euler.selection);
  o_.selection_name = c.euler.selection;
  o_.euler.external_dst = c.euler.external == "dst";
  o_.geometry.model_nmax = c.euler.model_nmax;
}

void Euler::work(const bus::Message*) {
  const auto scal = store_.scalar_revisions();
  if (scal.empty()) return;
  std::map<std::string, long> computed;  // date → revision of its scalar result
  for (const auto& s : scal) computed[s.key] = s.revision;
  std::map<std::string, long> done;  // segment start → the newest input revision it was computed from
  for (const auto& e : store_.euler_revisions()) done[e.key] = e.source_revision;
  // Index files read after a segment was computed may change its selection: recompute then.
  long indices = 0;
  for (const auto& f : store_.index_files()) indices = std::max(indices, f.revision);
  bool computed_any = false;
  const double first = time::TaiTime::parse_iso_utc(scal.front().key).mjd2000_utc();
  const double last = time::TaiTime::parse_iso_utc(scal.back().key).mjd2000_utc() + 1.0;
  for (double a = first; a + o_.segment_days <= last + 1e-9; a += o_.segment_days) {
    if (stop_requested()) return;
    const double b = a + o_.segment_days;
    std::vector<std::string> dates;
    long newest = indices;
    bool all = true;
    for (double d = a; d < b - 1e-9; d += 1.0) {
      const std::string date = dates::of_mjd2000(d);
      dates.push_back(date);
      const auto it = computed.find(date);
      if (it == computed.end()) {
        all = false;
        break;
      }
      newest = std::max(newest, it->second);
    }
    if (!all) continue;
    const std::string start = time::TaiTime::from_mjd2000_utc(a).iso_utc(0);
    const auto it = done.find(start);
    if (it != done.end() && it->second >= newest) continue;
    computed_any |= attempt("euler_segment", start, [&] { run_segment(a, b, dates, start, newest); });
  }
  if (computed_any) store_periodograms();
}

// The periodogram of each angle's series so far (usable segments, at their mid-times).
void Euler::store_periodograms() {
  std::vector<double> t;
  std::array<std::vector<double>, 3> y;
  for (const auto& s : store_.euler_angles()) {
    t.push_back(0.5 * (time::TaiTime::parse_iso_utc(s.start_utc).mjd2000_utc() +
                       time::TaiTime::parse_iso_utc(s.end_utc).mjd2000_utc()));
    for (int k = 0; k < 3; ++k) y[k].push_back(s.euler_deg[k]);
  }
  if (t.size() < 6) return;
  const double span = t.back() - t.front();
  const char* names[3] = {"alpha", "beta", "gamma"};
  for (int k = 0; k < 3; ++k) {
    const euler::Periodogram p = euler::lomb_scargle(t, y[k], std::max(2.5 * o_.segment_days, 2.0), std::max(span, 3.0 * o_.segment_days));
    store_.put_periodogram({names[k], static_cast<long>(t.size()), p.period_days, p.power, p.false_alarm, ""});
  }
}

void Euler::run_segment(double a, double b, const std::vector<std::string>& dates, const std::string& start,
                        long source_revision) {
  std::vector<std::string> files;
  for (const auto& d : dates) files.push_back(cfg_.archive_file(d));
  const auto data = dataset::load_archive(files);
  euler::ScalarByDay scalar;
  for (const auto& d : dates) {
    const auto s = store_.scalar(d);
    if (s) {
      const auto p = calib::parameters_by_day(nlohmann::json::array({s->record}));
      scalar.insert(p.begin(), p.end());
    }
  }
  auxdata::GeomagneticIndices idx;
  for (const auto& r : idx.add_folder(cfg_.paths.indices)) {
    for (const auto& p : r.problems) log_.warn("index_file_problem", "{}", p);
  }
  const euler::SegmentResult seg = euler::run_segment(data, scalar, pre_, model_, idx, a, b, o_, nullptr, nullptr, nullptr);
  const nlohmann::json rec = euler::segment_json(seg);
  const std::string end = rec["end_utc"];
  store_.put_euler({start, end, rec, rec.value("residuals", nlohmann::json::object()), kSoftware, cfg_.hash(), time::now_utc(),
                    source_revision});
  unit_done("euler_segment", start);
  pub_.publish(bus::EulerDone{start, end, seg.fit.usable});
  if (seg.fit.usable) {
    spdlog::info("event=euler_done start={} usable=true alpha={:.7f} beta={:.7f} gamma={:.7f}", start, seg.fit.euler_deg[0],
                 seg.fit.euler_deg[1], seg.fit.euler_deg[2]);
  } else {
    spdlog::info("event=euler_done start={} usable=false reason=\"{}\"", start, seg.fit.reason);
  }
}

}  // namespace fgmcal::pipeline
