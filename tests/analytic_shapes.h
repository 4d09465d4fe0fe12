/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Analytic test shapes, sampled near-uniformly with exact normals, for the tests of every
 * stage: sphere (Fibonacci sampling), cylinder, saddle patch, wavy height field, cube;
 * plus deterministic Gaussian noise, rigid transforms, and the exact principal curvatures
 * of a height field (signed like pcl_subsym::SignedCurvature).
 *
 * Everything is deterministic across platforms: the random numbers come from
 * std::mt19937_64 (specified bit for bit by the standard) through our own uniform and
 * Box–Muller transforms, never through std::*_distribution.
 */
#pragma once

#include <pcl_subsym/synth/random.h>

#include <pcl/common/transforms.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

namespace pcl_subsym
{
namespace test
{

using ShapeCloud = pcl::PointCloud<pcl::PointNormal>;

constexpr double kPi = M_PI;

/** \brief Deterministic random numbers (same seed, same sequence, on every platform):
  * the synthetic scenes' own generator. */
using Rng = pcl_subsym::synth::Random;

/** \brief A uniformly random rotation (a normalised Gaussian quaternion). */
inline Eigen::Matrix3d
randomRotation (Rng& rng)
{
  Eigen::Quaterniond q (rng.gaussian (), rng.gaussian (), rng.gaussian (), rng.gaussian ());
  q.normalize ();
  return (q.toRotationMatrix ());
}

/** \brief Appends a point with its normal (the normal is normalised). */
inline void
addPoint (ShapeCloud& cloud, const Eigen::Vector3d& p, const Eigen::Vector3d& n)
{
  pcl::PointNormal pt;
  pt.getVector3fMap () = p.cast<float> ();
  pt.getNormalVector3fMap () = n.normalized ().cast<float> ();
  pt.curvature = 0.0f;
  cloud.push_back (pt);
}

/** \brief Sphere of the given radius and centre, n points by Fibonacci (golden-angle)
  * sampling, exact normals, outward or inward. */
inline ShapeCloud::Ptr
makeSphere (std::size_t n, double radius, bool outward = true, const Eigen::Vector3d& center = Eigen::Vector3d::Zero ())
{
  ShapeCloud::Ptr cloud (new ShapeCloud);
  cloud->reserve (n);
  const double golden_angle = kPi * (3.0 - std::sqrt (5.0));
  for (std::size_t i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * static_cast<double> (i) + 1.0) / static_cast<double> (n);
    const double rho = std::sqrt (std::max (0.0, 1.0 - z * z));
    const double phi = golden_angle * static_cast<double> (i);
    const Eigen::Vector3d dir (rho * std::cos (phi), rho * std::sin (phi), z);
    addPoint (*cloud, center + radius * dir, outward ? dir : Eigen::Vector3d (-dir));
  }
  return (cloud);
}

/** \brief Open cylinder around the z axis, z in [-height/2, height/2], rings `spacing`
  * apart with points about `spacing` apart along each ring (alternate rings shifted by half
  * a step), exact outward (or inward) normals. */
inline ShapeCloud::Ptr
makeCylinder (double radius, double height, double spacing, bool outward = true)
{
  ShapeCloud::Ptr cloud (new ShapeCloud);
  const int rings = std::max (1, static_cast<int> (std::lround (height / spacing))) + 1;
  const int per_ring = std::max (3, static_cast<int> (std::lround (2.0 * kPi * radius / spacing)));
  for (int i = 0; i < rings; ++i) {
    const double z = -0.5 * height + height * i / (rings - 1);
    const double shift = (i % 2) ? 0.5 : 0.0;
    for (int j = 0; j < per_ring; ++j) {
      const double phi = 2.0 * kPi * (j + shift) / per_ring;
      const Eigen::Vector3d radial (std::cos (phi), std::sin (phi), 0.0);
      addPoint (*cloud, radius * radial + Eigen::Vector3d (0, 0, z), outward ? radial : Eigen::Vector3d (-radial));
    }
  }
  return (cloud);
}

/** \brief A height field z = f(x, y) with its first and second derivatives. */
struct HeightField
{
  double f, fx, fy, fxx, fxy, fyy;
};

/** \brief Samples z = eval(x, y).f on a regular grid over [-half_extent, half_extent]² with
  * the given spacing (grid point (0, 0) included), upward normals (-fx, -fy, 1). */
template <typename Eval>
inline ShapeCloud::Ptr
makeHeightField (double half_extent, double spacing, const Eval& eval)
{
  ShapeCloud::Ptr cloud (new ShapeCloud);
  const int m = static_cast<int> (std::floor (half_extent / spacing + 1e-9));
  for (int i = -m; i <= m; ++i)
    for (int j = -m; j <= m; ++j) {
      const double x = i * spacing, y = j * spacing;
      const HeightField h = eval (x, y);
      addPoint (*cloud, Eigen::Vector3d (x, y, h.f), Eigen::Vector3d (-h.fx, -h.fy, 1.0));
    }
  return (cloud);
}

/** \brief The saddle z = (x² - y²) / 2; at the origin, with normal (0, 0, 1), the signed
  * principal curvatures are -1 along x (bends towards the normal) and +1 along y. */
inline HeightField
saddle (double x, double y)
{
  return {0.5 * (x * x - y * y), x, -y, 1.0, 0.0, -1.0};
}

/** \brief Grid sample of the saddle z = (x² - y²) / 2, upward normals. */
inline ShapeCloud::Ptr
makeSaddle (double half_extent, double spacing)
{
  return (makeHeightField (half_extent, spacing, saddle));
}

/** \brief The open V-groove patch z = -d (1 - |y - y0| / a) for |y - y0| < a, else 0, on
  * [-1, 1]^2 sampled every `spacing`; the groove bottom is off the grid (y0 = spacing/4). */
inline ShapeCloud::Ptr
makeGroovePatch (double spacing, double a, double d)
{
  const double y0 = 0.25 * spacing;
  return (makeHeightField (1.0, spacing, [&] (double, double y) {
    HeightField f{0, 0, 0, 0, 0, 0};
    const double t = std::abs (y - y0);
    if (t < a) {
      f.f = -d * (1.0 - t / a);
      f.fy = (y > y0 ? 1.0 : -1.0) * d / a;
    }
    return (f);
  }));
}

/** \brief A wavy height field z = A sin(2πx/λ) cos(2πy/λ) (ridges, valleys and saddles). */
struct WavyField
{
  double amplitude, wavelength;
  HeightField
  operator() (double x, double y) const
  {
    const double k = 2.0 * kPi / wavelength;
    const double sx = std::sin (k * x), cx = std::cos (k * x);
    const double sy = std::sin (k * y), cy = std::cos (k * y);
    const double a = amplitude;
    return {a * sx * cy,          a * k * cx * cy,      -a * k * sx * sy,
            -a * k * k * sx * cy, -a * k * k * cx * sy, -a * k * k * sx * cy};
  }
};

/** \brief Exact signed principal curvatures of a height field at a point, with the upward
  * normal (-fx, -fy, 1) and the sign of pcl_subsym::SignedCurvature (bending away from the
  * normal is positive): kmax of largest magnitude, kmin the other, dir the unit 3D
  * direction of kmax. */
inline void
exactHeightFieldCurvature (const HeightField& h, double& kmax, double& kmin, Eigen::Vector3d& dir)
{
  const double w = std::sqrt (1.0 + h.fx * h.fx + h.fy * h.fy);
  Eigen::Matrix2d I, II;
  I << 1.0 + h.fx * h.fx, h.fx * h.fy, h.fx * h.fy, 1.0 + h.fy * h.fy;
  II << h.fxx / w, h.fxy / w, h.fxy / w, h.fyy / w;
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix2d> es (II, I);
  const double k0 = -es.eigenvalues ()[0], k1 = -es.eigenvalues ()[1];
  const int imax = (std::abs (k0) >= std::abs (k1)) ? 0 : 1;
  kmax = imax == 0 ? k0 : k1;
  kmin = imax == 0 ? k1 : k0;
  const Eigen::Vector2d y = es.eigenvectors ().col (imax);
  dir = Eigen::Vector3d (y[0], y[1], y[0] * h.fx + y[1] * h.fy).normalized ();
}

/** \brief Surface of the axis-aligned cube [-side/2, side/2]³, each face a regular grid of
  * cells `spacing` wide sampled at the cell centres (no point on an edge, none twice), exact
  * outward face normals. */
inline ShapeCloud::Ptr
makeCube (double side, double spacing)
{
  ShapeCloud::Ptr cloud (new ShapeCloud);
  const int m = std::max (1, static_cast<int> (std::lround (side / spacing)));
  const double step = side / m;
  for (int axis = 0; axis < 3; ++axis)
    for (int sign = -1; sign <= 1; sign += 2) {
      Eigen::Vector3d n = Eigen::Vector3d::Zero ();
      n[axis] = sign;
      const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < m; ++j) {
          Eigen::Vector3d p;
          p[axis] = 0.5 * side * sign;
          p[a1] = -0.5 * side + (i + 0.5) * step;
          p[a2] = -0.5 * side + (j + 0.5) * step;
          addPoint (*cloud, p, n);
        }
    }
  return (cloud);
}

