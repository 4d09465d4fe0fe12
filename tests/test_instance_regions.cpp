/*
 * InstanceRegionExtraction (stage 8, cutting out each instance's dense points) against
 * exact answers: a wall with square recesses whose points are known by construction, a
 * bump whose creases run only around its foot, and the 2D hull helpers.
 */
#include <gtest/gtest.h>

#include <pcl_subsym/dense/instance_regions.h>
#include <pcl_subsym/pipeline/pipeline.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cmath>
#include <set>
#include <vector>

using namespace pcl_subsym;

namespace
{

struct RecessWall
{
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud{new pcl::PointCloud<pcl::PointNormal>};
  /** Per recess, the indices of its side-wall and bottom points. */
  std::vector<std::set<int>> recess_points;
  std::vector<Eigen::Matrix3Xd> outlines;
};

void
add (pcl::PointCloud<pcl::PointNormal>& c, double x, double y, double z, double nx, double ny, double nz)
{
  pcl::PointNormal p;
  p.x = static_cast<float> (x);
  p.y = static_cast<float> (y);
  p.z = static_cast<float> (z);
  p.normal_x = static_cast<float> (nx);
  p.normal_y = static_cast<float> (ny);
  p.normal_z = static_cast<float> (nz);
  p.curvature = 0.0f;
  c.push_back (p);
}

/** A wall z = 0 over [0, 10]² sampled on the offset grid 0.05 + 0.1·k, with square
  * recesses [x0, x0 + 2] × [2, 4] of depth 0.5 (side walls and bottom sampled at 0.1,
  * offset so no wall point lies on a recess's outline). Outlines: the rim (z = 0) and the
  * bottom edge (z = −0.5) of each recess, 20 samples per side. */
RecessWall
recessWall (const std::vector<double>& x0s)
{
  RecessWall w;
  auto& c = *w.cloud;
  auto inRecess = [&] (double x, double y) {
    for (double x0 : x0s)
      if (x > x0 && x < x0 + 2.0 && y > 2.0 && y < 4.0)
        return true;
    return false;
  };
  for (int i = 0; i < 100; ++i)
    for (int j = 0; j < 100; ++j) {
      const double x = 0.05 + 0.1 * i, y = 0.05 + 0.1 * j;
      if (!inRecess (x, y))
        add (c, x, y, 0.0, 0, 0, 1);
    }
  for (double x0 : x0s) {
    std::set<int> mine;
    auto push = [&] (double x, double y, double z, double nx, double ny, double nz) {
      mine.insert (static_cast<int> (c.size ()));
      add (c, x, y, z, nx, ny, nz);
    };
    for (int i = 0; i < 20; ++i)
      for (int j = 0; j < 20; ++j)
        push (x0 + 0.05 + 0.1 * i, 2.05 + 0.1 * j, -0.5, 0, 0, 1); // bottom
    for (int i = 0; i < 20; ++i)
      for (int k = 0; k < 5; ++k) {
        const double s = 0.05 + 0.1 * i, z = -0.05 - 0.1 * k;
        push (x0 + s, 2.0, z, 0, 1, 0);  // front side, normal into the recess
        push (x0 + s, 4.0, z, 0, -1, 0); // back side
        push (x0, 2.0 + s, z, 1, 0, 0);  // left side
        push (x0 + 2.0, 2.0 + s, z, -1, 0, 0);
      }
    w.recess_points.push_back (mine);
    Eigen::Matrix3Xd outline (3, 160);
    int col = 0;
    for (double z : {0.0, -0.5})
      for (int i = 0; i < 20; ++i) {
        const double s = 0.1 * i;
        outline.col (col++) << x0 + s, 2.0, z;
        outline.col (col++) << x0 + 2.0, 2.0 + s, z;
        outline.col (col++) << x0 + 2.0 - s, 4.0, z;
        outline.col (col++) << x0, 4.0 - s, z;
      }
    w.outlines.push_back (outline);
  }
  c.width = static_cast<std::uint32_t> (c.size ());
  c.height = 1;
  return w;
}

std::set<int>
asSet (const pcl::PointIndices& r)
{
  return std::set<int> (r.indices.begin (), r.indices.end ());
}

/** ext on cloud (its own normals) with the outlines and the margin. */
void
setUp (InstanceRegionExtraction<pcl::PointNormal>& ext, const pcl::PointCloud<pcl::PointNormal>::Ptr& cloud,
       const std::vector<Eigen::Matrix3Xd>& outlines, double margin)
{
  ext.setInputCloud (cloud);
  ext.setInputNormals (cloud);
  ext.setOutlines (outlines);
  ext.setMargin (margin);
}

} // namespace

