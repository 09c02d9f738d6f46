// A day's geometry, computed once and shared (see day_geometry.hpp).
#include "fgmcal/euler/day_geometry.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <optional>
#include <stdexcept>
#include <string_view>

#include <Eigen/Geometry>

#include "fgmcal/core/rotation.hpp"
#include "fgmcal/core/sha256.hpp"
#include "fgmcal/core/time.hpp"
#include "fgmcal/euler/euler.hpp"

namespace fgmcal::euler {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kEps = 1e-6;  // [s] a sample this close to the time is "at" it
constexpr char kMagic[16] = {'F', 'G', 'M', 'C', 'A', 'L', '-', 'G', 'E', 'O', 'M', 'E', 'T', 'R', 'Y', '\n'};
static_assert(sizeof(GeometryRow) == 17 * sizeof(double), "GeometryRow is 17 doubles, no padding");

// Moves all n octets at offset `at` with pread or pwrite (`op`), retrying partial transfers and EINTR.
template <class Op, class Octet>
bool all_at(Op op, int fd, Octet* p, std::size_t n, std::uint64_t at) {
  while (n > 0) {
    const ssize_t k = op(fd, p, n, static_cast<off_t>(at));
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) return false;
    p += k;
    n -= static_cast<std::size_t>(k);
    at += static_cast<std::uint64_t>(k);
  }
  return true;
}

bool write_all(int fd, const void* p, std::size_t n, std::uint64_t at) {
  return all_at([](int f, const char* c, std::size_t m, off_t o) { return ::pwrite(f, c, m, o); }, fd,
                static_cast<const char*>(p), n, at);
}

bool read_all(int fd, void* p, std::size_t n, std::uint64_t at) {
  return all_at([](int f, char* c, std::size_t m, off_t o) { return ::pread(f, c, m, o); }, fd, static_cast<char*>(p), n, at);
}

std::string make_key(const DayGeometry::Spec& s) {
  const dataset::Dataset& d = *s.data;
  char b[512];
  std::snprintf(b, sizeof b,
                "{\"layout\":%d,\"row_octets\":%zu,\"chunk_rows\":%zu,\"rows\":[%zu,\"%a\",\"%a\"],\"archive_octets\":%llu,"
                "\"archive_mtime_ns\":%lld,"
                "\"time_shift_s\":\"%a\",\"model_sha256\":\"%s\",\"model_nmax\":%d,\"node_spacing_s\":\"%a\","
                "\"eop\":\"none: zero polar motion and UT1-UTC (ICD 1)\"",
                kGeometryLayout, sizeof(GeometryRow), kGeometryChunkRows, s.i1 - s.i0, s.i1 > s.i0 ? d.fgm[s.i0].t : 0.0,
                s.i1 > s.i0 ? d.fgm[s.i1 - 1].t : 0.0, static_cast<unsigned long long>(d.archive_octets),
                static_cast<long long>(d.archive_mtime_ns), s.time_shift_s,
                s.model ? s.model_id.c_str() : "none", s.model_nmax, s.node_spacing_s);
  return std::string(b) + "}";
}

std::atomic<unsigned> g_tmp_counter{0};

// The acceleration in the Earth-fixed frame [m/s²]: two-body and J2 gravity (EGM2008's GM, J2,
// a), Coriolis and centrifugal terms of the Earth's rotation about its z axis.
Vec3 orbit_acceleration(const Vec3& r, const Vec3& v) {
  constexpr double gm = 3.986004418e14, j2 = 1.08262982e-3, re = 6378137.0, w = 7.292115e-5;
  const double r2 = r.squaredNorm(), rn = std::sqrt(r2), z2 = r.z() * r.z() / r2;
  const double k = 1.5 * j2 * re * re / r2;
  Vec3 a = -gm / (r2 * rn) * r;
  a.x() += -gm * r.x() / (r2 * rn) * k * (1.0 - 5.0 * z2);
  a.y() += -gm * r.y() / (r2 * rn) * k * (1.0 - 5.0 * z2);
  a.z() += -gm * r.z() / (r2 * rn) * k * (3.0 - 5.0 * z2);
  const Vec3 om(0.0, 0.0, w);
  return a - 2.0 * om.cross(v) - om.cross(om.cross(r));
}

