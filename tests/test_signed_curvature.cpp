/*
 * Tests of pcl_subsym::SignedCurvatureEstimation against analytic shapes: exact
 * curvatures and signs, invariants (rigid motions, scale), noise floors, threads, bad input.
 */
#include <gtest/gtest.h>

#include "analytic_shapes.h"

#include <pcl_subsym/features/signed_curvature.h>

#include <pcl/search/kdtree.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

namespace
{

using pcl_subsym::SignedCurvature;
using pcl_subsym::test::ShapeCloud;
using Estimator = pcl_subsym::SignedCurvatureEstimation<pcl::PointNormal, pcl::PointNormal>;
using CurvatureCloud = pcl::PointCloud<SignedCurvature>;

struct Options
{
  double radius = 0.0;
  int k = 0;
  unsigned int threads = 0;
  bool refine = false;
  float gaussian_scale = 0.5f;
};

CurvatureCloud
estimate (const ShapeCloud::ConstPtr& cloud, const Options& opt)
{
  Estimator est (opt.threads);
  est.setInputCloud (cloud);
  est.setInputNormals (cloud);
  if (opt.k > 0)
    est.setKSearch (opt.k);
  else
    est.setRadiusSearch (opt.radius);
  est.setRefineNormal (opt.refine);
  est.setGaussianScale (opt.gaussian_scale);
  CurvatureCloud out;
  est.compute (out);
  return (out);
}

/** Relative errors |k - k_true| / |k_true| of kmax and kmin over the selected points. */
struct Errors
{
  std::vector<double> kmax, kmin;
};

void
expectBelow (const std::vector<double>& err, double median, double p95, const char* what)
{
  const double m = pcl_subsym::test::quantile (err, 0.5);
  const double h = pcl_subsym::test::quantile (err, 0.95);
  std::printf ("[ measured ] %-28s median %.5f  p95 %.5f  max %.5f  (n=%zu)\n", what, m, h,
               pcl_subsym::test::quantile (err, 1.0), err.size ());
  EXPECT_LT (m, median) << what;
  EXPECT_LT (h, p95) << what;
}

bool
allFinite (const SignedCurvature& c)
{
  return (std::isfinite (c.kmax) && std::isfinite (c.kmin) && std::isfinite (c.dx) && std::isfinite (c.dy) &&
          std::isfinite (c.dz));
}

/** The two principal curvatures ordered by value (hi >= lo): unlike the magnitude order
  * (kmax, kmin) this is continuous where |k1| = |k2| with opposite signs (saddles). */
struct ValuePair
{
  double hi, lo;
};

ValuePair
byValue (double a, double b)
{
  return {std::max (a, b), std::min (a, b)};
}

// Sphere sampling used by several tests: r = 2 (not 1, so 1/r and r are distinguishable),
// 2000 Fibonacci points (spacing ~0.08 r), search radius 0.25 r (~30 neighbours).
constexpr double kSphereR = 2.0;
constexpr std::size_t kSpherePoints = 2000;
constexpr double kSphereSearch = 0.25 * kSphereR;

Errors
sphereErrors (const CurvatureCloud& out, double k_true)
{
  Errors e;
  for (const auto& c : out) {
    e.kmax.push_back (std::abs (c.kmax - k_true) / std::abs (k_true));
    e.kmin.push_back (std::abs (c.kmin - k_true) / std::abs (k_true));
  }
  return (e);
}

} // namespace

