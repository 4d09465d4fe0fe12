/*
 * Tests of pcl_subsym::CreaseSegmentation on analytic shapes, for both algorithms: the
 * traced lines of a cube (the default) are connected, follow the cube's edges to within
 * half a spacing and cover them end to end, also on i.i.d. random samplings; the thinned
 * crease points (the paper's erosion) are one point wide, connected, and within half a
 * spacing of the edges; a V-groove gives one valley and two ridges; invariants (rotation,
 * scale, thread count, inverted normals) and the error paths.
 */
#include <gtest/gtest.h>

#include <analytic_shapes.h>
#include <curvature_helpers.h>
#include <pcl_subsym/features/crease_segmentation.h>
#include <pcl_subsym/features/impl/crease_segmentation.hpp> // a curvature type the library is not compiled for
#include <pcl_subsym/features/signed_curvature.h>

#include <pcl/search/kdtree.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <set>
#include <vector>

namespace
{

using pcl_subsym::CreaseSegmentation;
using pcl_subsym::CreaseSkeleton;
using pcl_subsym::SignedCurvature;
using pcl_subsym::test::curvatureOf;
using pcl_subsym::test::ShapeCloud;
using CurvatureCloud = pcl::PointCloud<SignedCurvature>;
using Segmenter = CreaseSegmentation<pcl::PointNormal, pcl::PointNormal>;

constexpr double kSide = 2.0;
constexpr double kSpacing = 0.04; // 50 cells per cube side, 15000 points

struct Segmented
{
  std::vector<pcl::PointIndices> lines;
  std::vector<int> kinds;
  CreaseSkeleton::ConstPtr skeleton;
  float threshold = 0.0f;
  double radius = 0.0;
};

Segmented
segment (const ShapeCloud::ConstPtr& cloud, const CurvatureCloud::ConstPtr& curvature, double radius = 0.0,
         unsigned int threads = 0, bool tracing = true)
{
  Segmenter seg;
  seg.setTracing (tracing);
  seg.setInputCloud (cloud);
  seg.setInputNormals (cloud);
  seg.setInputCurvature (curvature);
  seg.setRadius (radius);
  seg.setNumberOfThreads (threads);
  Segmented out;
  seg.extract (out.lines);
  out.kinds = seg.getLineKinds ();
  out.skeleton = seg.getSkeleton ();
  out.threshold = seg.getUsedCurvatureThreshold ();
  out.radius = seg.getUsedRadius ();
  return (out);
}

/** Distance of a point of the axis-aligned cube's surface to the nearest cube edge. */
double
distanceToCubeEdge (const Eigen::Vector3d& p, double side)
{
  Eigen::Vector3d a = p.cwiseAbs ();
  std::sort (a.data (), a.data () + 3);
  const double d1 = 0.5 * side - a[1], d2 = 0.5 * side - a[2];
  return (std::sqrt (d1 * d1 + d2 * d2));
}

/** Distance to the nearest cube corner. */
double
distanceToCubeCorner (const Eigen::Vector3d& p, double side)
{
  return ((p.cwiseAbs () - Eigen::Vector3d::Constant (0.5 * side)).norm ());
}

/** Number of connected components of the skeleton graph. */
int
skeletonComponents (const CreaseSkeleton& s)
{
  std::vector<int> label (s.size (), -1);
  int count = 0;
  for (std::size_t i = 0; i < s.size (); ++i) {
    if (label[i] >= 0)
      continue;
    std::vector<int> stack (1, static_cast<int> (i));
    label[i] = count;
    while (!stack.empty ()) {
      const int q = stack.back ();
      stack.pop_back ();
      for (const int r : s.neighbours[q])
        if (label[r] < 0) {
          label[r] = count;
          stack.push_back (r);
        }
    }
    ++count;
  }
  return (count);
}

/** The properties every thinned cube must have: one ridge line, connected, one point
  * wide away from the corners, on the edges. */
void
expectThinCubeRidges (const Segmented& s, const Eigen::Affine3d& to_cube, double side, double spacing,
                      double max_edge_distance)
{
  ASSERT_EQ (s.lines.size (), 1u);
  EXPECT_EQ (s.kinds[0], 1);
  ASSERT_TRUE (s.skeleton);
  const CreaseSkeleton& sk = *s.skeleton;
  ASSERT_GT (sk.size (), 12u * 10u);
  EXPECT_EQ (sk.size (), s.lines[0].indices.size ());
  EXPECT_EQ (skeletonComponents (sk), 1);
  const double unit = to_cube.linear ().col (0).norm (); // cloud units -> cube units
  int wide = 0;
  for (std::size_t i = 0; i < sk.size (); ++i) {
    const Eigen::Vector3d p = to_cube * sk.positions[i].cast<double> ();
    EXPECT_LE (distanceToCubeEdge (p, side), max_edge_distance * spacing) << "point " << i;
    EXPECT_GE (sk.neighbours[i].size (), 1u);
    EXPECT_EQ (sk.kinds[i], 1);
    EXPECT_GT (sk.kmax[i], 0.0f);
    // One point wide: more than two thinned neighbours only at the crossings.
    if (sk.neighbours[i].size () > 2) {
      ++wide;
      EXPECT_LE (distanceToCubeCorner (p, side), 2.0 * s.radius * unit) << "point " << i;
    }
    // The neighbour lists are symmetric.
    for (const int j : sk.neighbours[i]) {
      const auto& back = sk.neighbours[j];
      EXPECT_NE (std::find (back.begin (), back.end (), static_cast<int> (i)), back.end ());
    }
  }
  EXPECT_GE (wide, 8);
  EXPECT_LE (wide, 8 * 4);
}

/** The properties every traced cube must have: one ridge line, connected, its centres (the
  * traced crest, what the graph is built from) within `centre_distance` spacings of the
  * edges (the crest is the centroid of the upper half of the |k_max| bump, on both faces
  * of an edge: about half a spacing inside a convex edge), every skeleton point an input
  * point within `point_distance` spacings of an edge (the input point nearest the crest
  * that no other vertex took), crossings only at the corners, and all 12 edges covered up
  * to 2.5 fit radii from the corners. Within 2.5 fit radii of a corner, where the fit blends
  * the three creases, a line may stop short, bend, or leave a spur along a face's diagonal
  * up to 1.25 fit radii off the edges (where the fit sees two edges, |k_max| has a ridge
  * of its own); the graph stage joins the ends and prunes the spurs there
  * (FeatureGraph.*Cube* check the graph). */
void
expectTracedCubeRidges (const Segmented& s, const Eigen::Affine3d& to_cube, double side, double spacing,
                        double centre_distance, double point_distance)
{
  ASSERT_EQ (s.lines.size (), 1u);
  EXPECT_EQ (s.kinds[0], 1);
  ASSERT_TRUE (s.skeleton);
  const CreaseSkeleton& sk = *s.skeleton;
  ASSERT_GT (sk.size (), 12u * 10u);
  ASSERT_EQ (sk.centres.size (), sk.size ());
  EXPECT_EQ (sk.size (), s.lines[0].indices.size ()) << "one input point per skeleton point";
  EXPECT_TRUE (std::is_sorted (sk.indices.begin (), sk.indices.end ()));
  EXPECT_EQ (skeletonComponents (sk), 1);
  const double unit = to_cube.linear ().col (0).norm ();
  const double fit_radius = 3.0 * spacing; // the curvature radius the tests use
  int crossings = 0;
  for (std::size_t i = 0; i < sk.size (); ++i) {
    const Eigen::Vector3d c = to_cube * sk.centres[i].cast<double> ();
    const Eigen::Vector3d p = to_cube * sk.positions[i].cast<double> ();
    const double corner = distanceToCubeCorner (c, side);
    const bool near_corner = corner <= 2.5 * fit_radius;
    EXPECT_LE (distanceToCubeEdge (c, side), near_corner ? 1.25 * fit_radius : centre_distance * spacing)
        << "centre " << i << " at " << c.transpose ();
    EXPECT_LE (distanceToCubeEdge (p, side), near_corner ? 1.25 * fit_radius + spacing : point_distance * spacing)
        << "point " << i;
    EXPECT_GE (sk.neighbours[i].size (), 1u);
    EXPECT_EQ (sk.kinds[i], 1);
    EXPECT_GT (sk.kmax[i], 0.0f);
    if (sk.neighbours[i].size () > 2) {
      ++crossings;
      EXPECT_TRUE (near_corner) << "point " << i << " at " << c.transpose ();
    }
    for (const int j : sk.neighbours[i]) {
      const auto& back = sk.neighbours[j];
      EXPECT_NE (std::find (back.begin (), back.end (), static_cast<int> (i)), back.end ());
    }
  }
  EXPECT_GE (crossings, 8);
  EXPECT_LE (crossings, 8 * 4);
  for (int axis = 0; axis < 3; ++axis)
    for (int sa = -1; sa <= 1; sa += 2)
      for (int sb = -1; sb <= 1; sb += 2)
        for (const double t : {-1.0, 0.0, 1.0}) {
          Eigen::Vector3d q;
          q[axis] = t * (0.5 * side - 2.5 * fit_radius);
          q[(axis + 1) % 3] = 0.5 * sa * side;
          q[(axis + 2) % 3] = 0.5 * sb * side;
          double best = std::numeric_limits<double>::max ();
          for (const auto& c : sk.centres)
            best = std::min (best, (to_cube * c.cast<double> () - q).norm ());
          EXPECT_LE (best, 1.5 * spacing) << "edge point " << q.transpose ();
        }
}

} // namespace

