/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The region images of the semi-supervised matching (private to src/matching): what the
 * surface inside a match's corners looks like, compared between matches by normalised
 * cross-correlation, and the threshold that splits the matches' correlations.
 */
#pragma once

#include <pcl/search/search.h>
#include <pcl/point_types.h>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <vector>

namespace pcl_subsym
{
namespace detail
{

/** The least-squares plane of a few points: their centroid, the least-variance
  * direction (the plane's normal, unoriented) and the largest-variance one. */
struct PointsPlane
{
  Eigen::Vector3d centroid, normal, major;
};

inline PointsPlane
fitPlane (const std::vector<Eigen::Vector3d>& points)
{
  PointsPlane plane;
  plane.centroid = Eigen::Vector3d::Zero ();
  for (const auto& x : points)
    plane.centroid += x / static_cast<double> (points.size ());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
  for (const auto& x : points)
    cov += (x - plane.centroid) * (x - plane.centroid).transpose ();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (cov);
  plane.normal = eig.eigenvectors ().col (0);
  plane.major = eig.eigenvectors ().col (2);
  return plane;
}

/** The region image of a match: a kRegionGrid² grid (8 × 8) over the box of its corners
  * in the frame of their plane and the first axis (e1_from → e1_to), grown by a quarter
  * of the box on every side; per cell the points' occupancy (count over the image's
  * mean count, at most 3) and their mean height over the corners' plane (over unit; 0
  * where empty). Points farther than unit from the plane are ignored.
  * \return false for fewer than 3 corners, a degenerate frame or an empty box. */
bool
regionImage (const std::vector<Eigen::Vector3d>& corners, const Eigen::Vector3d& e1_from, const Eigen::Vector3d& e1_to,
             const Eigen::Vector3d& reference_normal, double unit, const pcl::PointCloud<pcl::PointNormal>& cloud,
             const pcl::search::Search<pcl::PointNormal>& tree, Eigen::VectorXd& image);

/** Normalised cross-correlation of two region images, each channel (occupancy, height)
  * standardised on its own so both count alike; a constant channel contributes 0. */
double
imageCorrelation (const Eigen::VectorXd& a, const Eigen::VectorXd& b);

/** Otsu's threshold of values in [-1, 1] (64 bins): the split maximising the
  * between-class variance; -1 without values. */
double
otsuThreshold (const std::vector<double>& values);

/** Pattern search for the placement of a match's corners whose region image correlates
  * best with the examples': a shift in the corners' plane and a stretch along its two
  * axes (about the corners' centroid), coarse to fine. The features a match starts from
  * are only as precise as their non-maximum suppression; the region says where the part
  * is. Returns the best correlation; corners are moved in place. */
template <typename Correlation>
inline double
refineCorners (std::vector<Eigen::Vector3d>& corners, const Eigen::Vector3d& reference_normal,
               const Correlation& correlation, double start)
{
  std::vector<int> placed;
  std::vector<Eigen::Vector3d> points;
  for (std::size_t k = 0; k < corners.size (); ++k)
    if (corners[k].allFinite ()) {
      placed.push_back (static_cast<int> (k));
      points.push_back (corners[k]);
    }
  if (placed.size () < 3)
    return start;
  const PointsPlane plane = fitPlane (points);
  const Eigen::Vector3d c = plane.centroid;
  const Eigen::Vector3d n = plane.normal.dot (reference_normal) < 0.0 ? Eigen::Vector3d (-plane.normal) : plane.normal;
  const Eigen::Vector3d e1 = plane.major, e2 = n.cross (e1);
  double ext1 = 0.0, ext2 = 0.0;
  for (const int k : placed) {
    ext1 = std::max (ext1, std::abs ((corners[k] - c).dot (e1)));
    ext2 = std::max (ext2, std::abs ((corners[k] - c).dot (e2)));
  }
  const std::vector<Eigen::Vector3d> original = corners;
  auto place = [&] (const double q[4]) {
    std::vector<Eigen::Vector3d> out = original;
    for (const int k : placed) {
      const Eigen::Vector3d x = original[k] - c;
      out[k] = c + (q[0] * ext1 + std::exp (q[2]) * x.dot (e1)) * e1 +
               (q[1] * ext2 + std::exp (q[3]) * x.dot (e2)) * e2 + x.dot (n) * n;
    }
    return out;
  };
  double q[4] = {0.0, 0.0, 0.0, 0.0};
  double best = start;
  double step[4] = {0.1, 0.1, 0.1, 0.1};
  for (int level = 0; level < 4; ++level) {
    for (int round = 0; round < 6; ++round) {
      bool moved = false;
      for (int d = 0; d < 4; ++d)
        for (const double sign : {1.0, -1.0}) {
          double trial[4] = {q[0], q[1], q[2], q[3]};
          trial[d] += sign * step[d];
          // A correction, not a search: at most a quarter of the extent and ±20 % stretch.
          if (std::abs (trial[d]) > (d < 2 ? 0.25 : 0.2))
            continue;
          const double value = correlation (place (trial));
          if (value > best + 1e-9) {
            best = value;
            std::copy (trial, trial + 4, q);
            moved = true;
          }
        }
      if (!moved)
        break;
    }
    for (double& s : step)
      s *= 0.5;
  }
  corners = place (q);
  return best;
}

} // namespace detail
} // namespace pcl_subsym
