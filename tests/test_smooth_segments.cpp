/*
 * Smooth pieces between crease points, the host and the objects on it, against exact
 * answers on randomly sampled planes whose crease bands are laid out by hand: which
 * points lie on which side of a band is known by construction.
 */
#include <gtest/gtest.h>

#include <pcl_subsym/dense/smooth_segments.h>

#include "analytic_shapes.h"

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <set>
#include <vector>

using namespace pcl_subsym;

namespace
{

using test::addPoint;

/** i.i.d. uniform points on [x0, x1] × [y0, y1] at height z, normal +z. */
void
samplePlane (pcl::PointCloud<pcl::PointNormal>& c, std::mt19937& rng, int n, double x0, double x1, double y0,
             double y1, double z = 0.0)
{
  std::uniform_real_distribution<double> ux (x0, x1), uy (y0, y1);
  for (int i = 0; i < n; ++i)
    addPoint (c, Eigen::Vector3d (ux (rng), uy (rng), z), Eigen::Vector3d::UnitZ ());
}

/** Distance of (x, y) to the outline of the square [a, b]², negative inside. */
double
signedSquareDistance (double x, double y, double a, double b)
{
  const double dx = std::max (a - x, x - b), dy = std::max (a - y, y - b);
  if (dx <= 0.0 && dy <= 0.0)
    return std::max (dx, dy);
  return std::hypot (std::max (dx, 0.0), std::max (dy, 0.0));
}

constexpr double kBand = 0.15; // half-width of a hand-made crease band

SmoothSegmentParameters
settings (double spacing)
{
  SmoothSegmentParameters p;
  p.radius = 2.0 * spacing;
  p.max_angle_deg = 25.0;
  p.barrier_curvature = 1.0f;
  p.attach_radius = 3.0 * kBand;
  return p;
}

} // namespace

TEST (SmoothSegments, ACreaseRingCutsThePlaneIntoInsideAndOutside)
{
  std::mt19937 rng (7);
  pcl::PointCloud<pcl::PointNormal> c;
  samplePlane (c, rng, 40000, 0.0, 10.0, 0.0, 10.0);
  std::vector<float> kmax (c.size ());
  std::vector<double> d (c.size ());
  for (std::size_t i = 0; i < c.size (); ++i) {
    d[i] = signedSquareDistance (c[i].x, c[i].y, 3.0, 7.0);
    kmax[i] = std::abs (d[i]) < kBand ? 10.0f : 0.0f;
  }
  int n = 0;
  const auto label = segmentSmoothPieces (c, kmax, settings (0.05), n);
  ASSERT_EQ (n, 2);
  int inside = -1, outside = -1;
  for (std::size_t i = 0; i < c.size (); ++i) {
    if (d[i] <= -kBand)
      inside = inside < 0 ? label[i] : inside;
    if (d[i] >= kBand)
      outside = outside < 0 ? label[i] : outside;
  }
  ASSERT_GE (inside, 0);
  ASSERT_GE (outside, 0);
  EXPECT_NE (inside, outside);
  for (std::size_t i = 0; i < c.size (); ++i) {
    // Core points on their side; crease points on the side of the nearest core point,
    // which is their own side once they are clearly off the band's middle line.
    if (d[i] <= -kBand || (d[i] < -0.06))
      EXPECT_EQ (label[i], inside) << i << " at " << d[i];
    else if (d[i] >= kBand || d[i] > 0.06)
      EXPECT_EQ (label[i], outside) << i << " at " << d[i];
    else
      EXPECT_TRUE (label[i] == inside || label[i] == outside);
  }
}

TEST (SmoothSegments, AFoldWithoutCreasePointsSplitsByTheNormals)
{
  // An L: the floor z = 0 (x < 0, normal +z) and a wall x = 0 (z > 0, normal −x) meet at
  // a right angle; no crease point marks the fold, the normals alone separate them.
  std::mt19937 rng (3);
  std::uniform_real_distribution<double> u (0.0, 4.0);
  pcl::PointCloud<pcl::PointNormal> c;
  for (int i = 0; i < 8000; ++i)
    addPoint (c, Eigen::Vector3d (-u (rng), u (rng), 0.0), Eigen::Vector3d::UnitZ ());
  for (int i = 0; i < 8000; ++i)
    addPoint (c, Eigen::Vector3d (0.0, u (rng), u (rng)), -Eigen::Vector3d::UnitX ());
  const std::vector<float> kmax (c.size (), 0.0f);
  int n = 0;
  const auto label = segmentSmoothPieces (c, kmax, settings (0.045), n);
  ASSERT_EQ (n, 2);
  for (std::size_t i = 0; i < c.size (); ++i)
    EXPECT_EQ (label[i], i < 8000 ? label[0] : label[8000]);
  EXPECT_NE (label[0], label[8000]);
}

