/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The region images of the semi-supervised matching (see region_image.h).
 */
#include "region_image.h"

#include <limits>
#include <numeric>

namespace pcl_subsym
{
namespace detail
{

/** Region image: cells per side, and the margin around the corners' box (a fraction
  * of its extent: the surroundings tell a whole instance from one shifted by half). */
constexpr int kRegionGrid = 8;
constexpr double kRegionMargin = 0.25;

/** The region image of a match (see region_image.h): a kRegionGrid² grid over the box
  * of its corners in the frame of their plane and the first axis, grown by
  * kRegionMargin of the box on every side; per cell the working points' occupancy
  * (count over the image's mean count, at most 3) and their mean height over the corners' plane
  * (over unit; 0 where empty). corners: the placed corners (missing ones skipped);
  * e1_from/e1_to: the corners whose direction is the frame's first axis. */
bool
regionImage (const std::vector<Eigen::Vector3d>& corners, const Eigen::Vector3d& e1_from, const Eigen::Vector3d& e1_to,
             const Eigen::Vector3d& reference_normal, double unit, const pcl::PointCloud<pcl::PointNormal>& cloud,
             const pcl::search::Search<pcl::PointNormal>& tree, Eigen::VectorXd& image)
{
  if (corners.size () < 3 || !(unit > 0.0))
    return false;
  const PointsPlane plane = fitPlane (corners);
  const Eigen::Vector3d c = plane.centroid;
  Eigen::Vector3d n = plane.normal;
  if (n.dot (reference_normal) < 0.0)
    n = -n;
  Eigen::Vector3d e1 = (e1_to - e1_from) - (e1_to - e1_from).dot (n) * n;
  if (e1.norm () < 1e-12)
    return false;
  e1.normalize ();
  const Eigen::Vector3d e2 = n.cross (e1);
  Eigen::Vector2d lo = Eigen::Vector2d::Constant (std::numeric_limits<double>::infinity ()), hi = -lo;
  for (const auto& x : corners) {
    const Eigen::Vector2d uv ((x - c).dot (e1), (x - c).dot (e2));
    lo = lo.cwiseMin (uv);
    hi = hi.cwiseMax (uv);
  }
  const Eigen::Vector2d extent = hi - lo;
  if (extent.minCoeff () <= 0.0)
    return false;
  lo -= kRegionMargin * extent;
  hi += kRegionMargin * extent;
  const Eigen::Vector2d cell = (hi - lo) / kRegionGrid;
  const int cells = kRegionGrid * kRegionGrid;
  std::vector<double> count (cells, 0.0), height (cells, 0.0);
  pcl::PointNormal q;
  q.x = static_cast<float> (c.x ());
  q.y = static_cast<float> (c.y ());
  q.z = static_cast<float> (c.z ());
  pcl::Indices nn;
  std::vector<float> d2;
  // The ball around c that holds the box (in the plane) and the height range (±unit).
  const double reach_u = std::max (-lo.x (), hi.x ()), reach_v = std::max (-lo.y (), hi.y ());
  tree.radiusSearch (q, static_cast<float> (std::sqrt (reach_u * reach_u + reach_v * reach_v + unit * unit)), nn, d2);
  for (const auto i : nn) {
    const Eigen::Vector3d x = cloud[i].getVector3fMap ().cast<double> () - c;
    const Eigen::Vector2d uv (x.dot (e1), x.dot (e2));
    const double h = x.dot (n);
    if ((uv.array () < lo.array ()).any () || (uv.array () >= hi.array ()).any () || std::abs (h) > unit)
      continue;
    const int cu = std::clamp (static_cast<int> ((uv.x () - lo.x ()) / cell.x ()), 0, kRegionGrid - 1);
    const int cv = std::clamp (static_cast<int> ((uv.y () - lo.y ()) / cell.y ()), 0, kRegionGrid - 1);
    count[cv * kRegionGrid + cu] += 1.0;
    height[cv * kRegionGrid + cu] += h;
  }
  image.resize (2 * cells);
  // Occupancy relative to the image's mean count: the correlation does not care for
  // the scale, and a density estimate does (a noisy surface is thick); capped at 3 so
  // that a doubly sampled crease does not outweigh the rest.
  const double mean_count = std::accumulate (count.begin (), count.end (), 0.0) / cells;
  if (!(mean_count > 0.0))
    return false;
  for (int j = 0; j < cells; ++j) {
    image[j] = std::min (count[j] / mean_count, 3.0);
    image[cells + j] = count[j] > 0.0 ? height[j] / count[j] / unit : 0.0;
  }
  return true;
}

/** Normalised cross-correlation of two region images, each channel (occupancy, height)
  * standardised on its own so both count alike; a constant channel contributes 0. */
double
imageCorrelation (const Eigen::VectorXd& a, const Eigen::VectorXd& b)
{
  const Eigen::Index half = a.size () / 2;
  double sum = 0.0;
  for (int ch = 0; ch < 2; ++ch) {
    Eigen::VectorXd x = a.segment (ch * half, half), y = b.segment (ch * half, half);
    x.array () -= x.mean ();
    y.array () -= y.mean ();
    const double nx = x.norm (), ny = y.norm ();
    if (nx > 1e-12 && ny > 1e-12)
      sum += x.dot (y) / (nx * ny);
  }
  return sum / 2.0;
}

/** Otsu's threshold of values in [-1, 1] (64 bins): the split maximising the
  * between-class variance; -1 without values. */
double
otsuThreshold (const std::vector<double>& values)
{
  constexpr int kBins = 64;
  std::vector<double> hist (kBins, 0.0);
  double total = 0.0;
  for (const double v : values)
    if (std::isfinite (v)) {
      hist[std::clamp (static_cast<int> ((v + 1.0) / 2.0 * kBins), 0, kBins - 1)] += 1.0;
      total += 1.0;
    }
  if (total < 2.0)
    return -1.0;
  double sum = 0.0;
  for (int b = 0; b < kBins; ++b)
    sum += b * hist[b];
  double w0 = 0.0, sum0 = 0.0, best = -1.0;
  int split = 0;
  for (int b = 0; b < kBins - 1; ++b) {
    w0 += hist[b];
    sum0 += b * hist[b];
    const double w1 = total - w0;
    if (w0 <= 0.0 || w1 <= 0.0)
      continue;
    const double m0 = sum0 / w0, m1 = (sum - sum0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) {
      best = between;
      split = b;
    }
  }
  return (split + 1.0) / kBins * 2.0 - 1.0;
}

} // namespace detail
} // namespace pcl_subsym