TEST (SignedCurvature, SphereOutwardNormalsIsPlusOneOverR)
{
  const auto cloud = pcl_subsym::test::makeSphere (kSpherePoints, kSphereR, true);
  Options opt;
  opt.radius = kSphereSearch;
  const CurvatureCloud out = estimate (cloud, opt);
  ASSERT_EQ (out.size (), cloud->size ());
  EXPECT_TRUE (out.is_dense);
  for (const auto& c : out) {
    ASSERT_TRUE (allFinite (c));
    EXPECT_GE (std::abs (c.kmax), std::abs (c.kmin));
    EXPECT_NEAR (Eigen::Vector3f (c.dx, c.dy, c.dz).norm (), 1.0f, 1e-5f);
  }
  // Direction lies in the tangent plane.
  for (std::size_t i = 0; i < out.size (); ++i)
    EXPECT_NEAR (Eigen::Vector3f (out[i].dx, out[i].dy, out[i].dz).dot ((*cloud)[i].getNormalVector3fMap ()), 0.0f,
                 1e-5f);
  const Errors e = sphereErrors (out, 1.0 / kSphereR);
  expectBelow (e.kmax, 0.03, 0.03, "sphere outward kmax");
  expectBelow (e.kmin, 0.03, 0.03, "sphere outward kmin");
}

TEST (SignedCurvature, SphereInwardNormalsIsMinusOneOverR)
{
  const auto cloud = pcl_subsym::test::makeSphere (kSpherePoints, kSphereR, false);
  Options opt;
  opt.radius = kSphereSearch;
  const CurvatureCloud out = estimate (cloud, opt);
  ASSERT_EQ (out.size (), cloud->size ());
  EXPECT_TRUE (out.is_dense);
  const Errors e = sphereErrors (out, -1.0 / kSphereR);
  expectBelow (e.kmax, 0.03, 0.03, "sphere inward kmax");
  expectBelow (e.kmin, 0.03, 0.03, "sphere inward kmin");
}

TEST (SignedCurvature, SphereKSearchAndRefinedNormal)
{
  const auto cloud = pcl_subsym::test::makeSphere (kSpherePoints, kSphereR, true);
  {
    Options opt;
    opt.k = 30;
    const CurvatureCloud out = estimate (cloud, opt);
    EXPECT_TRUE (out.is_dense);
    const Errors e = sphereErrors (out, 1.0 / kSphereR);
    expectBelow (e.kmax, 0.03, 0.03, "sphere k=30 kmax");
    expectBelow (e.kmin, 0.03, 0.03, "sphere k=30 kmin");
  }
  {
    // Normals tilted by 15° in a fixed-seed random direction: the linear terms of the
    // quadric and the gradient terms of the shape operator absorb the tilt.
    ShapeCloud::Ptr tilted (new ShapeCloud (*cloud));
    pcl_subsym::test::Rng rng (7);
    for (auto& p : *tilted) {
      const Eigen::Vector3f n = p.getNormalVector3fMap ();
      const Eigen::Vector3f t = n.unitOrthogonal ();
      const Eigen::AngleAxisf spin (static_cast<float> (2.0 * pcl_subsym::test::kPi * rng.uniform ()), n);
      const Eigen::AngleAxisf tilt (static_cast<float> (15.0 * pcl_subsym::test::kPi / 180.0), spin * t);
      p.getNormalVector3fMap () = tilt * n;
    }
    for (bool refine : {false, true}) {
      Options opt;
      opt.radius = kSphereSearch;
      opt.refine = refine;
      const CurvatureCloud out = estimate (tilted, opt);
      EXPECT_TRUE (out.is_dense);
      const Errors e = sphereErrors (out, 1.0 / kSphereR);
      expectBelow (e.kmax, 0.03, 0.05, refine ? "sphere tilted refined kmax" : "sphere tilted kmax");
      expectBelow (e.kmin, 0.03, 0.05, refine ? "sphere tilted refined kmin" : "sphere tilted kmin");
    }
  }
}