TEST (CreaseSegmentation, CubeEdgesTraceToOneConnectedLineOnTheEdges)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  const Segmented s = segment (cube, curvatureOf (cube, 3 * kSpacing));
  expectTracedCubeRidges (s, Eigen::Affine3d::Identity (), kSide, kSpacing, 0.6, 1.6);
  EXPECT_NEAR (s.radius, 2.1 * kSpacing, 0.05 * kSpacing) << "automatic radius ~2 spacings";
}

TEST (CreaseSegmentation, RandomlySampledCubesTraceAlongTheEdges)
{
  // i.i.d. points: clumps and gaps of a few spacings, where thinning a thresholded band
  // breaks lines and leaves spurs.
  for (const std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    SCOPED_TRACE (seed);
    const auto cube = pcl_subsym::test::makeRandomCube (kSide, 15000, seed);
    const Segmented s = segment (cube, curvatureOf (cube, 3 * kSpacing));
    // Single vertices wobble by up to ~2 spacings where the sampling leaves a gap; on
    // average the crest is as close to the edge as on the grid.
    expectTracedCubeRidges (s, Eigen::Affine3d::Identity (), kSide, kSpacing, 2.5, 2.5);
    double sum = 0.0;
    for (const auto& c : s.skeleton->centres)
      sum += distanceToCubeEdge (c.cast<double> (), kSide);
    EXPECT_LE (sum / static_cast<double> (s.skeleton->size ()), 0.6 * kSpacing);
  }
}

