/*
 * pcl_subsym — tests of BoundaryLines (border lines of a scanned surface) and of
 * mergeSkeletons, against exact borders: a randomly sampled square sheet with a square
 * hole, whose two borders are known.
 */
#include <gtest/gtest.h>

#include <analytic_shapes.h>
#include <pcl_subsym/features/boundary_lines.h>
#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/features/impl/boundary_lines.hpp>

#include <pcl/console/print.h>

#include <algorithm>
#include <array>
#include <vector>
#include <cmath>
#include <limits>
#include <numeric>
#include <set>

namespace
{

using pcl_subsym::CreaseSkeleton;
using pcl_subsym::test::ShapeCloud;
using Lines = pcl_subsym::BoundaryLines<pcl::PointNormal, pcl::PointNormal>;

constexpr double kSide = 4.0;                // sheet [0, 4]^2 in z = 0
constexpr double kHole0 = 1.0, kHole1 = 2.5; // hole [1, 2.5]^2

/** n points uniform by area on [0, width] × [0, depth], normals +z, where height (x, y)
  * is finite (a NaN height is a hole): the random sampling of a sheet. */
template <typename Height>
ShapeCloud::Ptr
sampleSheet (std::size_t n, std::uint64_t seed, double width, double depth, Height height)
{
  ShapeCloud::Ptr cloud (new ShapeCloud);
  pcl_subsym::test::Rng rng (seed);
  while (cloud->size () < n) {
    const double x = width * rng.uniform (), y = depth * rng.uniform (), z = height (x, y);
    if (std::isfinite (z))
      pcl_subsym::test::addPoint (*cloud, Eigen::Vector3d (x, y, z), Eigen::Vector3d::UnitZ ());
  }
  return (cloud);
}

/** n points uniform by area on the sheet minus the hole (random sampling), normals +z. */
ShapeCloud::Ptr
makeHoledSheet (std::size_t n, std::uint64_t seed)
{
  return (sampleSheet (n, seed, kSide, kSide, [] (double x, double y) {
    const bool hole = x > kHole0 && x < kHole1 && y > kHole0 && y < kHole1;
    return hole ? std::numeric_limits<double>::quiet_NaN () : 0.0;
  }));
}

/** Distance of p from the outer border and from the hole's border. */
double
outerDistance (const Eigen::Vector3f& p)
{
  return (std::min ({p.x (), p.y (), static_cast<float> (kSide) - p.x (), static_cast<float> (kSide) - p.y ()}));
}

double
holeDistance (const Eigen::Vector3f& p)
{
  const double dx = std::max ({kHole0 - p.x (), 0.0, p.x () - kHole1});
  const double dy = std::max ({kHole0 - p.y (), 0.0, p.y () - kHole1});
  if (dx > 0.0 || dy > 0.0)
    return (std::hypot (dx, dy));
  return (std::min ({p.x () - kHole0, kHole1 - p.x (), p.y () - kHole0, kHole1 - p.y ()}));
}

double
spacingOf (std::size_t n)
{
  return (std::sqrt ((kSide * kSide - (kHole1 - kHole0) * (kHole1 - kHole0)) / static_cast<double> (n)));
}

/** The border lines of cloud (spacing h) with the pipeline's radius, 3.1 spacings. */
CreaseSkeleton
bordersOf (const ShapeCloud::Ptr& cloud, double h)
{
  Lines lines;
  lines.setInputCloud (cloud);
  lines.setInputNormals (cloud);
  lines.setRadiusSearch (static_cast<float> (3.1 * h));
  CreaseSkeleton sk;
  EXPECT_TRUE (lines.extract (sk));
  return (sk);
}

TEST (BoundaryLines, RandomlySampledHoledSheetHasItsTwoBordersAsClosedLines)
{
  for (const std::uint64_t seed : {1u, 2u, 3u, 4u, 5u}) {
    const std::size_t n = 40000;
    const double h = spacingOf (n);
    const CreaseSkeleton sk = bordersOf (makeHoledSheet (n, seed), h);
    std::set<int> components (sk.components.begin (), sk.components.end ());
    ASSERT_EQ (components.size (), 2u) << "seed " << seed;
    // Every vertex is of kind 0 and has two neighbours (both lines are closed loops), and
    // lies in the band of boundary points: within 0.45 r = 1.4 spacings of a straight
    // border (a point at distance d has a gap of 2 acos(d / r), above 126° for d < 0.45 r),
    // farther only near the corners, where two borders widen the gap. So the median
    // distance is below half that and the 95th percentile within it.
    std::array<double, 2> length{0.0, 0.0};
    std::array<int, 2> on{0, 0};
    std::vector<double> distance;
    for (std::size_t i = 0; i < sk.size (); ++i) {
      const double d_outer = outerDistance (sk.positions[i]), d_hole = holeDistance (sk.positions[i]);
      distance.push_back (std::min (d_outer, d_hole));
      EXPECT_EQ (sk.kinds[i], 0);
      EXPECT_EQ (sk.neighbours[i].size (), 2u) << "seed " << seed << " vertex " << i;
      ++on[d_outer < d_hole ? 0 : 1];
      for (const int j : sk.neighbours[i])
        if (j > static_cast<int> (i))
          length[d_outer < d_hole ? 0 : 1] += (sk.positions[j] - sk.positions[i]).norm ();
    }
    std::sort (distance.begin (), distance.end ());
    EXPECT_LE (distance[distance.size () / 2], 0.7 * h) << "seed " << seed;
    EXPECT_LE (distance[distance.size () * 95 / 100], 1.4 * h) << "seed " << seed;
    // Lengths within 5 % of the perimeters (16 and 6), and the vertices about one step
    // (half the radius) apart.
    EXPECT_NEAR (length[0], 4.0 * kSide, 0.05 * 4.0 * kSide) << "seed " << seed;
    EXPECT_NEAR (length[1], 4.0 * (kHole1 - kHole0), 0.05 * 4.0 * (kHole1 - kHole0)) << "seed " << seed;
    EXPECT_NEAR (length[1] / on[1], 0.5 * 3.1 * h, 0.5 * 3.1 * h * 0.4) << "seed " << seed;
  }
}

TEST (BoundaryLines, ClosedSurfaceHasNoBorder)
{
  const auto cube = pcl_subsym::test::makeRandomCube (2.0, 60000, 7);
  EXPECT_EQ (bordersOf (cube, std::sqrt (24.0 / 60000.0)).size (), 0u);
}

TEST (BoundaryLines, HoleBecomesASquareOfFourBorderEdgesInTheGraph)
{
  const std::size_t n = 40000;
  const double h = spacingOf (n);
  CreaseSkeleton::Ptr sk (new CreaseSkeleton (bordersOf (makeHoledSheet (n, 11), h)));
  ASSERT_FALSE (sk->empty ());
  sk->radius = static_cast<float> (2.1 * h);
  pcl_subsym::FeatureGraphExtraction extraction;
  extraction.setInputSkeleton (sk);
  extraction.setResolution (static_cast<float> (3.1 * h));
  pcl_subsym::FeatureGraph graph;
  ASSERT_TRUE (extraction.compute (graph));
  // Two squares: 8 corner nodes of degree 2, 8 edges of kind 0 and zero curvature,
  // each a side: the hole's 1.5 long, the sheet's 4.
  ASSERT_EQ (graph.nodes.size (), 8u);
  ASSERT_EQ (graph.edges.size (), 8u);
  int hole_sides = 0;
  for (const auto& e : graph.edges) {
    EXPECT_EQ (e.kind, 0);
    EXPECT_EQ (e.curvature, 0.0f);
    const bool hole =
        holeDistance (e.polyline[e.polyline.size () / 2]) < outerDistance (e.polyline[e.polyline.size () / 2]);
    hole_sides += hole;
    EXPECT_NEAR (e.length, hole ? kHole1 - kHole0 : kSide, 4.0 * h);
  }
  EXPECT_EQ (hole_sides, 4);
  for (const auto& node : graph.nodes) {
    EXPECT_EQ (node.degree, 2);
    EXPECT_LE (std::min (outerDistance (node.position), holeDistance (node.position)), 2.0 * h);
  }
}

/** A step seen by a scanner above and to the right of it, the way a scan-line station
  * sees a window's reveal: the wall z = 0 for x in [0, 2], the glass z = -kStepDepth for
  * x in [2 + kShadow, 4], y in [0, 2] for both; the step's face at x = 2 and the glass'
  * strip x in (2, 2 + kShadow) were hidden from the scanner, and returned nothing.
  * Normals +z (towards the scanner). */
constexpr double kStepDepth = 0.06, kShadow = 0.06, kStepEdge = 2.0, kFar = 4.0, kDepth = 2.0;

ShapeCloud::Ptr
makeShadowedStep (std::size_t n, std::uint64_t seed)
{
  return (sampleSheet (n, seed, kFar, kDepth, [] (double x, double) {
    if (x > kStepEdge && x < kStepEdge + kShadow)
      return std::numeric_limits<double>::quiet_NaN ();
    return x < kStepEdge ? 0.0 : -kStepDepth;
  }));
}

TEST (BoundaryLines, ShadowedStepGivesAnOccludingEdgeAndAShadowEdge)
{
  for (const std::uint64_t seed : {1u, 2u, 3u}) {
    const std::size_t n = 20000;
    const double h = std::sqrt ((kFar - kShadow) * kDepth / static_cast<double> (n));
    const auto cloud = makeShadowedStep (n, seed);
    Lines lines;
    lines.setInputCloud (cloud);
    lines.setInputNormals (cloud);
    lines.setRadiusSearch (static_cast<float> (3.1 * h));
    lines.setClassifySides (true);
    CreaseSkeleton sk;
    ASSERT_TRUE (lines.extract (sk));
    // Per boundary point, its side: away from the sheet's outer border (more than a
    // radius in), the wall's edge is occluding (the glass across lies behind) and the
    // glass' edge a shadow (the wall across lies in front); the outer border is open.
    const auto& flags = lines.getBoundaryFlags ();
    const auto& sides = lines.getBoundarySides ();
    ASSERT_EQ (sides.size (), cloud->size ());
    std::array<std::array<int, 3>, 3> count{}; // [wall edge, glass edge, outer][side + 1]
    const double inner = 3.1 * h;
    for (std::size_t i = 0; i < cloud->size (); ++i) {
      if (!flags[i])
        continue;
      const auto& p = (*cloud)[i];
      const double outer = std::min ({double (p.x), double (p.y), kFar - p.x, kDepth - p.y});
      int where = 2;
      if (p.y > inner && p.y < kDepth - inner && std::abs (p.x - kStepEdge) < 2.0 * h)
        where = 0;
      else if (p.y > inner && p.y < kDepth - inner && std::abs (p.x - kStepEdge - kShadow) < 2.0 * h)
        where = 1;
      else if (outer > 2.0 * h)
        continue;
      else if (p.y < inner || p.y > kDepth - inner)
        continue; // the corners see both
      ++count[where][sides[i] + 1];
    }
    const auto fraction = [&count] (int where, int side) {
      const int total = count[where][0] + count[where][1] + count[where][2];
      return total ? static_cast<double> (count[where][side + 1]) / total : 0.0;
    };
    EXPECT_GE (count[0][2], 20) << "seed " << seed;
    EXPECT_GE (fraction (0, pcl_subsym::kOccludingEdge), 0.95) << "seed " << seed;
    EXPECT_GE (fraction (1, pcl_subsym::kShadowEdge), 0.95) << "seed " << seed;
    EXPECT_GE (fraction (2, pcl_subsym::kOpenBorder), 0.95) << "seed " << seed;

    // The lines: the wall's edge as one ridge (kind +1) along x = 2, the shadow's edge
    // dropped, the outer border kept as kind 0, or dropped without open borders.
    for (const bool keep_open : {true, false}) {
      lines.setKeepOpenBorders (keep_open);
      ASSERT_TRUE (lines.extract (sk));
      std::set<int> ridges, borders;
      double ridge_length = 0.0;
      std::vector<double> off_edge;
      const double r = 3.1 * h;
      for (std::size_t i = 0; i < sk.size (); ++i) {
        const Eigen::Vector3f& p = sk.positions[i];
        // Within 7 vertices (3.5 half-radius steps) of a corner the filter may carry a
        // line's side round it.
        const bool inside = p.y () > 2.0 * r && p.y () < kDepth - 2.0 * r;
        if (inside)
          EXPECT_GT (std::abs (p.x () - kStepEdge - kShadow), 2.0 * h) << "a shadow-edge vertex at " << p.transpose ();
        if (sk.kinds[i] == 1) {
          ridges.insert (sk.components[i]);
          if (inside)
            off_edge.push_back (std::abs (p.x () - kStepEdge));
          for (const int j : sk.neighbours[i])
            if (j > static_cast<int> (i))
              ridge_length += (sk.positions[j] - p).norm ();
        }
        else {
          EXPECT_EQ (sk.kinds[i], 0);
          borders.insert (sk.components[i]);
        }
      }
      EXPECT_EQ (ridges.size (), 1u) << "seed " << seed;
      // On the edge as the border lines are on theirs (the walk may step onto a gap of
      // the random sampling next to it).
      ASSERT_FALSE (off_edge.empty ());
      std::sort (off_edge.begin (), off_edge.end ());
      EXPECT_LE (off_edge[off_edge.size () / 2], 0.7 * h) << "seed " << seed;
      EXPECT_LE (off_edge[off_edge.size () * 9 / 10], 1.4 * h) << "seed " << seed;
      EXPECT_NEAR (ridge_length, kDepth, 0.1 * kDepth) << "seed " << seed;
      EXPECT_EQ (borders.empty (), !keep_open) << "seed " << seed;
    }
  }
}

TEST (BoundaryLines, BadInputFailsWithAnEmptyResult)
{
  pcl::console::setVerbosityLevel (pcl::console::L_ALWAYS);
  const auto cloud = makeHoledSheet (2000, 1);
  CreaseSkeleton sk;
  sk.indices.push_back (0);
  Lines none;
  EXPECT_FALSE (none.extract (sk)); // no input
  EXPECT_TRUE (sk.empty ());
  Lines no_normals;
  no_normals.setInputCloud (cloud);
  no_normals.setRadiusSearch (0.3f);
  EXPECT_FALSE (no_normals.extract (sk));
  ShapeCloud::Ptr fewer (new ShapeCloud (*cloud));
  fewer->resize (10);
  no_normals.setInputNormals (fewer);
  EXPECT_FALSE (no_normals.extract (sk));
  Lines no_radius;
  no_radius.setInputCloud (cloud);
  no_radius.setInputNormals (cloud);
  EXPECT_FALSE (no_radius.extract (sk));
  EXPECT_TRUE (sk.empty ());
  pcl::console::setVerbosityLevel (pcl::console::L_INFO);
}

TEST (BoundaryLines, MergeSkeletonsOffsetsTheSecondOnesIds)
{
  CreaseSkeleton a, b;
  for (int i = 0; i < 3; ++i) {
    a.indices.push_back (i);
    a.positions.emplace_back (static_cast<float> (i), 0.0f, 0.0f);
    a.centres.emplace_back (static_cast<float> (i), 0.5f, 0.0f);
    a.kinds.push_back (1);
    a.kmax.push_back (2.0f);
    a.components.push_back (0);
    b.indices.push_back (10 + i);
    b.positions.emplace_back (static_cast<float> (i), 1.0f, 0.0f);
    b.kinds.push_back (0);
    b.kmax.push_back (0.0f);
    b.components.push_back (0);
  }
  a.neighbours = {{1}, {0, 2}, {1}};
  b.neighbours = {{1, 2}, {0, 2}, {1, 0}};
  a.radius = 0.5f;
  b.radius = 0.7f;
  const CreaseSkeleton m = pcl_subsym::mergeSkeletons (a, b);
  ASSERT_EQ (m.size (), 6u);
  EXPECT_EQ (m.indices, (std::vector<int>{0, 1, 2, 10, 11, 12}));
  EXPECT_EQ (m.kinds, (std::vector<int>{1, 1, 1, 0, 0, 0}));
  EXPECT_EQ (m.components, (std::vector<int>{0, 0, 0, 1, 1, 1}));
  EXPECT_EQ (m.neighbours[3], (std::vector<int>{4, 5}));
  EXPECT_EQ (m.neighbours[5], (std::vector<int>{4, 3}));
  ASSERT_EQ (m.centres.size (), 6u); // b's positions stand in for its centres
  EXPECT_EQ (m.centres[1], a.centres[1]);
  EXPECT_EQ (m.centres[4], b.positions[1]);
  EXPECT_EQ (m.radius, 0.5f);
}

} // namespace