TEST (SignedCurvature, CylinderKmaxAroundTheCircle)
{
  const double r = 1.5, height = 6.0, spacing = 0.08, search = 0.3 * r;
  const auto cloud = pcl_subsym::test::makeCylinder (r, height, spacing);
  Options opt;
  opt.radius = search;
  const CurvatureCloud out = estimate (cloud, opt);
  ASSERT_EQ (out.size (), cloud->size ());
  std::vector<double> err_max, err_min, axial;
  for (std::size_t i = 0; i < out.size (); ++i) {
    const auto& p = (*cloud)[i];
    if (std::abs (p.z) > 0.5 * height - search) // the open ends bias the fit
      continue;
    const auto& c = out[i];
    ASSERT_TRUE (allFinite (c));
    err_max.push_back (std::abs (c.kmax - 1.0 / r) * r);
    err_min.push_back (std::abs (c.kmin) * r); // relative to 1/r
    axial.push_back (std::abs (c.dz));         // |cos| of the angle to the axis
    // Perpendicular to the radial direction too: the circle's tangent.
    EXPECT_NEAR (c.dx * p.x + c.dy * p.y, 0.0, 1e-3 * r);
  }
  ASSERT_GT (err_max.size (), 1000u);
  expectBelow (err_max, 0.03, 0.03, "cylinder kmax");
  expectBelow (err_min, 0.03, 0.03, "cylinder kmin (x r)");
  expectBelow (axial, 0.01, 0.02, "cylinder |dir . axis|");
}

TEST (SignedCurvature, SaddleHasOppositeUnitCurvatures)
{
  const double spacing = 0.02;
  const auto cloud = pcl_subsym::test::makeSaddle (1.0, spacing);
  Options opt;
  opt.radius = 0.15;
  const CurvatureCloud out = estimate (cloud, opt);
  ASSERT_EQ (out.size (), cloud->size ());

  // At the origin: -1 along x (bends towards the normal (0, 0, 1)), +1 along y.
  std::size_t origin = cloud->size ();
  for (std::size_t i = 0; i < cloud->size (); ++i)
    if ((*cloud)[i].getVector3fMap ().norm () < 1e-6f)
      origin = i;
  ASSERT_LT (origin, cloud->size ());
  const auto& c = out[origin];
  ASSERT_TRUE (allFinite (c));
  const double k_neg = std::min (c.kmax, c.kmin), k_pos = std::max (c.kmax, c.kmin);
  EXPECT_NEAR (k_neg, -1.0, 0.03);
  EXPECT_NEAR (k_pos, 1.0, 0.03);
  // The direction of kmax is x if kmax is the negative one, y otherwise.
  const Eigen::Vector3f dir (c.dx, c.dy, c.dz);
  const Eigen::Vector3f expect = (c.kmax < 0) ? Eigen::Vector3f::UnitX () : Eigen::Vector3f::UnitY ();
  EXPECT_GT (std::abs (dir.dot (expect)), 0.999f);
  std::printf ("[ measured ] saddle origin                kmax %.5f kmin %.5f\n", c.kmax, c.kmin);

  // Everywhere away from the border: the exact curvatures of the height field.
  std::vector<double> err_max, err_min, err_dir;
  for (std::size_t i = 0; i < cloud->size (); ++i) {
    const auto& p = (*cloud)[i];
    if (std::max (std::abs (p.x), std::abs (p.y)) > 1.0 - 0.15)
      continue;
    double kmax, kmin;
    Eigen::Vector3d d;
    pcl_subsym::test::exactHeightFieldCurvature (pcl_subsym::test::saddle (p.x, p.y), kmax, kmin, d);
    const ValuePair got = byValue (out[i].kmax, out[i].kmin), want = byValue (kmax, kmin);
    err_max.push_back (std::abs (got.hi - want.hi) / std::abs (kmax));
    err_min.push_back (std::abs (got.lo - want.lo) / std::abs (kmax));
    if (std::abs (kmax) - std::abs (kmin) > 0.1 * std::abs (kmax)) // direction well defined
      err_dir.push_back (1.0 - std::abs (d.cast<float> ().dot (Eigen::Vector3f (out[i].dx, out[i].dy, out[i].dz))));
  }
  expectBelow (err_max, 0.01, 0.03, "saddle field k_hi (/|kmax|)");
  expectBelow (err_min, 0.01, 0.03, "saddle field k_lo (/|kmax|)");
  expectBelow (err_dir, 1e-3, 1e-2, "saddle field 1-|cos dir|");
}