TEST (CreaseSegmentation, CubeEdgesThinToOnePointWideLinesOnTheEdges)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  const Segmented s = segment (cube, curvatureOf (cube, 3 * kSpacing), 0.0, 0, false);
  // The grid's nearest points are half a spacing from each edge.
  expectThinCubeRidges (s, Eigen::Affine3d::Identity (), kSide, kSpacing, 0.51);
  EXPECT_NEAR (s.radius, 2.1 * kSpacing, 0.05 * kSpacing) << "automatic radius ~2 spacings";
  // Every edge of the cube is covered end to end: thinned points within a spacing of the
  // midpoint and near both ends of each of the 12 edges.
  const CreaseSkeleton& sk = *s.skeleton;
  for (int axis = 0; axis < 3; ++axis)
    for (int sa = -1; sa <= 1; sa += 2)
      for (int sb = -1; sb <= 1; sb += 2)
        for (const double t : {-0.4, 0.0, 0.4}) {
          Eigen::Vector3d q;
          q[axis] = t * kSide;
          q[(axis + 1) % 3] = 0.5 * sa * kSide;
          q[(axis + 2) % 3] = 0.5 * sb * kSide;
          double best = std::numeric_limits<double>::max ();
          for (const auto& p : sk.positions)
            best = std::min (best, (p.cast<double> () - q).norm ());
          EXPECT_LE (best, 1.5 * kSpacing) << "edge point " << q.transpose ();
        }
}

