/*
 * Tests of pcl_subsym::TpsWarper against known warps of a sampled patch: a smooth
 * (affine + bend) warp recovered from matches and the data term, affine maps reproduced
 * exactly, smooth interpolation over a hole in the target, invariants (threads, scale),
 * the result struct, bad input.
 */
#include <gtest/gtest.h>

#include "analytic_shapes.h"

#include <pcl_subsym/dense/tps_warper.h>

#include <pcl/common/io.h>
#include <pcl/search/kdtree.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <vector>

namespace
{

using pcl_subsym::test::kPi;
using pcl_subsym::test::ShapeCloud;
using Warper = pcl_subsym::TpsWarper<pcl::PointNormal>;

/** The source patch: a height field with relief z = 0.1 sin(πx) cos(πy) over [-1, 1]². */
pcl_subsym::test::HeightField
relief (double x, double y)
{
  const double a = 0.1;
  const double sx = std::sin (kPi * x), cx = std::cos (kPi * x);
  const double sy = std::sin (kPi * y), cy = std::cos (kPi * y);
  return {a * sx * cy,
          a * kPi * cx * cy,
          -a * kPi * sx * sy,
          -a * kPi * kPi * sx * cy,
          -a * kPi * kPi * cx * sy,
          -a * kPi * kPi * sx * cy};
}

ShapeCloud::Ptr
makePatch (double spacing)
{
  return (pcl_subsym::test::makeHeightField (1.0, spacing, relief));
}

/** A known smooth warp g(p) = M (p + β (p_x² + p_y² / 2) e_z) + t: a bend, then a
  * rotation, scaling and shear. β = 0 gives an affine map. */
struct KnownWarp
{
  Eigen::Matrix3d M;
  Eigen::Vector3d t;
  double beta;

  explicit KnownWarp (double bend) : beta (bend)
  {
    const Eigen::Matrix3d R =
        Eigen::AngleAxisd (0.5, Eigen::Vector3d (0.3, -0.5, 0.8).normalized ()).toRotationMatrix ();
    Eigen::Matrix3d S;
    S << 1.2, 0.1, 0.0, 0.0, 0.9, 0.05, 0.0, 0.0, 1.1;
    M = R * S;
    t = Eigen::Vector3d (2.0, -1.0, 0.5);
  }

  Eigen::Vector3d
  operator() (const Eigen::Vector3d& p) const
  {
    return (M * (p + Eigen::Vector3d (0, 0, beta * (p.x () * p.x () + 0.5 * p.y () * p.y ()))) + t);
  }

  Eigen::Matrix3d
  jacobian (const Eigen::Vector3d& p) const
  {
    Eigen::Matrix3d J = Eigen::Matrix3d::Identity ();
    J (2, 0) += beta * 2.0 * p.x ();
    J (2, 1) += beta * p.y ();
    return (M * J);
  }