TEST (InstanceRegions, ConvexHullAndSignedDistance)
{
  std::vector<Eigen::Vector2d> pts = {{0, 0}, {2, 0}, {2, 1}, {0, 1}, {1, 0.5}, {1, 0}, {2, 1}};
  const auto hull = detail::convexHull2D (pts);
  ASSERT_EQ (hull.size (), 4u); // interior, collinear and duplicate points dropped
  double area = 0.0;
  for (std::size_t i = 0; i < hull.size (); ++i) {
    const auto& a = hull[i];
    const auto& b = hull[(i + 1) % hull.size ()];
    area += a.x () * b.y () - a.y () * b.x ();
  }
  EXPECT_DOUBLE_EQ (area / 2.0, 2.0); // counter-clockwise: positive area
  EXPECT_DOUBLE_EQ (detail::signedDistanceToConvexPolygon (hull, {1.0, 0.5}), -0.5);
  EXPECT_DOUBLE_EQ (detail::signedDistanceToConvexPolygon (hull, {1.8, 0.5}), -0.2);
  EXPECT_DOUBLE_EQ (detail::signedDistanceToConvexPolygon (hull, {3.0, 0.5}), 1.0);
  EXPECT_DOUBLE_EQ (detail::signedDistanceToConvexPolygon (hull, {3.0, 2.0}), std::sqrt (2.0));
}

TEST (InstanceRegions, RecessIsExactlyItsPoints)
{
  const RecessWall w = recessWall ({2.0});
  InstanceRegionExtraction<pcl::PointNormal> ext;
  setUp (ext, w.cloud, w.outlines, 0.02); // wall points are 0.05 from the rim: all outside
  std::vector<pcl::PointIndices> regions;
  ext.extract (regions);
  ASSERT_EQ (regions.size (), 1u);
  EXPECT_EQ (asSet (regions[0]), w.recess_points[0]);
  const auto& f = ext.getFrames ()[0];
  EXPECT_TRUE (f.valid);
  EXPECT_NEAR (f.axis.z (), 1.0, 1e-9); // the mean normal at the outline points out
  EXPECT_NEAR (f.min_width, 2.0, 1e-9);
  EXPECT_NEAR (f.depth_max - f.depth_min, 0.5, 1e-9);

  // The prism test of a frame (margin 0.02, depth extension max(0.02, 0.25 × 2) = 0.5).
  EXPECT_TRUE (f.contains ({3.0, 3.0, -0.25}, 0.02));
  EXPECT_TRUE (f.contains ({2.0 + 1e-9, 3.0, 0.0}, 0.0));
  EXPECT_FALSE (f.contains ({1.9, 3.0, 0.0}, 0.02));              // 0.1 outside the hull
  EXPECT_TRUE (f.contains ({1.9, 3.0, 0.0}, 0.2));                // ... within a 0.2 margin
  EXPECT_TRUE (f.contains ({3.0, 3.0, 0.45}, 0.02));              // within the depth extension
  EXPECT_FALSE (f.contains ({3.0, 3.0, 0.55}, 0.02));             // beyond it
  EXPECT_FALSE (InstanceRegionFrame ().contains (f.centre, 1.0)); // invalid frame
}

TEST (InstanceRegions, MarginTakesTheRingOfWallAroundTheRim)
{
  const RecessWall w = recessWall ({2.0});
  InstanceRegionExtraction<pcl::PointNormal> ext;
  setUp (ext, w.cloud, w.outlines, 0.08); // the first ring of wall points (0.05 away; corners 0.0707)
  std::vector<pcl::PointIndices> regions;
  ext.extract (regions);
  ASSERT_EQ (regions.size (), 1u);
  const std::set<int> got = asSet (regions[0]);
  std::size_t ring = 0;
  for (int i : got)
    if (!w.recess_points[0].count (i)) {
      ++ring;
      EXPECT_FLOAT_EQ ((*w.cloud)[i].z, 0.0f);
    }
  for (int i : w.recess_points[0])
    EXPECT_TRUE (got.count (i));
  EXPECT_EQ (ring, 4u * 20u + 4u); // 20 per side plus the 4 diagonal corners
}

