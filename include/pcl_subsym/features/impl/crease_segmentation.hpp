/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Implementation of CreaseSegmentation (see crease_segmentation.h). The template part
 * only gathers positions, curvatures and neighbour lists; the algorithm itself is the
 * non-template detail::thinCreases in src/features/crease_segmentation.cpp. Include this
 * file to use the segmenter with point types that src/features/crease_segmentation.cpp
 * does not instantiate.
 */
#pragma once

#include <pcl_subsym/features/crease_segmentation.h>
#include <pcl_subsym/threads.h>

#include <pcl/common/point_tests.h> // for pcl::isFinite
#include <pcl/console/print.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>

///////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointNT, typename PointCurvatureT>
pcl_subsym::CreaseSegmentation<PointT, PointNT, PointCurvatureT>::CreaseSegmentation ()
  : radius_ (0.0)
  , threshold_ (0.0f)
  , mad_factor_ (3.0f)
  , peak_fraction_ (0.3f)
  , peak_quantile_ (0.99f)
  , min_cluster_size_ (5)
  , min_branch_length_ (0.0f)
  , end_angle_ (static_cast<float> (M_PI / 6.0))
  , hysteresis_ (0.5f)
  , tracing_ (true)
  , bridge_gap_ (0.0f)
  , threads_ (0)
  , used_threshold_ (0.0f)
  , used_radius_ (0.0)
  , class_name_ ("CreaseSegmentation")
{}

///////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointNT, typename PointCurvatureT>
bool
pcl_subsym::CreaseSegmentation<PointT, PointNT, PointCurvatureT>::prepare ()
{
  if (!curvature_) {
    PCL_ERROR ("[pcl_subsym::%s::extract] No input curvature given!\n", class_name_.c_str ());
    return (false);
  }
  if (curvature_->size () != input_->size ()) {
    PCL_ERROR ("[pcl_subsym::%s::extract] The curvature cloud has %zu points, the input %zu!\n", class_name_.c_str (),
               static_cast<std::size_t> (curvature_->size ()), static_cast<std::size_t> (input_->size ()));
    return (false);
  }
  if (normals_ && normals_->size () != input_->size ()) {
    PCL_ERROR ("[pcl_subsym::%s::extract] The normals cloud has %zu points, the input %zu!\n", class_name_.c_str (),
               static_cast<std::size_t> (normals_->size ()), static_cast<std::size_t> (input_->size ()));
    return (false);
  }
  if (!(radius_ >= 0.0) || !std::isfinite (radius_)) {
    PCL_ERROR ("[pcl_subsym::%s::extract] Invalid radius %g!\n", class_name_.c_str (), radius_);
    return (false);
  }
  if (!(threshold_ >= 0.0f) || !std::isfinite (threshold_)) {
    PCL_ERROR ("[pcl_subsym::%s::extract] Invalid curvature threshold %g!\n", class_name_.c_str (),
               static_cast<double> (threshold_));
    return (false);
  }
  if (!(mad_factor_ >= 0.0f) || !(peak_fraction_ >= 0.0f) || !(peak_quantile_ >= 0.0f) || !(peak_quantile_ <= 1.0f)) {
    PCL_ERROR ("[pcl_subsym::%s::extract] Invalid automatic threshold parameters "
               "(c = %g, beta = %g, q = %g)!\n",
               class_name_.c_str (), static_cast<double> (mad_factor_), static_cast<double> (peak_fraction_),
               static_cast<double> (peak_quantile_));
    return (false);
  }
  if (!(end_angle_ > 0.0f) || !(end_angle_ < static_cast<float> (M_PI / 2.0))) {
    PCL_ERROR ("[pcl_subsym::%s::extract] The end angle must be in (0, pi/2), not %g!\n", class_name_.c_str (),
               static_cast<double> (end_angle_));
    return (false);
  }
  if (!(hysteresis_ > 0.0f) || !(hysteresis_ <= 1.0f)) {
    PCL_ERROR ("[pcl_subsym::%s::extract] The hysteresis ratio must be in (0, 1], not %g!\n", class_name_.c_str (),
               static_cast<double> (hysteresis_));
    return (false);
  }
  if (!std::isfinite (min_branch_length_)) {
    PCL_ERROR ("[pcl_subsym::%s::extract] Invalid minimum branch length!\n", class_name_.c_str ());
    return (false);
  }
  return (true);
}