TEST (CreaseSegmentation, RotatedJitteredAndNoisyCubesStayThinAndOnTheEdges)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  for (const double angle : {0.3, 1.1}) {
    Eigen::Affine3d t = Eigen::Affine3d::Identity ();
    t.rotate (Eigen::AngleAxisd (angle, Eigen::Vector3d (1, 2, 3).normalized ()));
    const auto rotated = pcl_subsym::test::transformed (*cube, t);
    SCOPED_TRACE (angle);
    const auto curvature = curvatureOf (rotated, 3 * kSpacing);
    expectThinCubeRidges (segment (rotated, curvature, 0.0, 0, false), t.inverse (), kSide, kSpacing, 0.51);
    expectTracedCubeRidges (segment (rotated, curvature), t.inverse (), kSide, kSpacing, 0.6, 1.6);
  }
  // Jittered grid (±0.45 spacing) with noise of 0.1 % of the side.
  auto rough = pcl_subsym::test::jitteredCube (*cube, kSide, kSpacing, 0.45, 7);
  pcl_subsym::test::addGaussianNoise (*rough, 0.001 * kSide, 11);
  const auto curvature = curvatureOf (rough, 3 * kSpacing);
  const Segmented s = segment (rough, curvature, 0.0, 0, false);
  expectThinCubeRidges (s, Eigen::Affine3d::Identity (), kSide, kSpacing, 2.0);
  double sum = 0.0;
  for (const auto& p : s.skeleton->positions)
    sum += distanceToCubeEdge (p.cast<double> (), kSide);
  EXPECT_LE (sum / static_cast<double> (s.skeleton->size ()), 0.5 * kSpacing);
  const Segmented traced = segment (rough, curvature);
  expectTracedCubeRidges (traced, Eigen::Affine3d::Identity (), kSide, kSpacing, 1.5, 2.5);
  sum = 0.0;
  for (const auto& c : traced.skeleton->centres)
    sum += distanceToCubeEdge (c.cast<double> (), kSide);
  EXPECT_LE (sum / static_cast<double> (traced.skeleton->size ()), 0.5 * kSpacing);
}

TEST (CreaseSegmentation, InvertedNormalsTurnTheRidgesIntoValleys)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  ShapeCloud::Ptr inverted (new ShapeCloud (*cube));
  for (auto& p : *inverted)
    p.getNormalVector3fMap () *= -1.0f;
  const Segmented out = segment (cube, curvatureOf (cube, 3 * kSpacing));
  const Segmented in = segment (inverted, curvatureOf (inverted, 3 * kSpacing));
  ASSERT_EQ (in.lines.size (), 1u);
  EXPECT_EQ (in.kinds[0], -1);
  EXPECT_FLOAT_EQ (in.threshold, out.threshold);
  // Same thinned points: the erosion order depends on |k_max| only.
  EXPECT_EQ (in.lines[0].indices, out.lines[0].indices);
  for (const float k : in.skeleton->kmax)
    EXPECT_LT (k, 0.0f);
}

TEST (CreaseSegmentation, VGrooveGivesOneValleyAndTwoRidgesAcrossThePatch)
{
  const double spacing = 0.02, a = 0.2, d = 0.2;
  const auto patch = pcl_subsym::test::makeGroovePatch (spacing, a, d);
  const auto curvature = curvatureOf (patch, 3 * spacing);
  for (const bool tracing : {true, false}) {
    SCOPED_TRACE (tracing ? "traced" : "thinned");
    const Segmented s = segment (patch, curvature, 0.0, 0, tracing);
    ASSERT_EQ (s.lines.size (), 3u);
    // Traced lines stand on the input point nearest their crest that no other vertex took;
    // their centres are the crest.
    const double tolerance = tracing ? 1.6 * spacing : spacing;
    if (tracing)
      for (std::size_t i = 0; i < s.skeleton->size (); ++i) {
        const double y = s.skeleton->centres[i].y ();
        const double crease_y = s.skeleton->kinds[i] < 0 ? 0.25 * spacing : 0.25 * spacing + (y < 0 ? -a : a);
        EXPECT_LE (std::abs (y - crease_y), 0.6 * spacing) << "centre " << i;
      }
    int valleys = 0;
    for (std::size_t l = 0; l < s.lines.size (); ++l) {
      const double crease_y = s.kinds[l] < 0 ? 0.25 * spacing : 0.25 * spacing + (l == 0 ? -a : a);
      double xmin = 1e9, xmax = -1e9;
      for (const int idx : s.lines[l].indices) {
        const auto& p = (*patch)[idx];
        EXPECT_LE (std::abs (p.y - crease_y), tolerance) << "line " << l;
        xmin = std::min<double> (xmin, p.x);
        xmax = std::max<double> (xmax, p.x);
      }
      // The line runs up to the patch's open border on both sides.
      EXPECT_LE (xmin, -1.0 + 2 * spacing) << "line " << l;
      EXPECT_GE (xmax, 1.0 - 2 * spacing) << "line " << l;
      valleys += s.kinds[l] < 0 ? 1 : 0;
    }
    EXPECT_EQ (valleys, 1);
    EXPECT_EQ (s.kinds[1], -1) << "lines are ordered by their first point (y ascending)";
  }
}

