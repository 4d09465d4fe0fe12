/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * InstanceRegionExtraction: the non-template core (axis, hull, prism test, exclusive
 * assignment) and the explicit instantiations for the common point types. Other
 * combinations: include <pcl_subsym/dense/impl/instance_regions.hpp>.
 *
 * The 2D convex hull is our own (Andrew's monotone chain): pcl::ConvexHull goes through
 * qhull and a PointCloud for what is a few dozen outline points.
 */
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/dense/impl/instance_regions.hpp>
#include <pcl_subsym/dense/instance_regions.h>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace pcl_subsym
{
namespace detail
{

namespace
{

/** An outline whose smallest principal variance is below this fraction of the middle
  * one is flat enough for its smallest principal axis to be the axis: exact for any
  * symmetric sampling, where the mean normal at the outline is tilted by whatever lateral
  * normals happen to be nearest to the samples. */
constexpr double kFlatOutlineRatio = 0.5;

double
cross2 (const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b)
{
  return (a.x () - o.x ()) * (b.y () - o.y ()) - (a.y () - o.y ()) * (b.x () - o.x ());
}

double
segmentDistance (const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& q)
{
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm ();
  const double t = len2 > 0.0 ? std::clamp ((q - a).dot (ab) / len2, 0.0, 1.0) : 0.0;
  return (a + t * ab - q).norm ();
}

/** Minimum width of a convex polygon: over its edges, the largest distance of a vertex
  * from the edge's line; the smallest of those (rotating calipers, O(h²) is plenty). */
double
minimumWidth (const std::vector<Eigen::Vector2d>& hull)
{
  double best = std::numeric_limits<double>::infinity ();
  const std::size_t h = hull.size ();
  for (std::size_t i = 0; i < h; ++i) {
    const Eigen::Vector2d& a = hull[i];
    const Eigen::Vector2d& b = hull[(i + 1) % h];
    const double len = (b - a).norm ();
    if (!(len > 0.0))
      continue;
    double far = 0.0;
    for (const auto& p : hull)
      far = std::max (far, std::abs (cross2 (a, b, p)) / len);
    best = std::min (best, far);
  }
  return std::isfinite (best) ? best : 0.0;
}

} // namespace

///////////////////////////////////////////////////////////////////////////////////////////
std::vector<Eigen::Vector2d>
convexHull2D (std::vector<Eigen::Vector2d> points)
{
  std::sort (points.begin (), points.end (), [] (const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x () < b.x () || (a.x () == b.x () && a.y () < b.y ());
  });
  points.erase (std::unique (points.begin (), points.end ()), points.end ());
  if (points.size () < 3)
    return points;
  std::vector<Eigen::Vector2d> hull (2 * points.size ());
  std::size_t k = 0;
  for (const auto& p : points) {
    while (k >= 2 && cross2 (hull[k - 2], hull[k - 1], p) <= 0.0)
      --k;
    hull[k++] = p;
  }
  for (std::size_t i = points.size () - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross2 (hull[k - 2], hull[k - 1], points[i]) <= 0.0)
      --k;
    hull[k++] = points[i];
  }
  hull.resize (k - 1);
  return hull;
}

///////////////////////////////////////////////////////////////////////////////////////////
double
signedDistanceToConvexPolygon (const std::vector<Eigen::Vector2d>& polygon, const Eigen::Vector2d& q)
{
  const std::size_t h = polygon.size ();
  if (h == 0)
    return std::numeric_limits<double>::infinity ();
  if (h == 1)
    return (polygon[0] - q).norm ();
  bool inside = h >= 3;
  double d = std::numeric_limits<double>::infinity ();
  for (std::size_t i = 0; i < h; ++i) {
    const Eigen::Vector2d& a = polygon[i];
    const Eigen::Vector2d& b = polygon[(i + 1) % h];
    if (cross2 (a, b, q) < 0.0)
      inside = false;
    d = std::min (d, segmentDistance (a, b, q));
  }
  return inside ? -d : d;
}

///////////////////////////////////////////////////////////////////////////////////////////
void
extractInstanceRegions (const std::vector<Eigen::Vector3f>& positions, const std::vector<Eigen::Vector3f>& normals,
                        const std::vector<int>& candidates, const std::vector<Eigen::Matrix3Xd>& outlines,
                        const InstanceRegionParameters& params, std::vector<pcl::PointIndices>& regions,
                        std::vector<InstanceRegionFrame>& frames)
{
  const int k_count = static_cast<int> (outlines.size ());
  regions.assign (outlines.size (), pcl::PointIndices ());
  frames.assign (outlines.size (), InstanceRegionFrame ());
  if (candidates.empty () || outlines.empty ())
    return;
  const bool have_normals = normals.size () == positions.size ();

  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud (new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize (candidates.size ());
  for (std::size_t i = 0; i < candidates.size (); ++i) {
    const Eigen::Vector3f& p = positions[candidates[i]];
    (*cloud)[i] = pcl::PointXYZ (p.x (), p.y (), p.z ());
  }
  pcl_subsym::KdTree<pcl::PointXYZ> tree;
  tree.setInputCloud (cloud);

  // Per instance: the points of its prism and their signed hull distances.
  std::vector<std::vector<std::pair<int, float>>> hits (outlines.size ());
#ifdef _OPENMP
  const int threads = params.threads > 0 ? params.threads : omp_get_max_threads ();
#else
  const int threads = 1;
#endif
#pragma omp parallel for default(none) shared(positions, normals, candidates, outlines, params, frames, hits, tree,    \
                                              have_normals, k_count) schedule(dynamic, 1) num_threads(threads)
  for (int k = 0; k < k_count; ++k) {
    const Eigen::Matrix3Xd& outline = outlines[k];
    std::vector<Eigen::Vector3d> cols;
    for (Eigen::Index c = 0; c < outline.cols (); ++c)
      if (outline.col (c).allFinite ())
        cols.emplace_back (outline.col (c));
    if (cols.size () < 3)
      continue;
    InstanceRegionFrame& f = frames[k];
    f.centre.setZero ();
    for (const auto& x : cols)
      f.centre += x;
    f.centre /= static_cast<double> (cols.size ());

    // Axis: the mean surface normal at the outline, else the outline's smallest
    // principal axis.
    Eigen::Vector3d mean_normal = Eigen::Vector3d::Zero ();
    int counted = 0;
    if (have_normals) {
      pcl::Indices nn (1);
      std::vector<float> d2 (1);
      for (const auto& x : cols) {
        if (tree.nearestKSearch (
                pcl::PointXYZ (static_cast<float> (x.x ()), static_cast<float> (x.y ()), static_cast<float> (x.z ())),
                1, nn, d2) < 1)
          continue;
        const Eigen::Vector3f& nrm = normals[candidates[nn[0]]];
        if (!nrm.allFinite ())
          continue;
        mean_normal += nrm.cast<double> ();
        ++counted;
      }
      if (counted > 0)
        mean_normal /= counted;
    }
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
    for (const auto& x : cols)
      cov += (x - f.centre) * (x - f.centre).transpose ();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (cov);
    const bool is_flat = eig.eigenvalues ()[0] < kFlatOutlineRatio * eig.eigenvalues ()[1];
    if (is_flat || !(mean_normal.norm () >= params.min_axis_agreement && mean_normal.norm () > 0.0)) {
      f.axis = eig.eigenvectors ().col (0);
      if (f.axis.dot (mean_normal) < 0.0)
        f.axis = -f.axis;
    }
    else
      f.axis = mean_normal.normalized ();
    f.u = f.axis.unitOrthogonal ();
    f.v = f.axis.cross (f.u);

    std::vector<Eigen::Vector2d> flat;
    flat.reserve (cols.size ());
    double rmax = 0.0, dabs = 0.0;
    f.depth_min = std::numeric_limits<double>::infinity ();
    f.depth_max = -std::numeric_limits<double>::infinity ();
    for (const auto& x : cols) {
      const Eigen::Vector3d r = x - f.centre;
      flat.emplace_back (r.dot (f.u), r.dot (f.v));
      const double t = r.dot (f.axis);
      f.depth_min = std::min (f.depth_min, t);
      f.depth_max = std::max (f.depth_max, t);
      rmax = std::max (rmax, flat.back ().norm ());
      dabs = std::max (dabs, std::abs (t));
    }
    f.hull = convexHull2D (flat);
    f.min_width = f.hull.size () >= 3 ? minimumWidth (f.hull) : 0.0;
    if (f.hull.size () < 3 || !(f.min_width > 0.0))
      continue;
    f.valid = true;
    f.depth_extension = std::max (static_cast<double> (params.margin), params.depth_extension_fraction * f.min_width);

    const double reach_plane = rmax + params.margin, reach_depth = dabs + f.depth_extension;
    const float radius = static_cast<float> (std::sqrt (reach_plane * reach_plane + reach_depth * reach_depth));
    pcl::Indices nn;
    std::vector<float> d2;
    tree.radiusSearch (pcl::PointXYZ (static_cast<float> (f.centre.x ()), static_cast<float> (f.centre.y ()),
                                      static_cast<float> (f.centre.z ())),
                       radius, nn, d2);
    for (const auto j : nn) {
      const Eigen::Vector3d r = positions[candidates[j]].cast<double> () - f.centre;
      const double t = r.dot (f.axis);
      if (t < f.depth_min - f.depth_extension || t > f.depth_max + f.depth_extension)
        continue;
      const double s = signedDistanceToConvexPolygon (f.hull, Eigen::Vector2d (r.dot (f.u), r.dot (f.v)));
      if (s <= params.margin)
        hits[k].emplace_back (candidates[j], static_cast<float> (s));
    }
  }

  // Exclusive assignment: deepest inside wins, ties to the lower instance index.
  const std::size_t n = positions.size ();
  std::vector<int> owner (n, -1);
  std::vector<float> best (n, std::numeric_limits<float>::infinity ());
  for (int k = 0; k < k_count; ++k)
    for (const auto& h : hits[k])
      if (h.second < best[h.first]) {
        best[h.first] = h.second;
        owner[h.first] = k;
      }
  for (const int idx : candidates)
    if (owner[idx] >= 0)
      regions[owner[idx]].indices.push_back (idx);
}

} // namespace detail

bool
InstanceRegionFrame::contains (const Eigen::Vector3d& q, double margin) const
{
  if (!valid)
    return false;
  const Eigen::Vector3d r = q - centre;
  const double t = r.dot (axis);
  if (t < depth_min - depth_extension || t > depth_max + depth_extension)
    return false;
  return detail::signedDistanceToConvexPolygon (hull, Eigen::Vector2d (r.dot (u), r.dot (v))) <= margin;
}

} // namespace pcl_subsym

#ifndef PCL_NO_PRECOMPILE
#include <pcl/point_types.h>
PCL_SUBSYM_INSTANTIATE_InstanceRegionExtraction (pcl::PointNormal, pcl::PointNormal)
    PCL_SUBSYM_INSTANTIATE_InstanceRegionExtraction (pcl::PointXYZ, pcl::PointNormal)
        PCL_SUBSYM_INSTANTIATE_InstanceRegionExtraction (pcl::PointXYZ, pcl::Normal)
            PCL_SUBSYM_INSTANTIATE_InstanceRegionExtraction (pcl::PointXYZRGBNormal, pcl::PointXYZRGBNormal)
                PCL_SUBSYM_INSTANTIATE_InstanceRegionExtraction (pcl::PointXYZINormal, pcl::PointXYZINormal)
#endif // PCL_NO_PRECOMPILE