  /** The warped cloud with exact normals (J⁻ᵀ n). */
  ShapeCloud::Ptr
  apply (const ShapeCloud& cloud) const
  {
    ShapeCloud::Ptr out (new ShapeCloud);
    for (const auto& pt : cloud) {
      const Eigen::Vector3d p = pt.getVector3fMap ().cast<double> ();
      const Eigen::Vector3d n = pt.getNormalVector3fMap ().cast<double> ();
      pcl_subsym::test::addPoint (*out, (*this) (p), jacobian (p).inverse ().transpose () * n);
    }
    return (out);
  }
};

double
diagonal (const ShapeCloud& cloud)
{
  Eigen::Vector3d lo = Eigen::Vector3d::Constant (std::numeric_limits<double>::max ());
  Eigen::Vector3d hi = -lo;
  for (const auto& p : cloud) {
    lo = lo.cwiseMin (p.getVector3fMap ().cast<double> ());
    hi = hi.cwiseMax (p.getVector3fMap ().cast<double> ());
  }
  return ((hi - lo).norm ());
}

/** K matches (x_i, g(x_i)) at source points drawn with a fixed seed; with border_only, K
  * points spread evenly along the border of the patch (the parameter square's edges). */
void
makeMatches (const ShapeCloud& src, const KnownWarp& g, int K, bool border_only, std::uint64_t seed,
             Eigen::Matrix3Xd& xs, Eigen::Matrix3Xd& fs)
{
  xs.resize (3, K);
  fs.resize (3, K);
  pcl_subsym::test::Rng rng (seed);
  for (int i = 0; i < K; ++i) {
    Eigen::Vector3d p;
    if (border_only) {
      const double s = 8.0 * (i + 0.5) / K; // perimeter parameter
      const int side = static_cast<int> (s / 2.0);
      const double u = std::fmod (s, 2.0) - 1.0;
      const double x = (side == 0) ? u : (side == 1) ? 1.0 : (side == 2) ? -u : -1.0;
      const double y = (side == 0) ? -1.0 : (side == 1) ? u : (side == 2) ? 1.0 : -u;
      p = Eigen::Vector3d (x, y, relief (x, y).f);
    }
    else
      p = src[static_cast<std::size_t> (rng.uniform () * src.size ())].getVector3fMap ().cast<double> ();
    xs.col (i) = p;
    fs.col (i) = g (p);
  }
}

/** |f(x_j) − g(x_j)| of the output cloud, relative to the diagonal. */
std::vector<double>
relativeErrors (const ShapeCloud& src, const ShapeCloud& out, const KnownWarp& g, double diag)
{
  std::vector<double> err;
  for (std::size_t j = 0; j < src.size (); ++j)
    err.push_back ((out[j].getVector3fMap ().cast<double> () - g (src[j].getVector3fMap ().cast<double> ())).norm () /
                   diag);
  return (err);
}

void
report (const std::vector<double>& err, const char* what)
{
  std::printf ("[ measured ] %-34s median %.2e  p95 %.2e  max %.2e  (n=%zu)\n", what,
               pcl_subsym::test::quantile (err, 0.5), pcl_subsym::test::quantile (err, 0.95),
               pcl_subsym::test::quantile (err, 1.0), err.size ());
}

void
printResult (const pcl_subsym::TpsWarpResult& r)
{
  std::printf ("[ measured ] iterations %d, CG %d, boundary rms %.2e, data rms %.2e, inliers %.3f, "
               "converged %d, grid %dx%dx%d, h %.4f\n",
               r.iterations, r.cg_iterations, r.boundary_rms, r.data_rms, r.data_inlier_fraction, r.converged ? 1 : 0,
               r.grid_size[0], r.grid_size[1], r.grid_size[2], r.cell_size);
}

struct Scene
{
  ShapeCloud::Ptr source, target;
  KnownWarp warp;
  Eigen::Matrix3Xd xs, fs;
  double diag;

  Scene (double bend, int K, bool border_only) : warp (bend)
  {
    source = makePatch (0.02); // 101² = 10201 points
    // The target sampled on a different grid, so no target point is exactly the image of
    // a source point.
    target = warp.apply (*pcl_subsym::test::makeHeightField (1.0, 0.0173, relief));
    makeMatches (*source, warp, K, border_only, 42, xs, fs);
    diag = diagonal (*source);
  }

  void
  setUp (Warper& w) const
  {
    w.setInputCloud (source);
    w.setInputTarget (target);
    w.setCorrespondences (xs, fs);
  }

  /** Warps the source with the default settings into out, one point per source point,
    * and prints the result. */
  void
  warpWithDefaults (ShapeCloud& out) const
  {
    Warper w;
    setUp (w);
    w.process (out);
    ASSERT_EQ (out.size (), source->size ());
    printResult (w.getResult ());
  }
};

/** Two warps give the same positions, point for point and bit for bit. */
template <typename CloudA, typename CloudB>
void
expectSamePositions (const CloudA& a, const CloudB& b)
{
  ASSERT_EQ (a.size (), b.size ());
  for (std::size_t j = 0; j < a.size (); ++j)
    ASSERT_EQ (a[j].getVector3fMap (), b[j].getVector3fMap ()) << "point " << j;
}

} // namespace