///////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointNT, typename PointCurvatureT>
void
pcl_subsym::CreaseSegmentation<PointT, PointNT, PointCurvatureT>::extract (std::vector<pcl::PointIndices>& lines)
{
  lines.clear ();
  result_ = detail::CreaseThinningResult ();
  used_threshold_ = 0.0f;
  used_radius_ = 0.0;

  if (!initCompute ()) {
    deinitCompute ();
    return;
  }
  if (!prepare ()) {
    deinitCompute ();
    return;
  }

  const int threads = static_cast<int> (threadCount (threads_));

  const std::size_t n = input_->size ();
  const float nan = std::numeric_limits<float>::quiet_NaN ();

  // Positions and curvatures by cloud index; invalid candidates get NaN curvature.
  std::vector<Eigen::Vector3f> positions (n, Eigen::Vector3f::Constant (nan));
  std::vector<float> kmax (n, nan);
  std::vector<float> abs_values;
  abs_values.reserve (indices_->size ());
  for (const auto idx : *indices_) {
    const PointT& p = (*input_)[idx];
    if (!pcl::isFinite (p))
      continue;
    positions[idx] = p.getVector3fMap ();
    const float k = (*curvature_)[idx].kmax;
    if (!std::isfinite (k))
      continue;
    if (normals_) {
      const PointNT& nn = (*normals_)[idx];
      if (!std::isfinite (nn.normal_x) || !std::isfinite (nn.normal_y) || !std::isfinite (nn.normal_z))
        continue;
    }
    kmax[idx] = k;
    abs_values.push_back (std::abs (k));
  }
  if (abs_values.empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::extract] No point with a finite position and curvature!\n", class_name_.c_str ());
    deinitCompute ();
    return;
  }

  // Threshold.
  used_threshold_ = threshold_ > 0.0f
                        ? threshold_
                        : detail::automaticCreaseThreshold (abs_values, mad_factor_, peak_fraction_, peak_quantile_);
  // Candidates: above the low (continuation) threshold of the hysteresis when tracing
  // (τ only seeds lines); the erosion works on the regions above τ.
  const float low_threshold = tracing_ ? hysteresis_ * used_threshold_ : used_threshold_;
  std::vector<int> kept;
  for (std::size_t i = 0; i < n; ++i)
    if (std::isfinite (kmax[i]) && std::abs (kmax[i]) >= low_threshold && kmax[i] != 0.0f)
      kept.push_back (static_cast<int> (i));

  // Graph: mesh edges or radius neighbourhoods (of the kept points only).
  std::vector<std::vector<int>> neighbours (kept.size ());
  std::vector<char> border (kept.size (), 0);
  if (!polygons_.empty ()) {
    std::vector<std::vector<int>> mesh_neighbours;
    std::vector<char> mesh_border;
    detail::meshAdjacency (n, polygons_, mesh_neighbours, mesh_border);
    double length_sum = 0.0;
    std::size_t length_count = 0;
    for (std::size_t v = 0; v < n; ++v)
      for (const int w : mesh_neighbours[v])
        if (static_cast<int> (v) < w && std::isfinite (positions[v][0]) && std::isfinite (positions[w][0])) {
          length_sum += (positions[v] - positions[w]).norm ();
          ++length_count;
        }
    used_radius_ =
        radius_ > 0.0 ? radius_ : (length_count ? 2.0 * length_sum / static_cast<double> (length_count) : 0.0);
    for (std::size_t i = 0; i < kept.size (); ++i) {
      neighbours[i] = mesh_neighbours[kept[i]];
      border[i] = mesh_border[kept[i]];
    }
  }
  else {
    if (!search_)
      search_.reset (new pcl::search::KdTree<PointT> (false));
    // A search method already built on this cloud (e.g. shared with the curvature
    // estimation) is used as it is.
    const bool built = search_->getInputCloud () == input_ &&
                       (fake_indices_ ? (!search_->getIndices () || search_->getIndices ()->empty ())
                                      : search_->getIndices () == indices_);
    if (!built) {
      if (fake_indices_)
        search_->setInputCloud (input_);
      else
        search_->setInputCloud (input_, indices_);
    }

    used_radius_ = radius_;
    if (!(used_radius_ > 0.0)) {
      // 1.05 x the mean distance to the 12th nearest neighbour over up to 2000 evenly
      // strided points: about 2 grid spacings, ~12 neighbours per point.
      std::vector<int> valid;
      for (const auto idx : *indices_)
        if (std::isfinite (positions[idx][0]))
          valid.push_back (idx);
      const std::size_t samples = std::min<std::size_t> (2000, valid.size ());
      double sum = 0.0;
      std::size_t count = 0;
      pcl::Indices nn (13);
      std::vector<float> d2 (13);
      for (std::size_t s = 0; s < samples; ++s) {
        const int idx = valid[s * valid.size () / samples];
        const int found = search_->nearestKSearch ((*input_)[idx], 13, nn, d2);
        if (found >= 2) {
          sum += std::sqrt (static_cast<double> (d2[found - 1]));
          ++count;
        }
      }
      used_radius_ = count ? 1.05 * sum / static_cast<double> (count) : 0.0;
    }
    if (used_radius_ > 0.0) {
      const double radius = used_radius_;
      const std::ptrdiff_t m = static_cast<std::ptrdiff_t> (kept.size ());
      const auto& input = *input_;
      const auto& search = *search_;
#pragma omp parallel for default(none) shared(kept, neighbours, input, search) firstprivate(radius, m)                 \
    schedule(dynamic, 256) num_threads(threads)
      for (std::ptrdiff_t i = 0; i < m; ++i) {
        pcl::Indices nn;
        std::vector<float> d2;
        search.radiusSearch (input[kept[i]], radius, nn, d2);
        std::vector<int>& out = neighbours[i];
        out.reserve (nn.size ());
        for (const auto j : nn)
          if (j != kept[i])
            out.push_back (static_cast<int> (j));
        std::sort (out.begin (), out.end ());
      }
      if (!tracing_)
        detail::radiusBorderFlags (positions, kept, neighbours, border, threads);
    }
  }
  if (!(used_radius_ > 0.0)) {
    PCL_ERROR ("[pcl_subsym::%s::extract] Could not determine a neighbourhood radius!\n", class_name_.c_str ());
    used_threshold_ = 0.0f;
    deinitCompute ();
    return;
  }

  if (tracing_) {
    // Line directions from the fit: normal x k_max direction (zero without normals).
    std::vector<Eigen::Vector3f> along (n, Eigen::Vector3f::Zero ()), normal;
    if (normals_) {
      normal.assign (n, Eigen::Vector3f::Zero ());
      for (const int i : kept) {
        const auto& c = (*curvature_)[i];
        const PointNT& nn = (*normals_)[i];
        normal[i] = Eigen::Vector3f (nn.normal_x, nn.normal_y, nn.normal_z);
        along[i] = normal[i].cross (Eigen::Vector3f (c.dx, c.dy, c.dz));
      }
    }
    detail::TraceParameters params;
    params.radius = static_cast<float> (used_radius_);
    params.step = 0.5f * params.radius;
    params.gap = bridge_gap_ > 0.0f ? bridge_gap_ : 3.0f * params.radius;
    params.min_weight = 0.5f * low_threshold;
    params.claim_width = 2.0f * params.radius;
    params.loop_distance = 4.0f * params.radius;
    params.high = used_threshold_;
    params.min_cluster_size = min_cluster_size_;
    params.min_length = min_branch_length_ == 0.0f ? 2.0f * params.radius : std::max (0.0f, min_branch_length_);
    detail::traceCreases (positions, kmax, along, normal, kept, neighbours, params, result_);
  }
  else {
    detail::CreaseThinningParameters params;
    params.min_cluster_size = min_cluster_size_;
    params.min_branch_length = min_branch_length_ == 0.0f ? static_cast<float> (used_radius_) : min_branch_length_;
    params.end_cone_cos = std::cos (end_angle_);
    params.radius = static_cast<float> (used_radius_);
    detail::thinCreases (positions, kmax, kept, neighbours, border, params, result_);
  }
  lines = result_.lines;
  deinitCompute ();
}

///////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointNT, typename PointCurvatureT>
pcl::PointIndices
pcl_subsym::CreaseSegmentation<PointT, PointNT, PointCurvatureT>::getThinnedIndices () const
{
  pcl::PointIndices out;
  if (result_.skeleton)
    out.indices.assign (result_.skeleton->indices.begin (), result_.skeleton->indices.end ());
  return (out);
}

///////////////////////////////////////////////////////////////////////////////////////////
template <typename PointT, typename PointNT, typename PointCurvatureT>
void
pcl_subsym::CreaseSegmentation<PointT, PointNT, PointCurvatureT>::getCreaseCloud (
    pcl::PointCloud<CreasePoint>& cloud) const
{
  cloud.clear ();
  if (!result_.skeleton)
    return;
  const CreaseSkeleton& s = *result_.skeleton;
  cloud.resize (s.size ());
  for (std::size_t i = 0; i < s.size (); ++i) {
    CreasePoint& c = cloud[i];
    c.getVector3fMap () = s.positions[i];
    c.kind = s.kinds[i];
    c.edge = -1;
  }
  cloud.width = static_cast<std::uint32_t> (cloud.size ());
  cloud.height = 1;
  cloud.is_dense = true;
}