// The position dt [s] after a GPS state (r, v), by RK4 in steps of at most 10 s.
Vec3 propagate(Vec3 r, Vec3 v, double dt) {
  const int steps = std::max(1, static_cast<int>(std::ceil(std::abs(dt) / 10.0)));
  const double h = dt / steps;
  for (int s = 0; s < steps; ++s) {
    const Vec3 a1 = orbit_acceleration(r, v);
    const Vec3 r2 = r + 0.5 * h * v, v2 = v + 0.5 * h * a1;
    const Vec3 a2 = orbit_acceleration(r2, v2);
    const Vec3 r3 = r + 0.5 * h * v2, v3 = v + 0.5 * h * a2;
    const Vec3 a3 = orbit_acceleration(r3, v3);
    const Vec3 r4 = r + h * v3, v4 = v + h * a3;
    const Vec3 a4 = orbit_acceleration(r4, v4);
    r += h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4);
    v += h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
  }
  return r;
}

}  // namespace

RowComputer::RowComputer(const dataset::Dataset& d, double t_first)
    : d_(d),
      ia_(dataset::lower_index(d.asc, t_first - kGeometryLookbackS)),
      ig_(dataset::lower_index(d.gps, t_first - kGeometryLookbackS)) {
  if (ia_ >= d.asc.size() && !d.asc.empty()) ia_ = d.asc.size() - 1;
  if (ig_ >= d.gps.size() && !d.gps.empty()) ig_ = d.gps.size() - 1;
}

void RowComputer::compute(std::size_t i, double time_shift_s, GeometryRow& out) {
  const dataset::FgmSample& f = d_.fgm[i];
  const double t = f.t + time_shift_s;  // the FGM samples the field δ after its tag
  const auto whole = static_cast<std::int64_t>(std::floor(f.t));
  const time::TaiTime te = time::TaiTime::from_seconds(whole, f.t - static_cast<double>(whole)).plus_seconds(time_shift_s);

  // Attitude: the sample at the time, or slerp between its neighbours.
  const auto& asc = d_.asc;
  for (double& v : out.q_crf_asc) v = kNaN;
  out.attitude_gap_s = kNaN;
  while (ia_ + 1 < asc.size() && asc[ia_ + 1].t <= t + kEps) ++ia_;
  if (!asc.empty() && asc[ia_].t <= t + kEps) {
    const auto& a0 = asc[ia_];
    rotation::Quaternion q{a0.q[0], a0.q[1], a0.q[2], a0.q[3]};
    bool have = true;
    if (std::abs(a0.t - t) <= kEps) {
      out.attitude_gap_s = 0.0;
    } else if (ia_ + 1 < asc.size()) {
      const auto& a1 = asc[ia_ + 1];
      out.attitude_gap_s = a1.t - a0.t;
      q = rotation::slerp(q, {a1.q[0], a1.q[1], a1.q[2], a1.q[3]}, (t - a0.t) / (a1.t - a0.t));
    } else {
      have = false;
    }
    if (have) {
      out.q_crf_asc[0] = q.q0;
      out.q_crf_asc[1] = q.q1;
      out.q_crf_asc[2] = q.q2;
      out.q_crf_asc[3] = q.q3;
    }
  }

  // Position: the GPS sample at the time, cubic Hermite with the velocities between two samples
  // at most 2 kPositionReachS apart, else propagated from the nearest within kPositionReachS.
  const auto& gps = d_.gps;
  for (double& v : out.r_itrf_m) v = kNaN;
  out.position_gap_s = kNaN;
  out.position_reach_s = kNaN;
  while (ig_ + 1 < gps.size() && gps[ig_ + 1].t <= t + kEps) ++ig_;
  if (!gps.empty()) {
    const bool has0 = gps[ig_].t <= t + kEps;  // at or before t (else t precedes the series)
    const dataset::GpsSample* g0 = has0 ? &gps[ig_] : nullptr;
    const dataset::GpsSample* g1 = has0 ? (ig_ + 1 < gps.size() ? &gps[ig_ + 1] : nullptr) : &gps[ig_];
    const double d0 = g0 ? t - g0->t : INFINITY, d1 = g1 ? g1->t - t : INFINITY;
    auto vec = [](const std::array<double, 3>& x) { return Vec3(x[0], x[1], x[2]); };
    std::optional<Vec3> r;
    out.position_reach_s = std::max(0.0, std::min(d0, d1));
    if (g0 && std::abs(d0) <= kEps) {
      r = vec(g0->r_itrf_m);
      out.position_gap_s = 0.0;
      out.position_reach_s = 0.0;
    } else if (g0 && g1 && g1->t - g0->t <= 2.0 * kPositionReachS + kEps) {
      const double h = g1->t - g0->t, u = d0 / h, u2 = u * u, u3 = u2 * u;
      const Vec3 p0 = vec(g0->r_itrf_m), p1 = vec(g1->r_itrf_m), v0 = vec(g0->v_itrf_m_s), v1 = vec(g1->v_itrf_m_s);
      r = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * h * v0 + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * h * v1;
      out.position_gap_s = h;
    } else if (out.position_reach_s <= kPositionReachS + kEps) {
      const dataset::GpsSample& g = d0 <= d1 ? *g0 : *g1;
      r = propagate(vec(g.r_itrf_m), vec(g.v_itrf_m_s), t - g.t);
      out.position_gap_s = INFINITY;
    }
    if (r)
      for (int k = 0; k < 3; ++k) out.r_itrf_m[k] = (*r)[k];
  }

  // Earth rotation at the time of validity.
  const rotation::Quaternion c = rotation::quaternion_from_dcm(c2t_(te));
  out.q_crf_itrf[0] = c.q0;
  out.q_crf_itrf[1] = c.q1;
  out.q_crf_itrf[2] = c.q2;
  out.q_crf_itrf[3] = c.q3;
  for (double& v : out.b_model_itrf) v = kNaN;
}