TEST (SignedCurvature, WavyFieldMatchesExactCurvature)
{
  // z = A sin(kx) cos(ky): ridges, valleys, saddles and flat points of both signs.
  const pcl_subsym::test::WavyField field{0.1, 2.0};
  const double spacing = 0.02, search = 0.1;
  const auto cloud = pcl_subsym::test::makeHeightField (1.5, spacing, field);
  Options opt;
  opt.radius = search;
  const CurvatureCloud out = estimate (cloud, opt);
  // Error relative to the largest curvature magnitude of the field, A k².
  const double k_scale = field.amplitude * std::pow (2.0 * pcl_subsym::test::kPi / field.wavelength, 2);
  std::vector<double> err_max, err_min;
  for (std::size_t i = 0; i < cloud->size (); ++i) {
    const auto& p = (*cloud)[i];
    if (std::max (std::abs (p.x), std::abs (p.y)) > 1.5 - search)
      continue;
    double kmax, kmin;
    Eigen::Vector3d d;
    pcl_subsym::test::exactHeightFieldCurvature (field (p.x, p.y), kmax, kmin, d);
    const ValuePair got = byValue (out[i].kmax, out[i].kmin), want = byValue (kmax, kmin);
    err_max.push_back (std::abs (got.hi - want.hi) / k_scale);
    err_min.push_back (std::abs (got.lo - want.lo) / k_scale);
    // Where the magnitudes are well apart the order by magnitude is exact too.
    if (std::abs (std::abs (kmax) - std::abs (kmin)) > 0.05 * k_scale) {
      EXPECT_NEAR (out[i].kmax, kmax, 0.03 * k_scale);
    }
  }
  expectBelow (err_max, 0.01, 0.03, "wavy field k_hi (/A k^2)");
  expectBelow (err_min, 0.01, 0.03, "wavy field k_lo (/A k^2)");
}

TEST (SignedCurvature, CubeEdgesAreRidgesAndFacesFlat)
{
  const double side = 2.0, spacing = 0.04, search = 0.12;
  const auto cloud = pcl_subsym::test::makeCube (side, spacing);
  Options opt;
  opt.radius = search;
  const CurvatureCloud out = estimate (cloud, opt);
  int flat = 0, ridge = 0;
  for (std::size_t i = 0; i < cloud->size (); ++i) {
    const Eigen::Vector3f p = (*cloud)[i].getVector3fMap ();
    // Distance to the nearest edge: the second largest |coordinate| gap to the side.
    Eigen::Vector3f a = p.cwiseAbs ();
    std::sort (a.data (), a.data () + 3);
    const float edge_dist = static_cast<float> (0.5 * side) - a[1];
    if (edge_dist > search) {
      EXPECT_NEAR (out[i].kmax, 0.0f, 1e-3f);
      ++flat;
    }
    else if (edge_dist < spacing && a[0] < 0.5 * side - search) {
      EXPECT_GT (out[i].kmax, 1.0f / static_cast<float> (search)) << "ridge must be positive";
      ++ridge;
    }
  }
  EXPECT_GT (flat, 1000);
  EXPECT_GT (ridge, 100);

  // The inside-out cube: its edges are valleys.
  ShapeCloud::Ptr inverted (new ShapeCloud (*cloud));
  for (auto& p : *inverted)
    p.getNormalVector3fMap () *= -1.0f;
  const CurvatureCloud out_inv = estimate (inverted, opt);
  for (std::size_t i = 0; i < cloud->size (); ++i)
    EXPECT_FLOAT_EQ (out_inv[i].kmax, -out[i].kmax);
}