// A smooth warp (affine + bend) from 100 random matches and the data term.
TEST (TpsWarper, RecoversSmoothWarp)
{
  const Scene scene (0.3, 100, false);
  ShapeCloud out;
  ASSERT_NO_FATAL_FAILURE (scene.warpWithDefaults (out));
  // Median and p95 over all points below 0.5 % of the diagonal (median well below); the
  // max is reached at the patch corners, where the tangential position is extrapolated
  // from the nearest matches (the data term only fixes the normal component): bounded
  // loosely overall and tightly away from the border.
  const std::vector<double> err = relativeErrors (*scene.source, out, scene.warp, scene.diag);
  std::vector<double> interior;
  for (std::size_t j = 0; j < err.size (); ++j)
    if (std::abs ((*scene.source)[j].x) < 0.9f && std::abs ((*scene.source)[j].y) < 0.9f)
      interior.push_back (err[j]);
  report (err, "|f - g| / diagonal");
  report (interior, "interior: |f - g| / diagonal");
  EXPECT_LT (pcl_subsym::test::quantile (err, 0.5), 1e-3);
  EXPECT_LT (pcl_subsym::test::quantile (err, 0.95), 5e-3);
  EXPECT_LT (pcl_subsym::test::quantile (err, 1.0), 2e-2);
  EXPECT_LT (pcl_subsym::test::quantile (interior, 1.0), 5e-3);

  // The normals are mapped by J⁻ᵀ: compare with the exact normals of the warped surface.
  std::vector<double> angle;
  for (std::size_t j = 0; j < out.size (); ++j) {
    const Eigen::Vector3d p = (*scene.source)[j].getVector3fMap ().cast<double> ();
    const Eigen::Vector3d n = (*scene.source)[j].getNormalVector3fMap ().cast<double> ();
    const Eigen::Vector3d n_true = (scene.warp.jacobian (p).inverse ().transpose () * n).normalized ();
    const Eigen::Vector3d n_out = out[j].getNormalVector3fMap ().cast<double> ().normalized ();
    angle.push_back (std::acos (std::min (1.0, n_true.dot (n_out))) * 180.0 / kPi);
  }
  std::printf ("[ measured ] normal error (deg)                   median %.2f  p95 %.2f\n",
               pcl_subsym::test::quantile (angle, 0.5), pcl_subsym::test::quantile (angle, 0.95));
  EXPECT_LT (pcl_subsym::test::quantile (angle, 0.5), 2.0);
  EXPECT_LT (pcl_subsym::test::quantile (angle, 0.95), 6.0);
}

// The first solve (λ_d = 0) reproduces an affine map exactly: the Hessian of an affine
// map is zero, in the continuum and on the grid.
TEST (TpsWarper, ReproducesAffineMapExactly)
{
  const Scene scene (0.0, 50, false);
  for (const bool one_iteration : {false, true}) {
    Warper w;
    scene.setUp (w);
    if (one_iteration)
      w.setMaximumIterations (1);
    else
      w.setDataWeight (0.0);
    ShapeCloud out;
    w.process (out);
    ASSERT_EQ (out.size (), scene.source->size ());
    double max_err = 0.0;
    for (std::size_t j = 0; j < scene.source->size (); ++j) {
      const Eigen::Vector3d p = (*scene.source)[j].getVector3fMap ().cast<double> ();
      max_err = std::max (max_err, (w.warpPoint (p) - scene.warp (p)).norm ());
    }
    // Off the patch, in and outside the grid (linear extrapolation).
    for (const Eigen::Vector3d p :
         {Eigen::Vector3d (0.3, -0.2, 0.15), Eigen::Vector3d (1.5, 0.0, 0.0), Eigen::Vector3d (-2.0, 3.0, 1.0)})
      max_err = std::max (max_err, (w.warpPoint (p) - scene.warp (p)).norm ());
    std::printf ("[ measured ] affine, %s: max |f - g| / diagonal %.2e, CG iterations %d\n",
                 one_iteration ? "1 iteration" : "λ_d = 0", max_err / scene.diag, w.getResult ().cg_iterations);
    EXPECT_LT (max_err / scene.diag, 1e-12);
    EXPECT_EQ (w.getResult ().iterations, 1);
    EXPECT_EQ (w.getResult ().converged, !one_iteration); // 1 iteration with λ_d > 0: not converged
    EXPECT_LT (w.getResult ().boundary_rms / scene.diag, 1e-12);
  }
}