TEST (CreaseSegmentation, ScalingBy1000ScalesTheThresholdAndKeepsTheLines)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  Eigen::Affine3d scale = Eigen::Affine3d::Identity ();
  scale.scale (1000.0);
  const auto big = pcl_subsym::test::transformed (*cube, scale);
  const Segmented a = segment (cube, curvatureOf (cube, 3 * kSpacing));
  const Segmented b = segment (big, curvatureOf (big, 3000 * kSpacing));
  EXPECT_NEAR (b.threshold * 1000.0f, a.threshold, 2e-3f * a.threshold);
  EXPECT_NEAR (b.radius / 1000.0, a.radius, 1e-5 * a.radius);
  ASSERT_EQ (b.lines.size (), 1u);
  EXPECT_EQ (b.kinds, a.kinds);
  expectTracedCubeRidges (b, scale.inverse (), kSide, kSpacing, 0.6, 1.6);
  expectThinCubeRidges (segment (big, curvatureOf (big, 3000 * kSpacing), 0.0, 0, false), scale.inverse (), kSide,
                        kSpacing, 0.51);
}

TEST (CreaseSegmentation, ResultDoesNotDependOnTheThreadCount)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  const auto curvature = curvatureOf (cube, 3 * kSpacing);
  const Segmented one = segment (cube, curvature, 0.0, 1);
  const Segmented two = segment (cube, curvature, 0.0, 2);
  ASSERT_EQ (one.lines.size (), two.lines.size ());
  for (std::size_t l = 0; l < one.lines.size (); ++l)
    EXPECT_EQ (one.lines[l].indices, two.lines[l].indices);
  EXPECT_EQ (one.skeleton->neighbours, two.skeleton->neighbours);
}

// The curvature cloud's type only has to carry kmax and its direction: a cloud of
// PointSignedCurvature (positions besides) gives the same lines as SignedCurvature.
TEST (CreaseSegmentation, AnyCurvatureTypeWithTheFieldsGivesTheSameLines)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  const auto curvature = curvatureOf (cube, 3 * kSpacing);
  pcl::PointCloud<pcl_subsym::PointSignedCurvature>::Ptr located (
      new pcl::PointCloud<pcl_subsym::PointSignedCurvature>);
  located->resize (curvature->size ());
  for (std::size_t i = 0; i < curvature->size (); ++i) {
    auto& p = (*located)[i];
    p.getVector3fMap () = (*cube)[i].getVector3fMap ();
    p.kmax = (*curvature)[i].kmax;
    p.kmin = (*curvature)[i].kmin;
    p.dx = (*curvature)[i].dx;
    p.dy = (*curvature)[i].dy;
    p.dz = (*curvature)[i].dz;
  }
  CreaseSegmentation<pcl::PointNormal, pcl::PointNormal, pcl_subsym::PointSignedCurvature> seg;
  seg.setInputCloud (cube);
  seg.setInputNormals (cube);
  seg.setInputCurvature (located);
  std::vector<pcl::PointIndices> lines;
  seg.extract (lines);
  const Segmented reference = segment (cube, curvature);
  ASSERT_FALSE (reference.lines.empty ());
  ASSERT_EQ (lines.size (), reference.lines.size ());
  for (std::size_t l = 0; l < lines.size (); ++l)
    EXPECT_EQ (lines[l].indices, reference.lines[l].indices) << "line " << l;
  EXPECT_EQ (seg.getLineKinds (), reference.kinds);
}