TEST (SignedCurvature, RigidMotionRotatesDirectionsAndKeepsValues)
{
  const pcl_subsym::test::WavyField field{0.1, 2.0};
  const auto cloud = pcl_subsym::test::makeHeightField (1.0, 0.025, field); // |k| up to ~1
  Options opt;
  opt.radius = 0.12;
  const CurvatureCloud ref = estimate (cloud, opt);

  const Eigen::Affine3d motion =
      Eigen::Translation3d (3.0, -5.0, 7.5) * Eigen::AngleAxisd (0.7, Eigen::Vector3d (1, 2, 3).normalized ());
  const auto moved = pcl_subsym::test::transformed (*cloud, motion);
  const CurvatureCloud out = estimate (moved, opt);
  ASSERT_EQ (out.size (), ref.size ());
  const Eigen::Matrix3f rot = motion.rotation ().cast<float> ();
  double worst_k = 0.0, worst_dir = 0.0;
  for (std::size_t i = 0; i < ref.size (); ++i) {
    ASSERT_TRUE (allFinite (ref[i]));
    ASSERT_TRUE (allFinite (out[i]));
    const double scale = std::max (1.0, std::abs (static_cast<double> (ref[i].kmax)));
    const ValuePair a = byValue (ref[i].kmax, ref[i].kmin), b = byValue (out[i].kmax, out[i].kmin);
    worst_k = std::max (worst_k, std::abs (a.hi - b.hi) / scale);
    worst_k = std::max (worst_k, std::abs (a.lo - b.lo) / scale);
    if (std::abs (ref[i].kmax) - std::abs (ref[i].kmin) > 0.05f) // direction well defined
    {
      const Eigen::Vector3f d = rot * Eigen::Vector3f (ref[i].dx, ref[i].dy, ref[i].dz);
      worst_dir = std::max (worst_dir, 1.0 - std::abs (d.dot (Eigen::Vector3f (out[i].dx, out[i].dy, out[i].dz))));
    }
  }
  std::printf ("[ measured ] rigid motion                  worst dk %.2e  worst 1-|cos| %.2e\n", worst_k, worst_dir);
  EXPECT_LT (worst_k, 2e-3);
  EXPECT_LT (worst_dir, 1e-3);
}

TEST (SignedCurvature, ScalingBy1000DividesCurvatures)
{
  const pcl_subsym::test::WavyField field{0.1, 2.0};
  const auto cloud = pcl_subsym::test::makeHeightField (1.0, 0.025, field);
  Options opt;
  opt.radius = 0.12;
  const CurvatureCloud ref = estimate (cloud, opt);

  const auto big = pcl_subsym::test::transformed (*cloud, Eigen::Affine3d (Eigen::Scaling (1000.0)));
  opt.radius *= 1000.0;
  const CurvatureCloud out = estimate (big, opt);
  ASSERT_EQ (out.size (), ref.size ());
  for (std::size_t i = 0; i < ref.size (); ++i) {
    const float scale = std::max (1.0f, std::abs (ref[i].kmax));
    const ValuePair a = byValue (ref[i].kmax, ref[i].kmin);
    const ValuePair b = byValue (1000.0 * out[i].kmax, 1000.0 * out[i].kmin);
    EXPECT_NEAR (b.hi, a.hi, 1e-4 * scale);
    EXPECT_NEAR (b.lo, a.lo, 1e-4 * scale);
    if (std::abs (ref[i].kmax) - std::abs (ref[i].kmin) > 0.05f) // direction well defined
    {
      EXPECT_GT (std::abs (Eigen::Vector3f (out[i].dx, out[i].dy, out[i].dz)
                               .dot (Eigen::Vector3f (ref[i].dx, ref[i].dy, ref[i].dz))),
                 0.9999f);
    }
  }
}

TEST (SignedCurvature, NoisySphereErrorFloor)
{
  // Noise σ = 0.2 % of the longest bounding-box side (the paper's lower noise level),
  // exact normals. A larger neighbourhood than for the clean sphere (0.4 r, ~80 points).
  auto cloud = pcl_subsym::test::makeSphere (kSpherePoints, kSphereR, true);
  const double sigma = 0.002 * pcl_subsym::test::bboxLongestSide (*cloud);
  pcl_subsym::test::addGaussianNoise (*cloud, sigma, 12345);
  Options opt;
  opt.radius = 0.4 * kSphereR;
  const CurvatureCloud out = estimate (cloud, opt);
  EXPECT_TRUE (out.is_dense);
  const Errors e = sphereErrors (out, 1.0 / kSphereR);
  std::vector<double> e_mean; // mean curvature (kmax + kmin) / 2, relative to 1/r
  for (const auto& c : out)
    e_mean.push_back (std::abs (0.5 * (c.kmax + c.kmin) * kSphereR - 1.0));
  // Measured with this seed (relative errors, median / p95):
  //   kmax 0.0574 / 0.1254, kmin 0.0259 / 0.0772, mean curvature 0.0317 / 0.0892.
  // (kmax, the larger magnitude, is biased upwards: noise splits the two equal values.)
  // Asserted floors are ~20 % above the measurement.
  expectBelow (e.kmax, 0.07, 0.15, "noisy sphere kmax");
  expectBelow (e.kmin, 0.032, 0.093, "noisy sphere kmin");
  expectBelow (e_mean, 0.038, 0.107, "noisy sphere mean curvature");
}

