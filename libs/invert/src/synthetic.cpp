// Synthetic observations from the synthesis kernel, for the solver tests and benchmarks.
#include "fgmcal/invert/synthetic.hpp"

#include <cmath>
#include <random>

#include "fgmcal/core/frames.hpp"
#include "fgmcal/core/rotation.hpp"
#include "fgmcal/geomag/model.hpp"
#include "fgmcal/geomag/synthesis.hpp"

namespace fgmcal::invert {

std::vector<Observation> synthetic_observations(const SyntheticTruth& t, const SyntheticSpec& spec) {
  constexpr double kPi = frames::kPi, kDeg = frames::kDegToRad;
  std::mt19937_64 rng(spec.seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  const int ni = std::max(1, t.internal_degree), ne = std::max(1, t.external_degree);
  const geomag::Synthesizer syn(std::max(ni, ne));
  geomag::SynthesisWorkspace ws;
  std::vector<double> gi(geomag::coefficient_count(ni), 0.0), ge(geomag::coefficient_count(ne), 0.0);
  const int sets = std::max<int>(1, static_cast<int>(t.euler_rad.size()));
  std::vector<Observation> out;
  out.reserve(spec.observations);
  auto err = [&] { return spec.noise_nT * g(rng) + (u(rng) < spec.outlier_fraction ? 40.0 * (u(rng) - 0.5) : 0.0); };
  for (std::size_t i = 0; i < spec.observations; ++i) {
    Observation ob;
    const int kind = static_cast<int>(i % 3);
    const double lat = kind == 0 ? (-41.0 + 82.0 * u(rng)) : (41.0 + 49.0 * u(rng)) * (u(rng) < 0.5 ? -1 : 1);
    ob.theta = (90.0 - lat) * kDeg;
    ob.phi = 2 * kPi * u(rng);
    ob.r_km = geomag::kReferenceRadiusKm + 440.0 + 30.0 * u(rng);
    ob.dst = -30.0 + 40.0 * u(rng);
    ob.mjd2000 = 8705.0 + static_cast<double>(i) * 30.0 / 86400.0;
    // Field of eq. 9: the Dst terms are a degree-1 external set dst·q̃ plus its induced internal part dst·Q1·q̃.
    std::fill(gi.begin(), gi.end(), 0.0);
    std::fill(ge.begin(), ge.end(), 0.0);
    for (std::size_t k = 0; k < t.internal.size() && k < gi.size(); ++k) gi[k] = t.internal[k];
    for (std::size_t k = 0; k < t.external.size() && k < ge.size(); ++k) ge[k] = t.external[k];
    for (int j = 0; j < 3; ++j) {
      ge[j] += ob.dst * t.dst_coefficients[j];
      gi[j] += ob.dst * t.q1_induction * t.dst_coefficients[j];
    }
    const geomag::FieldRtp b = syn.point({gi.data(), nullptr, 1, ni}, {ge.data(), nullptr, 1, ne}, ob.r_km, ob.theta, ob.phi, ws);
    const Eigen::Vector3d nec(-b.theta, b.phi, -b.r);
    if (kind == 0) {
      ob.kind = Kind::mss1_vector;
      ob.segment = static_cast<int>(i / 3) % sets;
      const std::array<double, 3> q{2 * kPi * u(rng), kPi * u(rng), 2 * kPi * u(rng)};
      ob.nec_from_asc = rotation::dcm_from_euler323(q).transpose();  // any attitude
      const std::array<double, 3> e = t.euler_rad.empty() ? std::array<double, 3>{} : t.euler_rad[ob.segment];
      ob.value = rotation::dcm_from_euler323(e) * (ob.nec_from_asc.transpose() * nec) + Eigen::Vector3d(err(), err(), err());
    } else if (kind == 1 || std::abs(lat) < 55.0) {
      ob.kind = Kind::swarm_vector;
      ob.value = nec + Eigen::Vector3d(err(), err(), err());
    } else {
      ob.kind = Kind::swarm_scalar;
      ob.value = Eigen::Vector3d(nec.norm() + err(), 0.0, 0.0);
    }
    out.push_back(ob);
  }
  return out;
}

}  // namespace fgmcal::invert