TEST (CreaseSegmentation, SphereHasNoCreasesAndUserThresholdOverrides)
{
  const auto sphere = pcl_subsym::test::makeSphere (8000, 1.0);
  const Segmented s = segment (sphere, curvatureOf (sphere, 0.15));
  EXPECT_TRUE (s.lines.empty ()) << "constant curvature is not a crease";
  EXPECT_GT (s.threshold, 1.0f);

  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  const auto curvature = curvatureOf (cube, 3 * kSpacing);
  const Segmented automatic = segment (cube, curvature);
  Segmenter seg;
  seg.setInputCloud (cube);
  seg.setInputNormals (cube);
  seg.setInputCurvature (curvature);
  seg.setCurvatureThreshold (automatic.threshold);
  std::vector<pcl::PointIndices> lines;
  seg.extract (lines);
  EXPECT_EQ (seg.getUsedCurvatureThreshold (), automatic.threshold);
  ASSERT_EQ (lines.size (), 1u);
  EXPECT_EQ (lines[0].indices, automatic.lines[0].indices);
  // Above every |k_max|: nothing is kept, which is a success with no lines.
  seg.setCurvatureThreshold (1e6f);
  seg.extract (lines);
  EXPECT_TRUE (lines.empty ());
  EXPECT_TRUE (seg.getRegions ().empty ());
  ASSERT_TRUE (seg.getSkeleton ());
  EXPECT_TRUE (seg.getSkeleton ()->empty ());
}

TEST (CreaseSegmentation, AutomaticThresholdRule)
{
  // 90 flat points and 10 crease points: background 0, spread 0, Q_0.99 = 10.
  std::vector<float> values (90, 0.0f);
  for (int i = 0; i < 10; ++i)
    values.push_back (10.0f);
  EXPECT_FLOAT_EQ (pcl_subsym::detail::automaticCreaseThreshold (values, 3.0f, 0.3f, 0.99f), 3.0f);
  // Constant curvature: background 1, spread 0 -> 1 + 3 * 0.1.
  std::vector<float> sphere (50, 1.0f);
  EXPECT_FLOAT_EQ (pcl_subsym::detail::automaticCreaseThreshold (sphere, 3.0f, 0.3f, 0.99f), 1.3f);
  // 0..99: background Q_0.25 = 25, lower half 0..50, its median deviation from 25 is 13.
  std::vector<float> spread;
  for (int i = 99; i >= 0; --i)
    spread.push_back (static_cast<float> (i));
  EXPECT_NEAR (pcl_subsym::detail::automaticCreaseThreshold (spread, 3.0f, 0.3f, 0.99f), 25.0f + 3.0f * 1.4826f * 13.0f,
               1e-3f);
  // Mostly crease (30 % flat): the background is the flat part, not the median.
  std::vector<float> creasy (30, 0.0f);
  for (int i = 0; i < 70; ++i)
    creasy.push_back (5.0f + 0.05f * static_cast<float> (i));
  const float t = pcl_subsym::detail::automaticCreaseThreshold (creasy, 3.0f, 0.3f, 0.99f);
  EXPECT_FLOAT_EQ (t, 0.3f * (5.0f + 0.05f * 68.0f));
  std::vector<float> none;
  EXPECT_EQ (pcl_subsym::detail::automaticCreaseThreshold (none, 3.0f, 0.3f, 0.99f), 0.0f);
}

TEST (CreaseSegmentation, IndicesRestrictTheLinesToTheSelectedPoints)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  const auto curvature = curvatureOf (cube, 3 * kSpacing);
  pcl::IndicesPtr upper (new pcl::Indices);
  for (std::size_t i = 0; i < cube->size (); ++i)
    if ((*cube)[i].z > 0.2f)
      upper->push_back (static_cast<int> (i));
  Segmenter seg;
  seg.setInputCloud (cube);
  seg.setIndices (upper);
  seg.setInputCurvature (curvature);
  std::vector<pcl::PointIndices> lines;
  seg.extract (lines);
  ASSERT_EQ (lines.size (), 1u);
  const std::set<int> allowed (upper->begin (), upper->end ());
  for (const int idx : lines[0].indices)
    EXPECT_TRUE (allowed.count (idx)) << idx;
  // The top square and the upper parts of the four vertical edges: one connected line.
  EXPECT_EQ (skeletonComponents (*seg.getSkeleton ()), 1);
}