TEST (SignedCurvature, ThreadCountDoesNotChangeTheResult)
{
  auto cloud = pcl_subsym::test::makeSphere (kSpherePoints, kSphereR, true);
  pcl_subsym::test::addGaussianNoise (*cloud, 0.01, 99);
  Options opt;
  opt.radius = kSphereSearch;
  opt.threads = 1;
  const CurvatureCloud one = estimate (cloud, opt);
  opt.threads = 2;
  const CurvatureCloud two = estimate (cloud, opt);
  ASSERT_EQ (one.size (), two.size ());
  EXPECT_EQ (one.is_dense, two.is_dense);
  for (std::size_t i = 0; i < one.size (); ++i) {
    EXPECT_EQ (std::memcmp (&one[i].kmax, &two[i].kmax, sizeof (float)), 0);
    EXPECT_EQ (std::memcmp (&one[i].kmin, &two[i].kmin, sizeof (float)), 0);
    EXPECT_EQ (std::memcmp (one[i].direction, two[i].direction, 3 * sizeof (float)), 0);
  }
}

TEST (SignedCurvature, IndicesAndSearchSurfaceGiveTheSameEstimates)
{
  const auto cloud = pcl_subsym::test::makeSphere (kSpherePoints, kSphereR, true);
  Options opt;
  opt.radius = kSphereSearch;
  const CurvatureCloud full = estimate (cloud, opt);

  pcl::IndicesPtr subset (new pcl::Indices);
  for (int i = 0; i < static_cast<int> (cloud->size ()); i += 7)
    subset->push_back (i);
  // est, given its input but not its radius, gives at the subset what the full estimate has there.
  const auto expectAsFull = [&] (auto& est) {
    est.setRadiusSearch (opt.radius);
    CurvatureCloud out;
    est.compute (out);
    ASSERT_EQ (out.size (), subset->size ());
    for (std::size_t j = 0; j < subset->size (); ++j) {
      EXPECT_FLOAT_EQ (out[j].kmax, full[(*subset)[j]].kmax);
      EXPECT_FLOAT_EQ (out[j].kmin, full[(*subset)[j]].kmin);
    }
  };
  {
    Estimator est;
    est.setInputCloud (cloud);
    est.setInputNormals (cloud);
    est.setIndices (subset);
    expectAsFull (est);
  }
  {
    // Input = the subset's points (no normals of their own), surface = the full cloud.
    pcl::PointCloud<pcl::PointXYZ>::Ptr queries (new pcl::PointCloud<pcl::PointXYZ>);
    pcl::PointCloud<pcl::PointXYZ>::Ptr surface (new pcl::PointCloud<pcl::PointXYZ>);
    pcl::PointCloud<pcl::Normal>::Ptr normals (new pcl::PointCloud<pcl::Normal>);
    for (const auto& p : *cloud) {
      surface->push_back (pcl::PointXYZ (p.x, p.y, p.z));
      normals->push_back (pcl::Normal (p.normal_x, p.normal_y, p.normal_z));
    }
    for (const auto i : *subset)
      queries->push_back ((*surface)[i]);
    pcl_subsym::SignedCurvatureEstimation<pcl::PointXYZ, pcl::Normal> est;
    est.setInputCloud (queries);
    est.setSearchSurface (surface);
    est.setInputNormals (normals);
    expectAsFull (est);
  }
}