TEST (SmoothSegments, PiecesMeetingAlongABarAreOneObjectAndTheHostKeepsObjectsApart)
{
  // A wall (host) with two squares, each ringed by a crease band and cut in two by a
  // crease band along its middle (a window's bar): pieces wall, A1, A2, B1, B2.
  std::mt19937 rng (11);
  pcl::PointCloud<pcl::PointNormal> c;
  samplePlane (c, rng, 80000, 0.0, 20.0, 0.0, 10.0);
  std::vector<float> kmax (c.size ());
  std::vector<char> crease (c.size ());
  for (std::size_t i = 0; i < c.size (); ++i) {
    const double x = c[i].x, y = c[i].y;
    // The squares [3, 7] × [3, 7] and [13, 17] × [3, 7], their rings and their bars.
    bool band = false;
    for (const double a : {3.0, 13.0}) {
      const double dx = std::max (a - x, x - (a + 4.0)), dy = std::max (3.0 - y, y - 7.0);
      const double ring = (dx <= 0.0 && dy <= 0.0) ? std::max (dx, dy)
                                                   : std::hypot (std::max (dx, 0.0), std::max (dy, 0.0));
      band = band || std::abs (ring) < kBand || (ring < 0.0 && std::abs (x - (a + 2.0)) < kBand);
    }
    kmax[i] = band ? 10.0f : 0.0f;
    crease[i] = band;
  }
  int n = 0;
  const auto label = segmentSmoothPieces (c, kmax, settings (0.05), n);
  ASSERT_EQ (n, 5);
  auto pieceAt = [&] (double x, double y) {
    std::size_t best = 0;
    double best_d = 1e9;
    for (std::size_t i = 0; i < c.size (); ++i) {
      const double dd = std::hypot (c[i].x - x, c[i].y - y);
      if (dd < best_d) {
        best_d = dd;
        best = i;
      }
    }
    return label[best];
  };
  const int wall = pieceAt (10.0, 9.0), a1 = pieceAt (4.0, 5.0), a2 = pieceAt (6.0, 5.0), b1 = pieceAt (14.0, 5.0),
            b2 = pieceAt (16.0, 5.0);
  EXPECT_EQ (std::set<int> ({wall, a1, a2, b1, b2}).size (), 5u);

  std::vector<int> sizes (n, 0);
  for (const int l : label)
    if (l >= 0)
      ++sizes[l];
  std::vector<char> host (n, 0);
  for (int p = 0; p < n; ++p)
    host[p] = sizes[p] >= 0.05 * static_cast<double> (c.size ());
  EXPECT_TRUE (host[wall]);
  EXPECT_FALSE (host[a1] || host[a2] || host[b1] || host[b2]);

  const auto object = linkPiecesIntoObjects (c, label, crease, host, 0.4, 0.4);
  EXPECT_EQ (object[wall], -1);
  EXPECT_EQ (object[a1], object[a2]);
  EXPECT_EQ (object[b1], object[b2]);
  EXPECT_NE (object[a1], object[b1]);
  EXPECT_EQ (object[a1], std::min (a1, a2)); // an object is named by its smallest piece
  // With the host seen from every crease point (a host radius across the squares) no
  // crease point links anything.
  const auto apart = linkPiecesIntoObjects (c, label, crease, host, 0.4, 5.0);
  EXPECT_NE (apart[a1], apart[a2]);
}

TEST (SmoothSegments, AStripOfWallCutOffByCreaseBandsIsHostAndARecessIsNot)
{
  std::mt19937 rng (5);
  pcl::PointCloud<pcl::PointNormal> c;
  // A wall z = 0 over [0, 10]², less a hole [3, 5]² whose glass lies 0.5 behind it.
  std::uniform_real_distribution<double> u (0.0, 10.0);
  while (c.size () < 40000) {
    const double x = u (rng), y = u (rng);
    if (!(x > 3.0 && x < 5.0 && y > 3.0 && y < 5.0))
      addPoint (c, Eigen::Vector3d (x, y, 0.0), Eigen::Vector3d::UnitZ ());
  }
  const std::size_t wall_points = c.size ();
  samplePlane (c, rng, 1600, 3.0, 5.0, 3.0, 5.0, -0.5);
  // Two crease bands at x = 7 and x = 8 cut the strip 7 < x < 8 off the wall.
  std::vector<float> kmax (c.size (), 0.0f);
  std::vector<char> crease (c.size (), 0);
  for (std::size_t i = 0; i < wall_points; ++i)
    if (std::abs (c[i].x - 7.0) < kBand || std::abs (c[i].x - 8.0) < kBand) {
      kmax[i] = 10.0f;
      crease[i] = 1;
    }
  int n = 0;
  const auto label = segmentSmoothPieces (c, kmax, settings (0.05), n);
  std::vector<int> sizes (n, 0);
  for (const int l : label)
    if (l >= 0)
      ++sizes[l];
  int strip = -1, glass = label[wall_points], right = -1;
  for (std::size_t i = 0; i < wall_points; ++i) {
    if (c[i].x > 7.3 && c[i].x < 7.7)
      strip = label[i];
    if (c[i].x > 8.3)
      right = label[i];
  }
  ASSERT_GE (strip, 0);
  ASSERT_GE (glass, 0);
  ASSERT_GE (right, 0);
  std::vector<char> host (n, 0);
  const int largest = static_cast<int> (std::max_element (sizes.begin (), sizes.end ()) - sizes.begin ());
  host[largest] = 1;
  EXPECT_FALSE (host[strip]);
  const int added = extendHost (c, label, crease, host, 0.1, 25.0);
  EXPECT_TRUE (host[strip]);
  EXPECT_TRUE (host[right]);
  EXPECT_FALSE (host[glass]);
  EXPECT_EQ (added, n - 2); // every piece but the largest and the glass
}

TEST (SmoothSegments, APieceIsTakenWhenEnoughOfItLiesInTheRegion)
{
  const std::vector<int> pieces = {0, 0, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1, -1, 2};
  const std::vector<int> sizes = {4, 8, 1};
  // All of piece 0, 3 of the 8 points of piece 1, the unlabelled point, piece 2.
  const std::vector<int> region = {0, 1, 2, 3, 4, 5, 6, 12, 13};
  EXPECT_EQ (piecesTakenBy (region, pieces, sizes, 0.5), (std::vector<int>{0, 2}));
  EXPECT_EQ (piecesTakenBy (region, pieces, sizes, 0.375), (std::vector<int>{0, 1, 2}));
  EXPECT_TRUE (piecesTakenBy ({}, pieces, sizes, 0.5).empty ());
}
