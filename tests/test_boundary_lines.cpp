/*
 * pcl_subsym — tests of BoundaryLines (border lines of a scanned surface) and of
 * mergeSkeletons, against exact borders: a randomly sampled square sheet with a square
 * hole, whose two borders are known.
 */
#include <gtest/gtest.h>

#include <analytic_shapes.h>
#include <pcl_subsym/features/boundary_lines.h>
#include <pcl_subsym/features/feature_graph.h>

#include <pcl/console/print.h>

#include <algorithm>
#include <array>
#include <vector>
#include <cmath>
#include <set>

namespace
{

using pcl_subsym::CreaseSkeleton;
using pcl_subsym::test::ShapeCloud;
using Lines = pcl_subsym::BoundaryLines<pcl::PointNormal, pcl::PointNormal>;

constexpr double kSide = 4.0;                // sheet [0, 4]^2 in z = 0
constexpr double kHole0 = 1.0, kHole1 = 2.5; // hole [1, 2.5]^2

/** n points uniform by area on the sheet minus the hole (random sampling), normals +z. */
ShapeCloud::Ptr
makeHoledSheet (std::size_t n, std::uint64_t seed)
{
  ShapeCloud::Ptr cloud (new ShapeCloud);
  pcl_subsym::test::Rng rng (seed);
  while (cloud->size () < n) {
    const double x = kSide * rng.uniform (), y = kSide * rng.uniform ();
    if (x > kHole0 && x < kHole1 && y > kHole0 && y < kHole1)
      continue;
    pcl_subsym::test::addPoint (*cloud, Eigen::Vector3d (x, y, 0.0), Eigen::Vector3d::UnitZ ());
  }
  return (cloud);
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
