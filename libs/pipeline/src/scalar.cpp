// The scalar-calibration service (see scalar.hpp).
#include "fgmcal/pipeline/scalar.hpp"

#include <map>

#include "fgmcal/version.hpp"

namespace fgmcal::pipeline {

Scalar::Scalar(const config::Config& c, zmq::context_t* shared)
    : Service(c, "scalar", c.endpoints.scalar, {c.endpoints.ingest}, {bus::topic::day_complete, bus::topic::late_data},
              shared),
      pre_(auxdata::Preflight::read(c.paths.preflight)) {
  o_.scalar.time_shift = c.scalar.time_shift;
  o_.scalar.hk_coupling = c.scalar.hk_coupling;
  o_.scalar.temperature_terms = c.scalar.temperature_terms;
  o_.scalar.huber_k = c.scalar.huber_k;
  o_.scalar.min_pairs = c.scalar.min_pairs;
}

void Scalar::work(const bus::Message*) {
  std::map<std::string, long> done;  // date → the ingest revision its result was computed from
  for (const auto& s : store_.scalar_revisions()) done[s.key] = s.source_revision;
  for (const auto& d : store_.ingest_days()) {
    if (stop_requested()) return;
    if (!d.complete) continue;
    // Fresh when computed from the day's current revision (data arriving meanwhile raise it).
    const auto it = done.find(d.date);
    if (it != done.end() && it->second >= d.revision) continue;
    attempt("scalar_day", d.date, [&] {
      const auto data = dataset::load_archive({cfg_.archive_file(d.date)});
      const double day = time::TaiTime::parse_iso_utc(d.date).mjd2000_utc();
      const calib::DayResult r = calib::calibrate_day(data, pre_, o_, day);
      store_.put_scalar({d.date, calib::day_json(r, o_.scalar), kSoftware, cfg_.hash(), time::now_utc(), d.revision});
      pub_.publish(bus::ScalarDone{d.date, r.fit.usable});
      unit_done("scalar_day", d.date);
      if (r.fit.usable) {
        spdlog::info("event=scalar_done date={} usable=true rms_nT={:.4f}", d.date, r.fit.rms_nT);
      } else {
        spdlog::info("event=scalar_done date={} usable=false reason=\"{}\"", d.date, r.fit.reason);
      }
    });
  }
}

}  // namespace fgmcal::pipeline
