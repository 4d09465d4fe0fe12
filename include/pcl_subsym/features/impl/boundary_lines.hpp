/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Template part of BoundaryLines: the boundary test (pcl::BoundaryEstimation) and each
 * boundary point's inward direction; the tracing is detail::traceBoundaries.
 */
#pragma once

#include <pcl_subsym/features/boundary_lines.h>

#include <pcl/features/boundary.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace pcl_subsym
{

namespace detail
{

/** A monotone stand-in for the angle atan2 (y, x), in [0, 4) for [0, 2π): the position on
  * the unit diamond |x| + |y| = 1 (no trigonometric call). NaN for x = y = 0. */
inline float
diamondAngle (float y, float x)
{
  if (y >= 0.0f)
    return (x >= 0.0f ? y / (x + y) : 1.0f - x / (-x + y));
  return (x < 0.0f ? 2.0f - y / (-x - y) : 3.0f + x / (x - y));
}

/** The start of each of m equal sectors of the circle, as diamond angles. */
inline std::vector<float>
diamondSectors (int m)
{
  std::vector<float> starts (static_cast<std::size_t> (m));
  for (int k = 0; k < m; ++k) {
    const double a = 2.0 * M_PI * k / m;
    starts[static_cast<std::size_t> (k)] =
        k == 0 ? 0.0f : diamondAngle (static_cast<float> (std::sin (a)), static_cast<float> (std::cos (a)));
  }
  return (starts);
}

/** True when the neighbours' directions in the plane (u, v), as PCL's boundary test forms
  * them, fill every one of the sectors: then no two consecutive directions are more than
  * two sectors apart, and no angular gap reaches the test's threshold when the sectors
  * are narrow enough (see BoundaryLines::extract). False when in doubt (a neighbour
  * straight along the normal, whose atan2 (0, 0) PCL takes as 0). */
template <typename PointT>
bool
allSectorsFilled (const pcl::PointCloud<PointT>& cloud, const PointT& q, const pcl::Indices& neighbours,
                  const Eigen::Vector4f& u, const Eigen::Vector4f& v, const std::vector<float>& starts)
{
  const std::size_t m = starts.size ();
  std::uint32_t filled = 0;
  const std::uint32_t all = (m >= 32) ? ~0u : ((1u << m) - 1u);
  for (const auto j : neighbours) {
    if (!std::isfinite (cloud[j].x) || !std::isfinite (cloud[j].y) || !std::isfinite (cloud[j].z))
      continue;
    const Eigen::Vector4f delta = cloud[j].getVector4fMap () - q.getVector4fMap ();
    if (delta == Eigen::Vector4f::Zero ())
      continue;
    const float y = v.dot (delta), x = u.dot (delta);
    if (x == 0.0f && y == 0.0f)
      return (false);
    const float d = diamondAngle (y, x);
    std::size_t k = m - 1;
    while (k > 0 && d < starts[k])
      --k;
    filled |= 1u << k;
    if (filled == all)
      return (true);
  }
  return (false);
}

} // namespace detail

template <typename PointT, typename NormalT>
BoundaryLines<PointT, NormalT>::BoundaryLines ()
  : radius_ (0.0f)
  , angle_ (2.2f)
  , step_ (0.0f)
  , min_vertices_ (8)
  , classify_sides_ (false)
  , keep_open_ (true)
  , across_radius_ (0.0f)
  , threads_ (1)
  , name_ ("BoundaryLines")
{}

template <typename PointT, typename NormalT>
bool
BoundaryLines<PointT, NormalT>::extract (CreaseSkeleton& skeleton)
{
  skeleton.clear ();
  boundary_.clear ();
  sides_.clear ();
  if (!initCompute ()) {
    PCL_ERROR ("[pcl_subsym::%s::extract] No input cloud given!\n", name_.c_str ());
    return (false);
  }
  if (!normals_ || normals_->size () != input_->size ()) {
    PCL_ERROR ("[pcl_subsym::%s::extract] The normals must be given, one per input point!\n", name_.c_str ());
    deinitCompute ();
    return (false);
  }
  if (!(radius_ > 0.0f) || !(angle_ > 0.0f)) {
    PCL_ERROR ("[pcl_subsym::%s::extract] The search radius and the angle threshold must be positive!\n",
               name_.c_str ());
    deinitCompute ();
    return (false);
  }
  SearchPtr tree = tree_;
  if (!tree) {
    tree.reset (new pcl::search::KdTree<PointT> (false));
    tree->setInputCloud (input_);
  }

  // Per point, from one radius search: PCL's boundary test (the largest angular gap of
  // the neighbours in the tangent plane, pcl::BoundaryEstimation::isBoundaryPoint), the
  // crease check and, at boundary points, the inward direction (the tangential part of
  // the direction to the neighbours' centroid). Points are independent: the result does
  // not depend on the thread count.
  const std::size_t n = input_->size ();
  std::vector<Eigen::Vector3f> positions (n), normals (n), inward (n, Eigen::Vector3f::Zero ());
  boundary_.assign (n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    positions[i] = (*input_)[i].getVector3fMap ();
    normals[i] = Eigen::Vector3f ((*normals_)[i].normal_x, (*normals_)[i].normal_y, (*normals_)[i].normal_z);
  }
  const float radius = radius_, angle = angle_, off_plane_distance = 0.25f * radius_;
  // A shortcut that changes no result: with every one of m equal sectors around the normal
  // holding a neighbour, no gap between consecutive neighbours reaches two sectors, so a
  // point is no boundary point when two sectors are narrower than the threshold (less a
  // degree for the rounding of either angle). At 126° that is 6 sectors, and most interior
  // points are told from their first few neighbours without PCL's atan2 per neighbour and
  // sort. (Ours: pcl::BoundaryEstimation has no such early exit.)
  const int sectors = static_cast<int> (std::ceil (4.0 * M_PI / std::max (1e-3, angle_ - M_PI / 180.0)));
  const std::vector<float> starts = detail::diamondSectors (std::min (sectors, 32));
  const bool shortcut = sectors <= 32;
  const auto& cloud = *input_;
  const auto& cloud_normals = *normals_;
  const long long count = static_cast<long long> (n);
#pragma omp parallel num_threads(threads_) default(none)                                                               \
    shared(positions, normals, inward, tree, cloud, cloud_normals, count, radius, angle, off_plane_distance, starts,   \
               shortcut)
  {
    pcl::BoundaryEstimation<PointT, NormalT, pcl::Boundary> test;
    pcl::Indices neighbours;
    std::vector<float> distances;
#pragma omp for schedule(dynamic, 512)
    for (long long ii = 0; ii < count; ++ii) {
      const std::size_t i = static_cast<std::size_t> (ii);
      if (!positions[i].allFinite () || !normals[i].allFinite () || !(normals[i].norm () > 0.0f))
        continue;
      if (tree->radiusSearch (cloud[i], radius, neighbours, distances) < 3)
        continue;
      Eigen::Vector4f u, v;
      test.getCoordinateSystemOnPlane (cloud_normals[i], u, v);
      if (shortcut && detail::allSectorsFilled (cloud, cloud[i], neighbours, u, v, starts))
        continue;
      if (!test.isBoundaryPoint (cloud, static_cast<int> (i), neighbours, u, v, angle))
        continue;
      // A sharp crease passes the test too (the other face projects onto the crease
      // line, leaving the gap beyond it empty); it is told apart by neighbours off the
      // tangent plane: more than 1 in 20 (and at least 2) farther than a quarter radius.
      Eigen::Vector3f centroid = Eigen::Vector3f::Zero ();
      std::size_t off_plane = 0;
      for (const auto j : neighbours) {
        const Eigen::Vector3f q = cloud[j].getVector3fMap ();
        centroid += q;
        off_plane += std::abs ((q - positions[i]).dot (normals[i])) > off_plane_distance;
      }
      if (off_plane >= 2 && 20 * off_plane > neighbours.size ())
        continue;
      centroid /= static_cast<float> (neighbours.size ());
      Eigen::Vector3f g = centroid - positions[i];
      g -= g.dot (normals[i]) * normals[i];
      if (!(g.norm () > 0.0f))
        continue;
      inward[i] = g.normalized ();
    }
  }
  for (std::size_t i = 0; i < n; ++i)
    boundary_[i] = inward[i].isZero () ? 0 : 1;

  // 4. Sides: what lies across each boundary point's gap, behind its tangent plane
  // (occluding edge) or in front of it (shadow edge). Again independent per point.
  sides_.assign (n, kOpenBorder);
  if (classify_sides_) {
    const float across = across_radius_ > 0.0f ? across_radius_ : 3.0f * radius_;
    const auto& flags = boundary_;
    auto& sides = sides_;
#pragma omp parallel num_threads(threads_) default(none)                                                               \
    shared(positions, normals, inward, flags, sides, tree, cloud, count, across, off_plane_distance)
    {
      pcl::Indices neighbours;
      std::vector<float> distances;
#pragma omp for schedule(dynamic, 64)
      for (long long ii = 0; ii < count; ++ii) {
        const std::size_t i = static_cast<std::size_t> (ii);
        if (!flags[i] || tree->radiusSearch (cloud[i], across, neighbours, distances) < 3)
          continue;
        const Eigen::Vector3f& p = positions[i];
        const Eigen::Vector3f& nrm = normals[i];
        const Eigen::Vector3f gap = -inward[i];
        const Eigen::Vector3f along = nrm.cross (gap);
        int behind = 0, front = 0;
        for (const auto j : neighbours) {
          const Eigen::Vector3f d = positions[j] - p;
          const float t = d.dot (gap);
          if (!(t > 0.0f) || std::abs (d.dot (along)) > t)
            continue;
          const float h = d.dot (nrm);
          behind += h < -off_plane_distance;
          front += h > off_plane_distance;
        }
        if (behind >= 3 && behind >= 2 * front)
          sides[i] = kOccludingEdge;
        else if (front >= 3 && front >= 2 * behind)
          sides[i] = kShadowEdge;
      }
    }
  }

  // 3. Tracing (non-template).
  detail::traceBoundaries (positions, normals, inward, boundary_,
                           classify_sides_ ? sides_ : std::vector<signed char> (), keep_open_,
                           step_ > 0.0f ? step_ : 0.5f * radius_, min_vertices_, radius_, skeleton);
  deinitCompute ();
  return (true);
}

} // namespace pcl_subsym
