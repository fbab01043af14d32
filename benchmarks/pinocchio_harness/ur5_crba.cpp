// Pinocchio C++ baseline for `phforce bench`: time crba + computeJointJacobians on a URDF arm.
//
// Usage: ur5_crba URDF ITERATIONS WARMUP SEED Q_MIN... Q_MAX...   (n = the model's nv)
//
// The model is built from the URDF with Pinocchio's urdfdom parser (the same file phforce's spec
// names). A pool of 1024 configurations is drawn uniformly in [Q_MIN, Q_MAX] (std::mt19937_64
// with SEED) before timing; iteration k evaluates crba(model, data, q_k) followed by
// computeJointJacobians(model, data, q_k) on configuration k mod 1024, and is timed on its own
// with std::chrono::steady_clock. Prints one JSON object on stdout: median, p99, mean, min (ns),
// the clock overhead (median of an empty timed section), nq, nv and a checksum of the results
// (so that the work cannot be optimised away).

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <string>
#include <vector>

namespace {

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const std::size_t lo = static_cast<std::size_t>(pos);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - static_cast<double>(lo)) * (v[hi] - v[lo]);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr, "usage: %s URDF ITERATIONS WARMUP SEED Q_MIN... Q_MAX...\n", argv[0]);
    return 2;
  }
  pinocchio::Model model;
  try {
    pinocchio::urdf::buildModel(std::string(argv[1]), model);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "cannot build the model from %s: %s\n", argv[1], e.what());
    return 2;
  }
  const long iterations = std::strtol(argv[2], nullptr, 10);
  const long warmup = std::strtol(argv[3], nullptr, 10);
  const unsigned long long seed = std::strtoull(argv[4], nullptr, 10);
  const int nv = model.nv;
  if (model.nq != nv || argc != 5 + 2 * nv || iterations < 1 || warmup < 0) {
    std::fprintf(stderr, "model has nq = %d, nv = %d: expected %d bounds and ITERATIONS >= 1\n",
                 model.nq, nv, 2 * nv);
    return 2;
  }
  Eigen::VectorXd lo(nv), hi(nv);
  for (int i = 0; i < nv; ++i) {
    lo[i] = std::strtod(argv[5 + i], nullptr);
    hi[i] = std::strtod(argv[5 + nv + i], nullptr);
  }
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  constexpr int kPool = 1024;
  std::vector<Eigen::VectorXd> pool(kPool, Eigen::VectorXd(nv));
  for (auto& q : pool)
    for (int i = 0; i < nv; ++i) q[i] = lo[i] + unit(rng) * (hi[i] - lo[i]);

  pinocchio::Data data(model);
  double checksum = 0.0;
  for (long k = 0; k < warmup; ++k) {
    const Eigen::VectorXd& q = pool[static_cast<std::size_t>(k % kPool)];
    pinocchio::crba(model, data, q);
    pinocchio::computeJointJacobians(model, data, q);
    checksum += data.M(0, 0) + data.J(0, nv - 1);
  }

  using clock = std::chrono::steady_clock;
  std::vector<double> ns(static_cast<std::size_t>(iterations));
  std::vector<double> empty(static_cast<std::size_t>(std::min(iterations, 100000L)));
  for (std::size_t k = 0; k < empty.size(); ++k) {
    const auto t0 = clock::now();
    const auto t1 = clock::now();
    empty[k] = std::chrono::duration<double, std::nano>(t1 - t0).count();
  }
  for (long k = 0; k < iterations; ++k) {
    const Eigen::VectorXd& q = pool[static_cast<std::size_t>(k % kPool)];
    const auto t0 = clock::now();
    pinocchio::crba(model, data, q);
    pinocchio::computeJointJacobians(model, data, q);
    const auto t1 = clock::now();
    ns[static_cast<std::size_t>(k)] = std::chrono::duration<double, std::nano>(t1 - t0).count();
    checksum += data.M(0, 0) + data.J(0, nv - 1);
  }
  double sum = 0.0;
  for (double v : ns) sum += v;
  std::printf(
      "{\"median_ns\": %.1f, \"p99_ns\": %.1f, \"mean_ns\": %.1f, \"min_ns\": %.1f, "
      "\"clock_overhead_ns\": %.1f, \"iterations\": %ld, \"nq\": %d, \"nv\": %d, "
      "\"checksum\": %.17g}\n",
      percentile(ns, 0.5), percentile(ns, 0.99), sum / static_cast<double>(ns.size()),
      *std::min_element(ns.begin(), ns.end()), percentile(empty, 0.5), iterations, model.nq, nv,
      checksum);
  return 0;
}