// Coplanar matches on a planar patch (an affine map, rank-deficient correspondences): the
// Tikhonov term makes the system definite and the patch is still mapped exactly.
TEST (TpsWarper, CoplanarMatchesOnPlanarPatch)
{
  ShapeCloud::Ptr plane = pcl_subsym::test::makeHeightField (
      1.0, 0.04, [] (double, double) { return pcl_subsym::test::HeightField{0, 0, 0, 0, 0, 0}; });
  const KnownWarp g (0.0);
  Eigen::Matrix3Xd xs, fs;
  makeMatches (*plane, g, 30, false, 7, xs, fs);
  Warper w;
  w.setInputCloud (plane);
  w.setInputTarget (g.apply (*plane));
  w.setCorrespondences (xs, fs);
  ShapeCloud out;
  w.process (out);
  ASSERT_EQ (out.size (), plane->size ());
  printResult (w.getResult ());
  const double diag = diagonal (*plane);
  const std::vector<double> err = relativeErrors (*plane, out, g, diag);
  report (err, "coplanar: |f - g| / diagonal");
  EXPECT_LT (pcl_subsym::test::quantile (err, 1.0), 1e-6); // float output
  EXPECT_TRUE (w.getResult ().converged);
}

// Matches on the border only and a hole in the target: over the hole the warp is only
// held by the thin-plate regulariser and stays on the true smooth surface.
TEST (TpsWarper, SmoothOverTargetHole)
{
  Scene scene (0.3, 48, true);
  const Eigen::Vector2d centre (0.2, 0.1);
  const double radius = 0.35;
  auto in_hole = [&] (const Eigen::Vector3d& p) { return ((p.head<2> () - centre).norm () < radius); };
  // The hole in the target, in source parameters (the target is g of a height field).
  ShapeCloud::Ptr holed (new ShapeCloud);
  ShapeCloud::Ptr dense = pcl_subsym::test::makeHeightField (1.0, 0.0173, relief);
  for (const auto& pt : *dense)
    if (!in_hole (pt.getVector3fMap ().cast<double> ())) {
      const Eigen::Vector3d p = pt.getVector3fMap ().cast<double> ();
      const Eigen::Vector3d n = pt.getNormalVector3fMap ().cast<double> ();
      pcl_subsym::test::addPoint (*holed, scene.warp (p), scene.warp.jacobian (p).inverse ().transpose () * n);
    }
  scene.target = holed;

  ShapeCloud out;
  ASSERT_NO_FATAL_FAILURE (scene.warpWithDefaults (out));

  // Distance of the warped points to the true (complete) warped surface, point-to-plane
  // against a dense sample of it.
  ShapeCloud::Ptr truth = scene.warp.apply (*makePatch (0.005));
  pcl::search::KdTree<pcl::PointNormal> tree;
  tree.setInputCloud (truth);
  pcl::Indices k (1);
  std::vector<float> d2 (1);
  std::vector<double> hole_dist, other_dist, hole_err;
  for (std::size_t j = 0; j < out.size (); ++j) {
    const Eigen::Vector3d p = (*scene.source)[j].getVector3fMap ().cast<double> ();
    tree.nearestKSearch (out[j], 1, k, d2);
    const auto& q = (*truth)[k[0]];
    const double dist = std::abs ((out[j].getVector3fMap () - q.getVector3fMap ())
                                      .cast<double> ()
                                      .dot (q.getNormalVector3fMap ().cast<double> ())) /
                        scene.diag;
    if (in_hole (p)) {
      hole_dist.push_back (dist);
      hole_err.push_back ((out[j].getVector3fMap ().cast<double> () - scene.warp (p)).norm () / scene.diag);
    }
    else
      other_dist.push_back (dist);
  }
  report (hole_dist, "hole: distance to surface / diag");
  report (other_dist, "elsewhere: distance to surface / diag");
  report (hole_err, "hole: |f - g| / diagonal");
  ASSERT_GT (hole_dist.size (), 900u); // π 0.35² / 4 of the 10201 points
  EXPECT_LT (pcl_subsym::test::quantile (hole_dist, 0.5), 2e-3);
  EXPECT_LT (pcl_subsym::test::quantile (hole_dist, 1.0), 5e-3); // no spikes
  EXPECT_LT (pcl_subsym::test::quantile (other_dist, 0.95), 2e-3);
  EXPECT_LT (pcl_subsym::test::quantile (hole_err, 1.0), 2e-2);
}