TEST (InstanceRegions, NeighboursShareNothingAndThreadsDoNotMatter)
{
  // Two recesses 0.1 apart: their margins overlap on the wall strip between them.
  const RecessWall w = recessWall ({2.0, 4.1});
  std::vector<std::vector<pcl::PointIndices>> runs;
  for (unsigned threads : {1u, 2u}) {
    InstanceRegionExtraction<pcl::PointNormal> ext;
    setUp (ext, w.cloud, w.outlines, 0.2);
    ext.setNumberOfThreads (threads);
    runs.emplace_back ();
    ext.extract (runs.back ());
  }
  ASSERT_EQ (runs[0].size (), 2u);
  for (std::size_t k = 0; k < 2; ++k)
    EXPECT_EQ (runs[0][k].indices, runs[1][k].indices);
  const std::set<int> a = asSet (runs[0][0]), b = asSet (runs[0][1]);
  for (int i : a)
    EXPECT_FALSE (b.count (i));
  for (int k = 0; k < 2; ++k)
    for (int i : w.recess_points[k])
      EXPECT_TRUE ((k == 0 ? a : b).count (i)) << "recess " << k << " point " << i;
  // Each recess's side walls are on its own hull (distance 0) and 0.1 outside the
  // other's: they stay with their own recess, as checked above; the wall strip between
  // (0.05 from both rims) goes to one of them, never to both.
  std::size_t strip = 0;
  for (const auto* r : {&a, &b})
    for (int i : *r)
      strip += std::abs ((*w.cloud)[i].x - 4.05f) < 1e-4f && (*w.cloud)[i].z == 0.0f;
  // y = 2.05 … 3.95 beside the rims, and 1.85, 1.95, 4.05, 4.15 within 0.2 of the rims'
  // corners (0.158 and 0.071 away).
  EXPECT_EQ (strip, 20u + 4u);
}

TEST (InstanceRegions, BumpKeepsItsTopThroughTheDepthExtension)
{
  // A spherical cap of height 0.4 over a disc of radius 1 on a plane; creases only
  // around the foot.
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud (new pcl::PointCloud<pcl::PointNormal>);
  const double R = (1.0 + 0.4 * 0.4) / (2 * 0.4); // sphere radius through the foot and the top
  std::set<int> cap;
  for (int i = 0; i < 60; ++i)
    for (int j = 0; j < 60; ++j) {
      const double x = -2.95 + 0.1 * i, y = -2.95 + 0.1 * j, r2 = x * x + y * y;
      if (r2 < 1.0) {
        const double z = std::sqrt (R * R - r2) - (R - 0.4);
        cap.insert (static_cast<int> (cloud->size ()));
        add (*cloud, x, y, z, x / R, y / R, (z + R - 0.4) / R);
      }
      else
        add (*cloud, x, y, 0.0, 0, 0, 1);
    }
  Eigen::Matrix3Xd foot (3, 64);
  for (int k = 0; k < 64; ++k)
    foot.col (k) << std::cos (k * M_PI / 32), std::sin (k * M_PI / 32), 0.0;
  InstanceRegionExtraction<pcl::PointNormal> ext;
  setUp (ext, cloud, {foot}, 0.01);
  std::vector<pcl::PointIndices> regions;
  ext.extract (regions);
  ASSERT_EQ (regions.size (), 1u);
  // Extension 0.25 × width 2 = 0.5 ≥ the cap's 0.4: the whole cap, and no plane point.
  EXPECT_EQ (asSet (regions[0]), cap);
  ext.setDepthExtensionFraction (0.1); // 0.2: the top 0.2 of the cap is lost
  ext.extract (regions);
  std::size_t kept = 0;
  for (int i : regions[0].indices) {
    EXPECT_LE ((*cloud)[i].z, 0.2f + 1e-6f);
    ++kept;
  }
  EXPECT_LT (kept, cap.size ());
}

TEST (InstanceRegions, AxisFromThePcaWithoutNormals)
{
  const RecessWall w = recessWall ({2.0});
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz (new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : *w.cloud)
    xyz->push_back (pcl::PointXYZ (p.x, p.y, p.z));
  InstanceRegionExtraction<pcl::PointXYZ, pcl::Normal> ext;
  ext.setInputCloud (xyz);
  ext.setOutlines (w.outlines);
  ext.setMargin (0.02);
  std::vector<pcl::PointIndices> regions;
  ext.extract (regions);
  ASSERT_EQ (regions.size (), 1u);
  // The outline's smallest principal axis is z (its extent 0.5 against 2 × 2).
  EXPECT_NEAR (std::abs (ext.getFrames ()[0].axis.z ()), 1.0, 1e-9);
  EXPECT_EQ (asSet (regions[0]), w.recess_points[0]);
}

TEST (InstanceRegions, UnusableOutlinesGiveEmptyRegions)
{
  const RecessWall w = recessWall ({2.0});
  Eigen::Matrix3Xd line (3, 3), nan = Eigen::Matrix3Xd::Constant (3, 5, std::nan (""));
  line << 0, 1, 2, 0, 1, 2, 0, 0, 0; // collinear in any projection along z
  InstanceRegionExtraction<pcl::PointNormal> ext;
  setUp (ext, w.cloud, {line, nan, w.outlines[0]}, 0.02);
  std::vector<pcl::PointIndices> regions;
  ext.extract (regions);
  ASSERT_EQ (regions.size (), 3u);
  EXPECT_TRUE (regions[0].indices.empty ());
  EXPECT_TRUE (regions[1].indices.empty ());
  EXPECT_FALSE (ext.getFrames ()[1].valid);
  EXPECT_EQ (asSet (regions[2]), w.recess_points[0]);
  ext.setMargin (-1.0); // invalid: output cleared
  ext.extract (regions);
  EXPECT_TRUE (regions.empty ());
}