TEST (SignedCurvature, TooFewNeighboursGiveNaN)
{
  // Five points: never 6 neighbours.
  ShapeCloud::Ptr cloud (new ShapeCloud);
  for (int i = 0; i < 5; ++i)
    pcl_subsym::test::addPoint (*cloud, Eigen::Vector3d (0.1 * i, 0.05 * i * i, 0.0), Eigen::Vector3d::UnitZ ());
  Options opt;
  opt.radius = 10.0;
  const CurvatureCloud out = estimate (cloud, opt);
  ASSERT_EQ (out.size (), 5u);
  EXPECT_FALSE (out.is_dense);
  for (const auto& c : out) {
    EXPECT_TRUE (std::isnan (c.kmax));
    EXPECT_TRUE (std::isnan (c.kmin));
    EXPECT_TRUE (std::isnan (c.dx) && std::isnan (c.dy) && std::isnan (c.dz));
  }

  // A sphere with a far-away isolated point: only that one is NaN.
  auto sphere = pcl_subsym::test::makeSphere (kSpherePoints, kSphereR, true);
  pcl_subsym::test::addPoint (*sphere, Eigen::Vector3d (100, 0, 0), Eigen::Vector3d::UnitX ());
  opt.radius = kSphereSearch;
  const CurvatureCloud out2 = estimate (sphere, opt);
  EXPECT_FALSE (out2.is_dense);
  for (std::size_t i = 0; i + 1 < out2.size (); ++i)
    EXPECT_TRUE (allFinite (out2[i]));
  EXPECT_TRUE (std::isnan (out2.back ().kmax));
}

TEST (SignedCurvature, DegenerateAndNonFiniteInputGiveNaN)
{
  // All points on a line: the quadric is undetermined.
  ShapeCloud::Ptr line (new ShapeCloud);
  for (int i = 0; i < 50; ++i)
    pcl_subsym::test::addPoint (*line, Eigen::Vector3d (0.01 * i, 0.02 * i, -0.005 * i), Eigen::Vector3d::UnitZ ());
  Options opt;
  opt.radius = 0.2;
  const CurvatureCloud out = estimate (line, opt);
  EXPECT_FALSE (out.is_dense);
  for (const auto& c : out)
    EXPECT_TRUE (std::isnan (c.kmax) && std::isnan (c.kmin) && std::isnan (c.dx));

  // NaN position and NaN / zero normals: NaN at those points only.
  auto sphere = pcl_subsym::test::makeSphere (kSpherePoints, kSphereR, true);
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  (*sphere)[10].x = nan;
  (*sphere)[20].normal_y = nan;
  (*sphere)[30].getNormalVector3fMap ().setZero ();
  (*sphere)[40].z = std::numeric_limits<float>::infinity ();
  sphere->is_dense = false;
  opt.radius = kSphereSearch;
  const CurvatureCloud out2 = estimate (sphere, opt);
  ASSERT_EQ (out2.size (), sphere->size ());
  EXPECT_FALSE (out2.is_dense);
  for (std::size_t i = 0; i < out2.size (); ++i) {
    if (i == 10 || i == 20 || i == 30 || i == 40)
      EXPECT_TRUE (std::isnan (out2[i].kmax) && std::isnan (out2[i].kmin)) << i;
    else
      EXPECT_TRUE (allFinite (out2[i])) << i;
  }
}

TEST (SignedCurvature, BadParametersClearTheOutput)
{
  const auto cloud = pcl_subsym::test::makeSphere (200, 1.0, true);
  Estimator est;
  est.setInputCloud (cloud);
  est.setInputNormals (cloud);
  est.setRadiusSearch (0.5);
  est.setGaussianScale (0.0f);
  CurvatureCloud out;
  out.resize (3);
  est.compute (out);
  EXPECT_TRUE (out.empty ());
  est.setGaussianScale (0.5f);
  est.setMinNumberOfNeighbors (5);
  est.compute (out);
  EXPECT_TRUE (out.empty ());
  est.setMinNumberOfNeighbors (6);
  est.compute (out);
  EXPECT_EQ (out.size (), cloud->size ());
}