/** \brief cube (makeCube (side, …)) with every point moved along its face by up to
  * fraction × spacing on each in-face axis, kept on the cube. */
inline ShapeCloud::Ptr
jitteredCube (const ShapeCloud& cube, double side, double spacing, double fraction, std::uint64_t seed)
{
  ShapeCloud::Ptr out (new ShapeCloud (cube));
  Rng rng (seed);
  for (auto& p : *out)
    for (int k = 0; k < 3; ++k) {
      if (std::abs (p.getNormalVector3fMap ()[k]) > 0.5f)
        continue;
      const double v = p.getVector3fMap ()[k] + fraction * spacing * (2.0 * rng.uniform () - 1.0);
      p.getVector3fMap ()[k] = static_cast<float> (std::max (-0.5 * side, std::min (0.5 * side, v)));
    }
  return (out);
}

/** \brief Surface of the axis-aligned cube [-side/2, side/2]³ sampled i.i.d. uniformly by
  * area (n points: each picks a face uniformly, then a uniform position on it), exact
  * outward face normals. The sampling of a scanner, with its clumps and gaps, unlike
  * makeCube's grid; the spacing h = sqrt(6 side² / n). */
inline ShapeCloud::Ptr
makeRandomCube (double side, std::size_t n, std::uint64_t seed)
{
  ShapeCloud::Ptr cloud (new ShapeCloud);
  Rng rng (seed);
  for (std::size_t k = 0; k < n; ++k) {
    const int face = std::min (5, static_cast<int> (6.0 * rng.uniform ()));
    const int axis = face / 2, sign = face % 2 ? 1 : -1;
    Eigen::Vector3d n3 = Eigen::Vector3d::Zero ();
    n3[axis] = sign;
    Eigen::Vector3d p;
    p[axis] = 0.5 * side * sign;
    p[(axis + 1) % 3] = side * (rng.uniform () - 0.5);
    p[(axis + 2) % 3] = side * (rng.uniform () - 0.5);
    addPoint (*cloud, p, n3);
  }
  return (cloud);
}