TEST (CreaseSegmentation, MeshPolygonsGiveTheSameGrooveLines)
{
  const double spacing = 0.02;
  const auto patch = pcl_subsym::test::makeGroovePatch (spacing, 0.2, 0.2);
  const auto curvature = curvatureOf (patch, 3 * spacing);
  // The grid triangulated: (2m + 1)^2 vertices row by row.
  const int side = static_cast<int> (std::lround (std::sqrt (static_cast<double> (patch->size ()))));
  ASSERT_EQ (static_cast<std::size_t> (side * side), patch->size ());
  std::vector<pcl::Vertices> faces;
  for (int i = 0; i + 1 < side; ++i)
    for (int j = 0; j + 1 < side; ++j) {
      const int v00 = i * side + j, v01 = v00 + 1, v10 = v00 + side, v11 = v10 + 1;
      pcl::Vertices t1, t2;
      t1.vertices = {v00, v10, v11};
      t2.vertices = {v00, v11, v01};
      faces.push_back (t1);
      faces.push_back (t2);
    }
  Segmenter seg;
  seg.setInputCloud (patch);
  seg.setInputCurvature (curvature);
  seg.setInputPolygons (faces);
  std::vector<pcl::PointIndices> lines;
  seg.extract (lines);
  ASSERT_EQ (lines.size (), 3u);
  EXPECT_EQ (seg.getLineKinds (), (std::vector<int>{1, -1, 1}));
  std::set<std::pair<int, int>> edges;
  for (const auto& f : faces)
    for (int k = 0; k < 3; ++k) {
      const int u = static_cast<int> (f.vertices[k]), v = static_cast<int> (f.vertices[(k + 1) % 3]);
      edges.emplace (std::min (u, v), std::max (u, v));
    }
  double mean_edge = 0.0;
  for (const auto& e : edges)
    mean_edge += ((*patch)[e.first].getVector3fMap () - (*patch)[e.second].getVector3fMap ()).norm ();
  mean_edge /= static_cast<double> (edges.size ());
  EXPECT_NEAR (seg.getUsedRadius (), 2.0 * mean_edge, 1e-4 * mean_edge) << "2 x the mean mesh edge length";
  for (std::size_t l = 0; l < lines.size (); ++l) {
    double xmin = 1e9, xmax = -1e9;
    for (const int idx : lines[l].indices) {
      xmin = std::min<double> (xmin, (*patch)[idx].x);
      xmax = std::max<double> (xmax, (*patch)[idx].x);
    }
    EXPECT_LE (xmin, -1.0 + 2 * spacing);
    EXPECT_GE (xmax, 1.0 - 2 * spacing);
  }
  // On the mesh every thinned point of a straight line has at most two thinned
  // neighbours (mesh edges), and the lines are connected.
  const CreaseSkeleton& sk = *seg.getSkeleton ();
  EXPECT_EQ (skeletonComponents (sk), 3);
  for (std::size_t i = 0; i < sk.size (); ++i)
    EXPECT_LE (sk.neighbours[i].size (), 2u);
}

TEST (CreaseSegmentation, CreaseCloudAndThinnedIndices)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  Segmenter seg;
  seg.setInputCloud (cube);
  seg.setInputNormals (cube);
  seg.setInputCurvature (curvatureOf (cube, 3 * kSpacing));
  std::vector<pcl::PointIndices> lines;
  seg.extract (lines);
  ASSERT_EQ (lines.size (), 1u);
  EXPECT_EQ (seg.getThinnedIndices ().indices, lines[0].indices);
  pcl::PointCloud<pcl_subsym::CreasePoint> creases;
  seg.getCreaseCloud (creases);
  ASSERT_EQ (creases.size (), lines[0].indices.size ());
  for (std::size_t i = 0; i < creases.size (); ++i) {
    EXPECT_EQ (creases[i].kind, 1);
    EXPECT_EQ (creases[i].edge, -1);
    EXPECT_EQ (creases[i].getVector3fMap (), (*cube)[lines[0].indices[i]].getVector3fMap ());
  }
  ASSERT_EQ (seg.getRegions ().size (), 1u);
  EXPECT_GT (seg.getRegions ()[0].indices.size (), 3 * lines[0].indices.size ());
}