// The result is independent of the number of threads, bit for bit.
TEST (TpsWarper, ThreadCountInvariant)
{
  const Scene scene (0.3, 100, false);
  ShapeCloud out1, out2;
  Warper w1 (1), w2 (2);
  scene.setUp (w1);
  scene.setUp (w2);
  w1.process (out1);
  w2.process (out2);
  ASSERT_NO_FATAL_FAILURE (expectSamePositions (out1, out2));
  EXPECT_EQ (w1.getResult ().cg_iterations, w2.getResult ().cg_iterations);
}

// Scaling every input by 1000 changes nothing but the units.
TEST (TpsWarper, ScaleInvariant)
{
  const Scene scene (0.3, 100, false);
  const double s = 1000.0;
  Eigen::Affine3d S = Eigen::Affine3d::Identity ();
  S.scale (s);
  Warper w1, w2;
  scene.setUp (w1);
  w2.setInputCloud (pcl_subsym::test::transformed (*scene.source, S));
  w2.setInputTarget (pcl_subsym::test::transformed (*scene.target, S));
  w2.setCorrespondences (s * scene.xs, s * scene.fs);
  // Tight CG solves, so that what is compared is the formulation, not where two runs on
  // differently rounded (float) inputs happen to stop.
  w1.setCgTolerance (1e-9);
  w2.setCgTolerance (1e-9);
  ShapeCloud out1, out2;
  w1.process (out1);
  w2.process (out2);
  ASSERT_EQ (out1.size (), out2.size ());
  double max_dev = 0.0;
  for (std::size_t j = 0; j < out1.size (); ++j)
    max_dev = std::max (
        max_dev, (s * out1[j].getVector3fMap ().cast<double> () - out2[j].getVector3fMap ().cast<double> ()).norm () /
                     (s * scene.diag));
  std::printf ("[ measured ] scale 1000: max deviation / diagonal %.2e\n", max_dev);
  EXPECT_LT (max_dev, 1e-5);
  EXPECT_EQ (w1.getResult ().iterations, w2.getResult ().iterations);
}

// Other point types: positions only (PointXYZ) give the same positions.
TEST (TpsWarper, PointXYZMatchesPointNormal)
{
  const Scene scene (0.3, 100, false);
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz (new pcl::PointCloud<pcl::PointXYZ>);
  pcl::copyPointCloud (*scene.source, *xyz);
  pcl_subsym::TpsWarper<pcl::PointXYZ> w1;
  w1.setInputCloud (xyz);
  w1.setInputTarget (scene.target);
  w1.setCorrespondences (scene.xs, scene.fs);
  Warper w2;
  scene.setUp (w2);
  pcl::PointCloud<pcl::PointXYZ> out1;
  ShapeCloud out2;
  w1.process (out1);
  w2.process (out2);
  expectSamePositions (out1, out2);
}

// The target's point type only carries the positions and normals: a coloured target with
// the same positions and normals gives the same warp, bit for bit.
TEST (TpsWarper, ColouredTargetMatchesPointNormal)
{
  const Scene scene (0.3, 100, false);
  pcl::PointCloud<pcl::PointXYZRGBNormal>::Ptr coloured (new pcl::PointCloud<pcl::PointXYZRGBNormal>);
  pcl::copyPointCloud (*scene.target, *coloured);
  for (std::size_t i = 0; i < coloured->size (); ++i)
    (*coloured)[i].rgba = static_cast<std::uint32_t> (0xff000000u | (i * 2654435761u & 0xffffffu));
  pcl_subsym::TpsWarper<pcl::PointNormal, pcl::PointXYZRGBNormal> w1;
  w1.setInputCloud (scene.source);
  w1.setInputTarget (coloured);
  w1.setCorrespondences (scene.xs, scene.fs);
  Warper w2;
  scene.setUp (w2);
  ShapeCloud out1, out2;
  w1.process (out1);
  w2.process (out2);
  EXPECT_GT (w1.getResult ().data_inlier_fraction, 0.9);
  ASSERT_NO_FATAL_FAILURE (expectSamePositions (out1, out2));
}

