/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The random numbers of the synthetic scenes (and of the tests' analytic shapes): the
 * same seed gives the same sequence on every platform.
 */
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <random>

namespace pcl_subsym
{
namespace synth
{

/** \brief Deterministic random numbers: std::mt19937_64 (bit-exact by the standard) with
  * our own transforms, because the std::*_distribution classes differ between standard
  * libraries and a scene must not change with the compiler. */
class Random
{
public:
  explicit Random (std::uint64_t seed) : engine_ (seed) {}

  /** \brief Uniform in [0, 1). */
  double
  uniform ()
  {
    return (static_cast<double> (engine_ () >> 11) * 0x1.0p-53);
  }

  /** \brief Uniform in [a, b). */
  double
  uniform (double a, double b)
  {
    return (a + (b - a) * uniform ());
  }

  /** \brief Standard normal, Box–Muller, both values used. */
  double
  gaussian ()
  {
    if (has_spare_) {
      has_spare_ = false;
      return (spare_);
    }
    double u1 = uniform ();
    while (u1 <= 0.0)
      u1 = uniform ();
    const double u2 = uniform ();
    const double mag = std::sqrt (-2.0 * std::log (u1));
    spare_ = mag * std::sin (2.0 * M_PI * u2);
    has_spare_ = true;
    return (mag * std::cos (2.0 * M_PI * u2));
  }

  /** \brief Uniform integer in [0, n), n ≥ 1, without modulo bias. */
  std::size_t
  index (std::size_t n)
  {
    const std::uint64_t range = static_cast<std::uint64_t> (n);
    const std::uint64_t limit =
        std::numeric_limits<std::uint64_t>::max () - std::numeric_limits<std::uint64_t>::max () % range;
    std::uint64_t x = engine_ ();
    while (x >= limit)
      x = engine_ ();
    return (static_cast<std::size_t> (x % range));
  }

private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

} // namespace synth
} // namespace pcl_subsym
