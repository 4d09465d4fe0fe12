/*
 * alignRegion (the rigid pose of a reference region on an instance region) against exact
 * answers: a recessed window whose copy is turned by a known rotation, with the match's
 * guess turned wrong; a symmetric window, where the smallest of the equally good turns
 * must win; and a guess that turns the window inside out, which only its normals reject.
 */
#include <gtest/gtest.h>

#include <pcl_subsym/dense/region_alignment.h>

#include <pcl/common/transforms.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Geometry>

#include <cmath>
#include <random>

using namespace pcl_subsym;

namespace
{

/** Random points (uniform by area, fixed seed) on a wall piece [0, 2] × [0, 3] at z = 0
  * with a recess of depth 0.3 over [x0, x1] × [y0, y1]: the front face around the
  * opening, the recess's bottom and its four sides, normals facing out of the wall. */
pcl::PointCloud<pcl::PointNormal>::Ptr
recessedWindow (double x0, double x1, double y0, double y1, unsigned seed, int n = 6000)
{
  const double depth = 0.3;
  struct Face
  {
    Eigen::Vector3d origin, u, v, normal;
    bool front;
  };
  const std::vector<Face> faces = {{{0, 0, 0}, {2, 0, 0}, {0, 3, 0}, {0, 0, 1}, true},
                                   {{x0, y0, -depth}, {x1 - x0, 0, 0}, {0, y1 - y0, 0}, {0, 0, 1}, false},
                                   {{x0, y0, -depth}, {0, y1 - y0, 0}, {0, 0, depth}, {1, 0, 0}, false},
                                   {{x1, y0, -depth}, {0, y1 - y0, 0}, {0, 0, depth}, {-1, 0, 0}, false},
                                   {{x0, y0, -depth}, {x1 - x0, 0, 0}, {0, 0, depth}, {0, 1, 0}, false},
                                   {{x0, y1, -depth}, {x1 - x0, 0, 0}, {0, 0, depth}, {0, -1, 0}, false}};
  std::vector<double> area;
  for (const auto& f : faces)
    area.push_back (f.u.cross (f.v).norm ());
  std::mt19937 rng (seed);
  std::discrete_distribution<int> pick (area.begin (), area.end ());
  std::uniform_real_distribution<double> unit (0.0, 1.0);
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud (new pcl::PointCloud<pcl::PointNormal>);
  while (static_cast<int> (cloud->size ()) < n) {
    const Face& f = faces[pick (rng)];
    const Eigen::Vector3d p = f.origin + unit (rng) * f.u + unit (rng) * f.v;
    if (f.front && p.x () > x0 && p.x () < x1 && p.y () > y0 && p.y () < y1)
      continue; // the opening
    pcl::PointNormal q;
    q.getVector3fMap () = p.cast<float> ();
    q.getNormalVector3fMap () = f.normal.cast<float> ();
    cloud->push_back (q);
  }
  return cloud;
}

Eigen::Matrix4d
pose (const Eigen::Vector3d& axis, double angle_deg, const Eigen::Vector3d& shift, const Eigen::Vector3d& about)
{
  Eigen::Affine3d a = Eigen::Translation3d (shift + about) * Eigen::AngleAxisd (angle_deg * M_PI / 180.0, axis) *
                      Eigen::Translation3d (-about);
  return a.matrix ();
}

pcl::PointCloud<pcl::PointNormal>::Ptr
moved (const pcl::PointCloud<pcl::PointNormal>& c, const Eigen::Matrix4d& t)
{
  pcl::PointCloud<pcl::PointNormal>::Ptr out (new pcl::PointCloud<pcl::PointNormal>);
  pcl::transformPointCloudWithNormals (c, *out, t.cast<float> ());
  return out;
}

double
degrees (double radians)
{
  return radians * 180.0 / M_PI;
}

} // namespace

// An asymmetric window (its opening off centre) turned by 40° in the wall plane: the
// guess, turned by another 180°, pairs the wrong corners; the regions find the true pose.
TEST (RegionAlignment, AsymmetricCopyGetsItsTruePoseFromAWrongGuess)
{
  const auto ref = recessedWindow (0.3, 1.1, 1.4, 2.6, 1);
  const Eigen::Vector3d centre (1.0, 1.5, 0.0);
  const Eigen::Matrix4d truth = pose (Eigen::Vector3d::UnitZ (), 40.0, Eigen::Vector3d (5.0, 1.0, 0.0), centre);
  const auto inst = moved (*recessedWindow (0.3, 1.1, 1.4, 2.6, 2), truth);
  const Eigen::Matrix4d wrong = truth * pose (Eigen::Vector3d::UnitZ (), 180.0, Eigen::Vector3d::Zero (), centre);
  const RegionAlignment a = alignRegion (*ref, *inst, wrong);
  ASSERT_EQ (a.starts.size (), 6u);
  EXPECT_NE (a.chosen, 0);
  EXPECT_LT (degrees (rotationBetween (a.pose.transform, truth)), 1.0);
  EXPECT_LT ((a.pose.transform.topRightCorner<3, 1> () - truth.topRightCorner<3, 1> ()).norm (), 0.02);
  // The wrong guess refines to a worse fit than the chosen pose.
  EXPECT_GT (a.starts[0].score, 2.0 * a.pose.score);
}