// The result struct after a warp.
TEST (TpsWarper, ResultIsFilled)
{
  const Scene scene (0.3, 100, false);
  Warper w;
  scene.setUp (w);
  ShapeCloud out;
  w.process (out);
  const pcl_subsym::TpsWarpResult& r = w.getResult ();
  printResult (r);
  EXPECT_GE (r.iterations, 2);
  EXPECT_LE (r.iterations, w.getMaximumIterations ());
  EXPECT_GT (r.cg_iterations, 0);
  EXPECT_TRUE (r.converged);
  EXPECT_EQ (r.num_correspondences, 100);
  EXPECT_LT (r.boundary_rms / scene.diag, 2e-3);
  EXPECT_LT (r.data_rms / scene.diag, 1e-3);
  EXPECT_GT (r.data_inlier_fraction, 0.99);
  EXPECT_NEAR (r.cell_size, 2.0 / 16.0, 1e-9); // longest side 2, 16 cells
  EXPECT_NEAR (r.max_correspondence_distance, 0.05 * scene.diag, 1e-6 * scene.diag);
  EXPECT_EQ (r.grid_size[0], 19); // 16 cells + 2 margin cells
  EXPECT_EQ (r.grid_size[1], 19);
  // warpPoint agrees with the output cloud.
  for (std::size_t j = 0; j < out.size (); j += 997)
    EXPECT_LT (
        (w.warpPoint ((*scene.source)[j].getVector3fMap ().cast<double> ()).cast<float> () - out[j].getVector3fMap ())
            .norm (),
        1e-5f);
  // NaN matches are skipped.
  Eigen::Matrix3Xd xs = scene.xs, fs = scene.fs;
  xs (0, 3) = std::numeric_limits<double>::quiet_NaN ();
  fs (1, 7) = std::numeric_limits<double>::infinity ();
  w.setCorrespondences (xs, fs);
  w.process (out);
  EXPECT_EQ (w.getResult ().num_correspondences, 98);
  EXPECT_EQ (out.size (), scene.source->size ());
}

// Bad input: error, cleared output, no crash.
TEST (TpsWarper, BadInput)
{
  const Scene scene (0.3, 100, false);
  const ShapeCloud stale = *scene.source;
  auto expect_cleared = [&] (Warper& w, const char* what) {
    ShapeCloud out = stale;
    w.process (out);
    EXPECT_TRUE (out.empty ()) << what;
    EXPECT_EQ (out.width, 0u) << what;
    EXPECT_TRUE (w.warpPoint (Eigen::Vector3d::Zero ()).hasNaN ()) << what;
  };
  {
    Warper w; // nothing set
    expect_cleared (w, "no input");
  }
  {
    Warper w;
    scene.setUp (w);
    w.setCorrespondences (Eigen::Matrix3Xd (3, 0), Eigen::Matrix3Xd (3, 0));
    expect_cleared (w, "no correspondences");
  }
  {
    Warper w;
    scene.setUp (w);
    w.setCorrespondences (scene.xs, scene.fs.leftCols (5));
    expect_cleared (w, "mismatched correspondences");
  }
  {
    Warper w;
    scene.setUp (w);
    w.setCorrespondences (Eigen::Matrix3Xd::Constant (3, 4, std::numeric_limits<double>::quiet_NaN ()),
                          Eigen::Matrix3Xd::Zero (3, 4));
    expect_cleared (w, "no finite correspondence");
  }
  {
    Warper w;
    scene.setUp (w);
    w.setInputTarget (ShapeCloud::Ptr (new ShapeCloud));
    expect_cleared (w, "empty target");
  }
  {
    Warper w;
    scene.setUp (w);
    w.setInputTarget (ShapeCloud::ConstPtr ());
    expect_cleared (w, "no target");
  }
  {
    Warper w;
    scene.setUp (w);
    ShapeCloud::Ptr nan_normals (new ShapeCloud (*scene.target));
    for (auto& p : *nan_normals)
      p.normal_x = std::numeric_limits<float>::quiet_NaN ();
    w.setInputTarget (nan_normals);
    expect_cleared (w, "target without finite normals");
  }
  {
    Warper w;
    scene.setUp (w);
    w.setInputCloud (ShapeCloud::Ptr (new ShapeCloud));
    expect_cleared (w, "empty source");
  }
  {
    Warper w;
    scene.setUp (w);
    w.setRegularizationWeight (0.0);
    expect_cleared (w, "λ_r = 0");
  }
  {
    Warper w;
    scene.setUp (w);
    w.setGridCellSize (1e-4);
    expect_cleared (w, "grid too large");
  }
  {
    // A good run after a failed one on the same instance.
    Warper w;
    scene.setUp (w);
    w.setInputTarget (ShapeCloud::Ptr (new ShapeCloud));
    expect_cleared (w, "empty target");
    w.setInputTarget (scene.target);
    ShapeCloud out;
    w.process (out);
    EXPECT_EQ (out.size (), scene.source->size ());
  }
}