TEST (CreaseSegmentation, NonFiniteInputsAreSkipped)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  const auto curvature = curvatureOf (cube, 3 * kSpacing);
  const Segmented clean = segment (cube, curvature);
  // NaN curvature and NaN normals on the x = +1 face: its edges lose one side, but the
  // lines stay on the valid points.
  CurvatureCloud::Ptr holes (new CurvatureCloud (*curvature));
  ShapeCloud::Ptr normals (new ShapeCloud (*cube));
  const float nan = std::numeric_limits<float>::quiet_NaN ();
  for (std::size_t i = 0; i < cube->size (); ++i)
    if ((*cube)[i].normal_x > 0.5f) {
      (*holes)[i].kmax = nan;
      (*normals)[i].normal_y = nan;
    }
  for (const bool normal_holes : {false, true}) {
    Segmenter seg;
    seg.setInputCloud (cube);
    seg.setInputNormals (normal_holes ? normals : cube);
    seg.setInputCurvature (normal_holes ? curvature : holes);
    std::vector<pcl::PointIndices> lines;
    seg.extract (lines);
    ASSERT_FALSE (lines.empty ());
    for (const auto& line : lines)
      for (const int idx : line.indices)
        EXPECT_LT ((*cube)[idx].normal_x, 0.5f);
  }
  EXPECT_FALSE (clean.lines.empty ());
}

TEST (CreaseSegmentation, BadInputClearsTheOutput)
{
  const auto cube = pcl_subsym::test::makeCube (kSide, kSpacing);
  const auto curvature = curvatureOf (cube, 3 * kSpacing);
  std::vector<pcl::PointIndices> lines (3);
  {
    Segmenter seg; // no input at all
    seg.extract (lines);
    EXPECT_TRUE (lines.empty ());
    EXPECT_FALSE (seg.getSkeleton ());
  }
  {
    Segmenter seg; // no curvature
    seg.setInputCloud (cube);
    lines.resize (2);
    seg.extract (lines);
    EXPECT_TRUE (lines.empty ());
  }
  {
    Segmenter seg; // curvature of another size
    seg.setInputCloud (cube);
    CurvatureCloud::Ptr shorter (new CurvatureCloud (*curvature));
    shorter->resize (10);
    seg.setInputCurvature (shorter);
    lines.resize (2);
    seg.extract (lines);
    EXPECT_TRUE (lines.empty ());
    // ... and then a good run after the failure.
    seg.setInputCurvature (curvature);
    seg.extract (lines);
    EXPECT_EQ (lines.size (), 1u);
  }
  {
    // Bad parameters.
    for (int bad = 0; bad < 3; ++bad) {
      Segmenter s2;
      s2.setInputCloud (cube);
      s2.setInputCurvature (curvature);
      if (bad == 0)
        s2.setRadius (-1.0);
      else if (bad == 1)
        s2.setCurvatureThreshold (std::numeric_limits<float>::quiet_NaN ());
      else
        s2.setEndAngle (2.0f);
      lines.resize (2);
      s2.extract (lines);
      EXPECT_TRUE (lines.empty ()) << bad;
    }
  }
  {
    // All curvatures NaN, and a single point: errors or empty, never a crash.
    CurvatureCloud::Ptr nan_curvature (new CurvatureCloud (*curvature));
    for (auto& c : *nan_curvature)
      c.kmax = std::numeric_limits<float>::quiet_NaN ();
    Segmenter seg;
    seg.setInputCloud (cube);
    seg.setInputCurvature (nan_curvature);
    lines.resize (2);
    seg.extract (lines);
    EXPECT_TRUE (lines.empty ());
    ShapeCloud::Ptr one (new ShapeCloud);
    one->push_back ((*cube)[0]);
    CurvatureCloud::Ptr one_k (new CurvatureCloud);
    one_k->push_back ((*curvature)[0]);
    one_k->front ().kmax = 5.0f;
    seg.setInputCloud (one);
    seg.setInputCurvature (one_k);
    seg.extract (lines);
    EXPECT_TRUE (lines.empty ());
  }
}