// A symmetric window (opening centred) fits turned by 180° as well as upright: of the
// equally good poses the smallest turn wins, whatever the guess.
TEST (RegionAlignment, SymmetricCopyTakesTheSmallestTurn)
{
  const auto ref = recessedWindow (0.5, 1.5, 0.7, 2.3, 3);
  const Eigen::Vector3d centre (1.0, 1.5, 0.0);
  const Eigen::Matrix4d truth = pose (Eigen::Vector3d::UnitZ (), 0.0, Eigen::Vector3d (4.0, 0.0, 0.0), centre);
  const auto inst = moved (*recessedWindow (0.5, 1.5, 0.7, 2.3, 4), truth);
  const Eigen::Matrix4d turned = truth * pose (Eigen::Vector3d::UnitZ (), 180.0, Eigen::Vector3d::Zero (), centre);
  const RegionAlignment a = alignRegion (*ref, *inst, turned);
  // The turned guess is an exact symmetry: it fits as well...
  EXPECT_LT (a.starts[0].score, 1.5 * a.pose.score + 1e-3);
  EXPECT_NEAR (degrees (a.starts[0].angle), 180.0, 1.0);
  // ... and the upright pose is taken.
  EXPECT_LT (degrees (a.pose.angle), 1.0);
  EXPECT_LT ((a.pose.transform.topRightCorner<3, 1> () - truth.topRightCorner<3, 1> ()).norm (), 0.02);
}

// A guess turned by 180° about the window's vertical axis mirrors it left to right and
// turns the recess into a bump: the points of a symmetric window still lie close, but
// the normals face into the wall, so that pose does not count as a fit.
TEST (RegionAlignment, InsideOutGuessIsRejectedByTheNormals)
{
  const auto ref = recessedWindow (0.5, 1.5, 0.7, 2.3, 5);
  const auto inst =
      moved (*recessedWindow (0.5, 1.5, 0.7, 2.3, 6),
             pose (Eigen::Vector3d::UnitZ (), 0.0, Eigen::Vector3d (0.0, 4.0, 0.0), Eigen::Vector3d::Zero ()));
  const Eigen::Matrix4d truth =
      pose (Eigen::Vector3d::UnitZ (), 0.0, Eigen::Vector3d (0.0, 4.0, 0.0), Eigen::Vector3d::Zero ());
  const Eigen::Matrix4d inside_out =
      truth * pose (Eigen::Vector3d::UnitY (), 180.0, Eigen::Vector3d::Zero (), Eigen::Vector3d (1.0, 1.5, -0.15));
  const RegionAlignment a = alignRegion (*ref, *inst, inside_out);
  EXPECT_LT (degrees (a.pose.angle), 1.0);
  EXPECT_GT (a.starts[0].score, 2.0 * a.pose.score);
}

// An empty instance region leaves the guess, with an infinite score.
TEST (RegionAlignment, EmptyRegionKeepsTheGuess)
{
  const auto ref = recessedWindow (0.5, 1.5, 0.7, 2.3, 7, 500);
  pcl::PointCloud<pcl::PointNormal> empty;
  const Eigen::Matrix4d guess =
      pose (Eigen::Vector3d::UnitZ (), 30.0, Eigen::Vector3d (1, 2, 3), Eigen::Vector3d::Zero ());
  const RegionAlignment a = alignRegion (*ref, empty, guess);
  EXPECT_TRUE (a.starts.empty ());
  EXPECT_TRUE (a.pose.transform.isApprox (guess));
  EXPECT_TRUE (std::isinf (a.pose.score));
}

// A copy stretched by 1.3 across and 0.9 up (a wider, lower window) and turned by 25° in
// the wall plane: from the rigid pose, the affine fit recovers the stretch, so that a
// point on the far jamb lands on the far jamb.
TEST (RegionAlignment, AffineFitRecoversTheCopysStretch)
{
  const auto ref = recessedWindow (0.3, 1.1, 1.4, 2.6, 8);
  const Eigen::Vector3d centre (1.0, 1.5, 0.0);
  const Eigen::Matrix4d turn = pose (Eigen::Vector3d::UnitZ (), 25.0, Eigen::Vector3d (6.0, -2.0, 0.0), centre);
  Eigen::Matrix4d stretch = Eigen::Matrix4d::Identity ();
  stretch (0, 0) = 1.3;
  stretch (1, 1) = 0.9;
  const Eigen::Matrix4d truth = turn * stretch;
  // The copy's own points, sampled on the stretched window (normals of a stretch along
  // the axes stay axis-aligned).
  const auto local = recessedWindow (0.3, 1.1, 1.4, 2.6, 9);
  pcl::PointCloud<pcl::PointNormal> stretched (*local);
  for (auto& p : stretched) {
    p.x *= 1.3f;
    p.y *= 0.9f;
  }
  const auto inst = moved (stretched, turn);
  RegionAlignmentParameters params;
  params.truncation = 0.36; // a tenth of the window's diagonal, as the dense stage uses
  params.iterations = 50;
  const Eigen::Matrix4d a = fitRegionAffine (*ref, *inst, turn, params);
  // The stretch is in the wall plane (the 2×2 block); how depth shears into it is
  // pinned only by the recess's 0.3-deep sides, so it is not asked for here.
  EXPECT_LT ((a.topLeftCorner<2, 2> () - truth.topLeftCorner<2, 2> ()).norm (), 0.03) << a << "\n" << truth;
  // The far corner of the opening, (1.1, 2.6, 0), lands within 1 % of the diagonal.
  const Eigen::Vector4d corner (1.1, 2.6, 0.0, 1.0);
  EXPECT_LT ((a * corner - truth * corner).head<3> ().norm (), 0.036);
  // A flat region (the front face only) cannot fix the stretch across the wall: the fit
  // keeps its start.
  pcl::PointCloud<pcl::PointNormal> flat;
  for (const auto& p : *ref)
    if (std::abs (p.z) < 1e-6f)
      flat.push_back (p);
  const Eigen::Matrix4d f = fitRegionAffine (flat, flat, Eigen::Matrix4d::Identity (), params);
  EXPECT_TRUE (f.isApprox (Eigen::Matrix4d::Identity ()));
}