// A shared, pre-built target tree (force_no_recompute) gives the same warp.
TEST (TpsWarper, SharedTargetTree)
{
  const Scene scene (0.3, 100, false);
  pcl::search::KdTree<pcl::PointNormal>::Ptr tree (new pcl::search::KdTree<pcl::PointNormal>);
  tree->setInputCloud (scene.target);
  Warper w1, w2;
  scene.setUp (w1);
  scene.setUp (w2);
  w2.setTargetSearchMethod (tree, true);
  ShapeCloud out1, out2;
  w1.process (out1);
  w2.process (out2);
  expectSamePositions (out1, out2);
}

// The matches given as PCL index pairs warp exactly as the same matches given as points;
// a pair out of range is skipped, like a non-finite column.
TEST (TpsWarper, CorrespondencesAsIndexPairsGiveTheSameWarp)
{
  ShapeCloud::Ptr plane = pcl_subsym::test::makeHeightField (1.0, 0.04, relief);
  const KnownWarp g (0.3);
  ShapeCloud::Ptr target = g.apply (*plane); // target point i = g (input point i)
  pcl::Correspondences pairs;
  for (std::size_t i = 0; i < plane->size (); i += 37)
    pairs.emplace_back (static_cast<int> (i), static_cast<int> (i), 0.0f);
  Eigen::Matrix3Xd xs (3, pairs.size ()), fs (3, pairs.size ());
  for (std::size_t j = 0; j < pairs.size (); ++j) {
    xs.col (j) = (*plane)[pairs[j].index_query].getVector3fMap ().cast<double> ();
    fs.col (j) = (*target)[pairs[j].index_match].getVector3fMap ().cast<double> ();
  }
  ShapeCloud by_points, by_pairs;
  Warper a, b;
  a.setInputCloud (plane);
  a.setInputTarget (target);
  a.setCorrespondences (xs, fs);
  a.process (by_points);
  b.setInputCloud (plane);
  b.setInputTarget (target);
  pcl::Correspondences with_bad = pairs;
  with_bad.emplace_back (static_cast<int> (plane->size ()), 0, 0.0f); // past the input's end
  with_bad.emplace_back (0, -1, 0.0f);
  b.setCorrespondences (with_bad);
  EXPECT_EQ (b.getCorrespondenceSourcePoints ().cols (), static_cast<Eigen::Index> (pairs.size () + 2));
  EXPECT_FALSE (b.getCorrespondenceSourcePoints ().col (pairs.size ()).allFinite ());
  b.process (by_pairs);
  ASSERT_GT (by_points.size (), 0u);
  ASSERT_NO_FATAL_FAILURE (expectSamePositions (by_pairs, by_points));
  EXPECT_EQ (b.getResult ().boundary_rms, a.getResult ().boundary_rms);
}