namespace
{

/** A square outline of side a centred at (cx, cy) at height z, 8 samples per side. */
Eigen::Matrix3Xd
squareOutline (double cx, double cy, double z, double a)
{
  Eigen::Matrix3Xd m (3, 32);
  for (int i = 0; i < 8; ++i) {
    const double s = a * i / 8.0 - 0.5 * a, h = 0.5 * a;
    m.col (4 * i) << cx + s, cy - h, z;
    m.col (4 * i + 1) << cx + h, cy + s, z;
    m.col (4 * i + 2) << cx - s, cy + h, z;
    m.col (4 * i + 3) << cx - h, cy - s, z;
  }
  return m;
}

pcl_subsym::DiscreteGroup
groupOf (const std::vector<Eigen::Matrix3Xd>& outlines)
{
  pcl_subsym::DiscreteGroup g;
  for (std::size_t i = 0; i < outlines.size (); ++i) {
    pcl_subsym::DiscreteInstance inst;
    inst.id = static_cast<int> (i);
    inst.samples = outlines[i];
    inst.complete = true;
    g.instances.push_back (inst);
  }
  return g;
}

} // namespace

TEST (InstanceRegions, PipelineDropsAGroupNestedInAnEarlierOne)
{
  // Three recesses (group 0, outlines rim + bottom); inside each, a small square on its
  // bottom (group 1: what is left of each recess once its outline is matched); and three
  // small squares on the open wall (group 2). Group 1 lies inside group 0's instances and
  // is dropped; group 2 is kept, as group 1, labels renumbered.
  const RecessWall w = recessWall ({0.5, 3.5, 6.5});
  pcl_subsym::LoadedCloud input;
  input.cloud = w.cloud;
  pcl_subsym::Features features;
  features.neighbour_radius = 0.04; // region margin 0.5 × 0.04: wall points 0.05 from a rim stay out
  features.curvature_radius = 0.04;
  auto detection = [&] () {
    pcl_subsym::DiscreteDetection d;
    std::vector<Eigen::Matrix3Xd> inner, wall;
    for (const double x0 : {0.5, 3.5, 6.5}) {
      inner.push_back (squareOutline (x0 + 1.0, 3.0, -0.5, 0.6));
      wall.push_back (squareOutline (x0 + 1.0, 7.0, 0.0, 0.6));
    }
    d.groups = {groupOf (w.outlines), groupOf (inner), groupOf (wall)};
    int label = 0;
    for (std::size_t gi = 0; gi < d.groups.size (); ++gi) {
      d.groups[gi].id = static_cast<int> (gi);
      for (auto& inst : d.groups[gi].instances)
        inst.label = ++label;
    }
    return d;
  };
  pcl_subsym::Parameters params;
  params.general.threads = 1;
  // The nested rule alone: snapping the regions to smooth pieces would find the inner
  // squares' pieces taken by the recesses and drop them as duplicates as well.
  params.dense.snap_pieces = false;
  {
    const pcl_subsym::DenseDetection d = pcl_subsym::Pipeline (params).computeDense (input, features, detection ());
    ASSERT_EQ (d.groups.size (), 2u);
    EXPECT_EQ (d.groups_nested, 1);
    EXPECT_NEAR (d.groups[1].instances[0].samples (1, 0), 7.0 - 0.3, 1e-9); // the wall squares
    int label = 0;
    for (std::size_t gi = 0; gi < d.groups.size (); ++gi) {
      EXPECT_EQ (d.groups[gi].id, static_cast<int> (gi));
      for (const auto& inst : d.groups[gi].instances)
        EXPECT_EQ (inst.label, ++label);
    }
    // The recesses keep their points, the bottom squares' too.
    for (std::size_t i = 0; i < 3; ++i)
      EXPECT_EQ (std::set<int> (d.groups[0].instances[i].dense_indices.begin (),
                                d.groups[0].instances[i].dense_indices.end ()),
                 w.recess_points[i]);
  }
  {
    params.dense.drop_nested = false;
    const pcl_subsym::DenseDetection d = pcl_subsym::Pipeline (params).computeDense (input, features, detection ());
    EXPECT_EQ (d.groups.size (), 3u);
    EXPECT_EQ (d.groups_nested, 0);
  }
}