/** \brief Longest side of the axis-aligned bounding box of the finite points. */
inline double
bboxLongestSide (const ShapeCloud& cloud)
{
  Eigen::Vector3d lo = Eigen::Vector3d::Constant (std::numeric_limits<double>::max ());
  Eigen::Vector3d hi = -lo;
  for (const auto& p : cloud) {
    if (!std::isfinite (p.x) || !std::isfinite (p.y) || !std::isfinite (p.z))
      continue;
    lo = lo.cwiseMin (p.getVector3fMap ().cast<double> ());
    hi = hi.cwiseMax (p.getVector3fMap ().cast<double> ());
  }
  return ((hi - lo).maxCoeff ());
}

/** \brief Moves every position by isotropic Gaussian noise of standard deviation sigma
  * (normals untouched, i.e. they stay the exact normals of the clean surface). */
inline void
addGaussianNoise (ShapeCloud& cloud, double sigma, std::uint64_t seed)
{
  Rng rng (seed);
  for (auto& p : cloud) {
    p.x += static_cast<float> (sigma * rng.gaussian ());
    p.y += static_cast<float> (sigma * rng.gaussian ());
    p.z += static_cast<float> (sigma * rng.gaussian ());
  }
}

/** \brief Applies a rigid (or similarity) transform to positions and normals. */
inline ShapeCloud::Ptr
transformed (const ShapeCloud& cloud, const Eigen::Affine3d& t)
{
  ShapeCloud::Ptr out (new ShapeCloud);
  pcl::transformPointCloudWithNormals (cloud, *out, t.cast<float> ());
  // transformPointCloudWithNormals rotates normals with the linear part: renormalise so a
  // similarity transform keeps unit normals.
  for (auto& p : *out)
    p.getNormalVector3fMap ().normalize ();
  return (out);
}

/** \brief The q-quantile (0..1) of the values (copied, nth_element). */
inline double
quantile (std::vector<double> values, double q)
{
  if (values.empty ())
    return (std::numeric_limits<double>::quiet_NaN ());
  const std::size_t k =
      std::min (values.size () - 1, static_cast<std::size_t> (q * static_cast<double> (values.size () - 1) + 0.5));
  std::nth_element (values.begin (), values.begin () + static_cast<std::ptrdiff_t> (k), values.end ());
  return (values[k]);
}

} // namespace test
} // namespace pcl_subsym