DayGeometry::DayGeometry(Spec s) : s_(std::move(s)) {
  const std::size_t n = s_.i1 > s_.i0 ? s_.i1 - s_.i0 : 0;
  n_chunks_ = (n + kGeometryChunkRows - 1) / kGeometryChunkRows;
  if (s_.sparse && !s_.file.empty()) throw std::invalid_argument("day geometry: sparse rows are not cached");
  if (s_.file.empty() || n == 0) return;
  key_ = make_key(s_);
  header_octets_ = (sizeof kMagic + 8 + key_.size() + 63) / 64 * 64;
  const std::uint64_t expected = header_octets_ + static_cast<std::uint64_t>(n) * sizeof(GeometryRow);
  // A file whose size and key match: the rows are read from it.
  if (const int fd = ::open(s_.file.c_str(), O_RDONLY | O_CLOEXEC); fd >= 0) {
    struct stat st{};
    std::string head(header_octets_, '\0');
    std::uint64_t len = 0;
    const bool ok = ::fstat(fd, &st) == 0 && static_cast<std::uint64_t>(st.st_size) == expected &&
                    read_all(fd, head.data(), head.size(), 0) && std::memcmp(head.data(), kMagic, sizeof kMagic) == 0 &&
                    (std::memcpy(&len, head.data() + sizeof kMagic, 8), len == key_.size()) &&
                    head.compare(sizeof kMagic + 8, key_.size(), key_) == 0;
    if (ok) {
      fd_ = fd;
      cached_ = true;
      return;
    }
    ::close(fd);
  }
  if (s_.read_only) return;
  // Else written as the rows are computed, into a temporary file renamed by commit().
  std::error_code ec;
  std::filesystem::create_directories(std::filesystem::path(s_.file).parent_path(), ec);
  tmp_ = s_.file + ".tmp." + std::to_string(::getpid()) + "." + std::to_string(g_tmp_counter++);
  fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    write_failed_ = true;
    tmp_.clear();
    return;
  }
  written_.assign(n_chunks_, false);
}

DayGeometry::~DayGeometry() {
  if (fd_ >= 0) ::close(fd_);
  if (!tmp_.empty()) ::unlink(tmp_.c_str());  // not committed: no partial file is left
}

void DayGeometry::compute_chunk(std::size_t k, std::vector<GeometryRow>& out) const {
  const dataset::Dataset& d = *s_.data;
  const std::size_t a = s_.i0 + k * kGeometryChunkRows, b = std::min(s_.i1, a + kGeometryChunkRows);
  out.resize(b - a);
  RowComputer rc(d, d.fgm[a].t + s_.time_shift_s);
  for (std::size_t i = a; i < b; ++i) rc.compute(i, s_.time_shift_s, out[i - a]);
  if (!s_.model || s_.read_only) return;
  // The model field along the chunk's track (at the tag's time; exact at nodes, cubic between).
  std::vector<geomag::FieldPoint> pts;
  std::vector<double> ts;
  std::vector<std::size_t> at;
  pts.reserve(out.size());
  ts.reserve(out.size());
  at.reserve(out.size());
  const time::Mjd2000Of mjd2000_of(s_.t_from, s_.t_to);
  for (std::size_t j = 0; j < out.size(); ++j) {
    if (!out[j].has_position()) continue;
    const frames::Spherical sp = frames::spherical_from_cartesian(Vec3(out[j].r_itrf_m[0], out[j].r_itrf_m[1], out[j].r_itrf_m[2]));
    pts.push_back({mjd2000_of(d.fgm[a + j].t), sp.r / 1000.0, sp.theta, sp.phi});
    ts.push_back(d.fgm[a + j].t);
    at.push_back(j);
  }
  if (pts.empty()) return;
  std::vector<std::array<double, 3>> bm(pts.size());
  geomag::EvalOptions eo;
  eo.nmax = s_.model_nmax;
  s_.model->evaluate_along_track(pts, ts, bm, s_.node_spacing_s, eo);  // Earth-fixed Cartesian: the ITRF's axes
  for (std::size_t m = 0; m < at.size(); ++m)
    for (int c = 0; c < 3; ++c) out[at[m]].b_model_itrf[c] = bm[m][c];
}