TEST (BoundaryLines, SectorShortcutNeverHidesABoundaryPoint)
{
  // The early exit of the boundary test (every one of m equal sectors holds a neighbour)
  // must agree with PCL's test wherever it answers: on random neighbourhoods, many with a
  // gap just around the threshold, it may only say "not a boundary" where
  // pcl::BoundaryEstimation::isBoundaryPoint says so too, at every threshold the
  // parameters allow.
  pcl_subsym::test::Rng rng (7);
  pcl::BoundaryEstimation<pcl::PointNormal, pcl::PointNormal, pcl::Boundary> pcl_test;
  for (const double threshold_deg : {60.0, 90.0, 120.5, 126.0, 150.0, 179.0}) {
    SCOPED_TRACE (threshold_deg);
    const float angle = static_cast<float> (threshold_deg * M_PI / 180.0);
    const int sectors = static_cast<int> (std::ceil (4.0 * M_PI / (angle - M_PI / 180.0)));
    const std::vector<float> starts = pcl_subsym::detail::diamondSectors (sectors);
    int shortcuts = 0, interior = 0;
    for (int trial = 0; trial < 20000; ++trial) {
      pcl::PointCloud<pcl::PointNormal> cloud;
      pcl::PointNormal q;
      q.getVector3fMap () = Eigen::Vector3f (0.3f, -0.2f, 0.1f);
      const Eigen::Vector3f normal = (pcl_subsym::test::randomRotation (rng) * Eigen::Vector3d::UnitZ ()).cast<float> ();
      q.getNormalVector3fMap () = normal;
      cloud.push_back (q);
      const Eigen::Vector3f e1 = normal.unitOrthogonal (), e2 = normal.cross (e1);
      // A gap of random width near the threshold, at a random place; the rest uniform.
      const double gap = (threshold_deg + rng.uniform (-15.0, 15.0)) * M_PI / 180.0;
      const double gap_start = rng.uniform (0.0, 2.0 * M_PI);
      const int n = 3 + static_cast<int> (rng.uniform (0.0, 40.0));
      for (int k = 0; k < n; ++k) {
        const double a = trial % 3 == 0 ? rng.uniform (0.0, 2.0 * M_PI) : gap_start + rng.uniform (gap, 2.0 * M_PI);
        const double r = rng.uniform (0.01, 1.0);
        pcl::PointNormal p = q;
        p.getVector3fMap () = q.getVector3fMap () + static_cast<float> (r * std::cos (a)) * e1 +
                              static_cast<float> (r * std::sin (a)) * e2 +
                              static_cast<float> (rng.uniform (-0.05, 0.05)) * normal;
        cloud.push_back (p);
      }
      pcl::Indices neighbours (cloud.size ());
      std::iota (neighbours.begin (), neighbours.end (), 0);
      Eigen::Vector4f u, v;
      pcl_test.getCoordinateSystemOnPlane (cloud[0], u, v);
      const bool boundary = pcl_test.isBoundaryPoint (cloud, 0, neighbours, u, v, angle);
      interior += !boundary;
      if (pcl_subsym::detail::allSectorsFilled (cloud, cloud[0], neighbours, u, v, starts)) {
        ++shortcuts;
        ASSERT_FALSE (boundary) << "trial " << trial;
      }
    }
    // The shortcut answers for a good share of the interior points.
    EXPECT_GT (shortcuts, interior / 4) << shortcuts << " of " << interior;
  }
}