void DayGeometry::chunk(std::size_t k, std::vector<GeometryRow>& out) {
  const std::size_t a = k * kGeometryChunkRows, b = std::min(s_.i1 - s_.i0, a + kGeometryChunkRows);
  if (cached_) {
    out.resize(b - a);
    if (read_all(fd_, out.data(), out.size() * sizeof(GeometryRow), header_octets_ + a * sizeof(GeometryRow))) return;
    // A file cut or damaged since it was opened: computed instead.
  }
  compute_chunk(k, out);
  if (cached_ || fd_ < 0) return;
  std::lock_guard lock(mutex_);
  if (written_[k] || write_failed_) return;
  if (write_all(fd_, out.data(), out.size() * sizeof(GeometryRow), header_octets_ + a * sizeof(GeometryRow)))
    written_[k] = true;
  else
    write_failed_ = true;
}

const GeometryRow& DayGeometry::Cursor::row(std::size_t i) {
  const Spec& s = g_->s_;
  if (s.sparse) {
    if (!one_by_one_) one_by_one_.emplace(*s.data, s.data->fgm[i].t + s.time_shift_s);
    rows_.resize(1);
    one_by_one_->compute(i, s.time_shift_s, rows_[0]);
    return rows_[0];
  }
  const std::size_t k = (i - g_->s_.i0) / kGeometryChunkRows;
  if (k != chunk_) {
    g_->chunk(k, rows_);
    chunk_ = k;
  }
  return rows_[i - g_->s_.i0 - k * kGeometryChunkRows];
}

std::string DayGeometry::commit() {
  if (cached_ || s_.file.empty() || s_.read_only || n_chunks_ == 0) return "";
  if (write_failed_ || fd_ < 0) return "cannot write " + (tmp_.empty() ? s_.file : tmp_) + ": " + std::strerror(errno);
  std::vector<GeometryRow> rows;
  for (std::size_t k = 0; k < n_chunks_; ++k) {
    bool done = false;
    {
      std::lock_guard lock(mutex_);
      done = written_[k];
    }
    if (!done) chunk(k, rows);
  }
  std::string head(header_octets_, '\0');
  std::memcpy(head.data(), kMagic, sizeof kMagic);
  const std::uint64_t len = key_.size();
  std::memcpy(head.data() + sizeof kMagic, &len, 8);
  std::memcpy(head.data() + sizeof kMagic + 8, key_.data(), key_.size());
  std::string why;
  if (write_failed_ || !write_all(fd_, head.data(), head.size(), 0)) why = "cannot write " + tmp_ + ": " + std::strerror(errno);
  if (::close(fd_) != 0 && why.empty()) why = "cannot close " + tmp_ + ": " + std::strerror(errno);
  fd_ = -1;
  if (why.empty() && std::rename(tmp_.c_str(), s_.file.c_str()) != 0)
    why = "cannot rename " + tmp_ + " to " + s_.file + ": " + std::strerror(errno);
  if (why.empty()) tmp_.clear();  // in place: nothing to remove
  return why;
}

std::size_t prune_geometry_files(const std::string& folder, const std::string& oldest_kept) {
  namespace fs = std::filesystem;
  std::size_t n = 0;
  std::error_code ec;
  const auto now = fs::file_time_type::clock::now();
  for (fs::directory_iterator it(folder, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    static constexpr std::string_view prefix = "MSS1A_GEO_";
    if (name.rfind(prefix, 0) != 0) continue;
    bool remove = false;
    if (name.size() == prefix.size() + 14 && name.compare(prefix.size() + 10, 4, ".bin") == 0) {
      remove = name.compare(prefix.size(), 10, oldest_kept) < 0;  // ISO dates sort as strings
    } else if (name.find(".bin.tmp.") != std::string::npos) {
      std::error_code te;
      const auto t = fs::last_write_time(it->path(), te);
      remove = !te && now - t > std::chrono::hours(1);
    }
    std::error_code re;
    if (remove && fs::remove(it->path(), re)) ++n;
  }
  return n;
}

std::string model_files_id(const std::vector<std::string>& paths) {
  sha256::Hasher h;
  for (const auto& p : paths) {
    const std::string d = sha256::of_file(p);
    h.update(d.data(), d.size());
  }
  return h.hex();
}

}  // namespace fgmcal::euler
