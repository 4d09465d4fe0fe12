/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * CreaseSegmentation: the non-template core (threshold, regions, ordered homotopic
 * thinning, spur pruning) and the explicit instantiations for the common point types.
 * Other combinations: include <pcl_subsym/features/impl/crease_segmentation.hpp>.
 */
#include <pcl_subsym/features/crease_segmentation.h>
#include <pcl_subsym/features/impl/crease_segmentation.hpp>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numeric>
#include <queue>
#include <utility>
#include <vector>

namespace pcl_subsym
{
namespace detail
{

///////////////////////////////////////////////////////////////////////////////////////////
float
automaticCreaseThreshold (std::vector<float>& abs_kmax, float mad_factor, float peak_fraction,
                          float peak_quantile)
{
  const std::size_t n = abs_kmax.size ();
  if (n == 0)
    return (0.0f);
  auto nth = [] (std::vector<float>& v, std::size_t k) {
    std::nth_element (v.begin (), v.begin () + static_cast<std::ptrdiff_t> (k), v.end ());
    return (v[k]);
  };
  const std::size_t kq = std::min (
      n - 1, static_cast<std::size_t> (static_cast<double> (peak_quantile) * static_cast<double> (n - 1) + 0.5));
  const float peak = nth (abs_kmax, kq);
  const float median = nth (abs_kmax, n / 2);
  const float background = nth (abs_kmax, n / 4);
  // Robust spread of the lower half around the background level (after the median's
  // nth_element the lower half is abs_kmax[0, n/2)).
  std::vector<float> deviation;
  deviation.reserve (n / 2 + 1);
  for (std::size_t i = 0; i < n; ++i)
    if (abs_kmax[i] <= median)
      deviation.push_back (std::abs (abs_kmax[i] - background));
  const float mad = deviation.empty () ? 0.0f : nth (deviation, deviation.size () / 2);
  const float sigma = std::max (1.4826f * mad, 0.1f * background);
  return (std::max (background + mad_factor * sigma, peak_fraction * peak));
}

///////////////////////////////////////////////////////////////////////////////////////////
void
meshAdjacency (std::size_t n, const std::vector<pcl::Vertices>& polygons,
               std::vector<std::vector<int>>& neighbours, std::vector<char>& border)
{
  neighbours.assign (n, {});
  border.assign (n, 0);
  std::vector<std::uint64_t> edges;
  for (const auto& poly : polygons)
  {
    const std::size_t s = poly.vertices.size ();
    if (s < 2)
      continue;
    bool valid = true;
    for (const auto v : poly.vertices)
      valid = valid && static_cast<std::size_t> (v) < n;
    if (!valid)
      continue;
    const std::size_t count = s == 2 ? 1 : s;
    for (std::size_t k = 0; k < count; ++k)
    {
      std::uint64_t a = poly.vertices[k], b = poly.vertices[(k + 1) % s];
      if (a == b)
        continue;
      if (a > b)
        std::swap (a, b);
      edges.push_back ((a << 32) | b);
    }
  }
  std::sort (edges.begin (), edges.end ());
  for (std::size_t i = 0; i < edges.size ();)
  {
    std::size_t j = i + 1;
    while (j < edges.size () && edges[j] == edges[i])
      ++j;
    const int a = static_cast<int> (edges[i] >> 32);
    const int b = static_cast<int> (edges[i] & 0xffffffffu);
    neighbours[a].push_back (b);
    neighbours[b].push_back (a);
    if (j - i == 1)
      border[a] = border[b] = 1;
    i = j;
  }
  for (auto& list : neighbours)
    std::sort (list.begin (), list.end ());
}

///////////////////////////////////////////////////////////////////////////////////////////
void
radiusBorderFlags (const std::vector<Eigen::Vector3f>& positions, const std::vector<int>& kept,
                   const std::vector<std::vector<int>>& neighbours, std::vector<char>& border,
                   int threads)
{
  border.assign (kept.size (), 0);
  const std::ptrdiff_t m = static_cast<std::ptrdiff_t> (kept.size ());
#pragma omp parallel for default(none) shared(positions, kept, neighbours, border) \
  firstprivate(m) schedule(dynamic, 256) num_threads(threads)
  for (std::ptrdiff_t i = 0; i < m; ++i)
  {
    const Eigen::Vector3f p = positions[kept[i]];
    const std::vector<int>& nb = neighbours[i];
    if (nb.size () < 3)
    {
      border[i] = 1;
      continue;
    }
    Eigen::Vector3d mean = p.cast<double> ();
    for (const int j : nb)
      mean += positions[j].cast<double> ();
    mean /= static_cast<double> (nb.size () + 1);
    Eigen::Matrix3d cov = (p.cast<double> () - mean) * (p.cast<double> () - mean).transpose ();
    for (const int j : nb)
    {
      const Eigen::Vector3d d = positions[j].cast<double> () - mean;
      cov += d * d.transpose ();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (cov);
    const Eigen::Vector3d u = es.eigenvectors ().col (2);
    const Eigen::Vector3d v = es.eigenvectors ().col (1);
    std::vector<double> angles;
    angles.reserve (nb.size ());
    for (const int j : nb)
    {
      const Eigen::Vector3d d = (positions[j] - p).cast<double> ();
      const double x = d.dot (u), y = d.dot (v);
      if (x != 0.0 || y != 0.0)
        angles.push_back (std::atan2 (y, x));
    }
    if (angles.size () < 3)
    {
      border[i] = 1;
      continue;
    }
    std::sort (angles.begin (), angles.end ());
    double gap = angles.front () + 2.0 * M_PI - angles.back ();
    for (std::size_t k = 1; k < angles.size (); ++k)
      gap = std::max (gap, angles[k] - angles[k - 1]);
    border[i] = gap > 0.5 * M_PI ? 1 : 0;
  }
}

namespace
{

/** \brief The thinning state: same-sign region graph over the kept points (local ids). */
class Thinner
{
public:
  Thinner (const std::vector<Eigen::Vector3f>& positions, const std::vector<int>& kept,
           const std::vector<std::vector<int>>& adjacency, float end_cone_cos, float reach)
    : positions_ (positions), kept_ (kept), adj_ (adjacency), end_cone_cos_ (end_cone_cos),
      reach2_ (reach * reach), alive_ (kept.size (), 0), mark_ (kept.size (), 0)
  {
  }

  std::vector<char>& alive () { return alive_; }

  void
  push (int priority, int i)
  {
    heap_.emplace (priority, i);
  }

  /** \brief Erode until no queued point is removable. */
  void
  erode (const std::vector<int>& priority)
  {
    std::vector<int> remaining;
    while (!heap_.empty ())
    {
      const int i = heap_.top ().second;
      heap_.pop ();
      if (!alive_[i])
        continue;
      aliveNeighbours (i, remaining);
      if (remaining.empty () || isEnd (i, remaining) || !isSimple (i, remaining))
        continue;
      alive_[i] = 0;
      for (const int j : remaining)
        heap_.emplace (priority[j], j);
    }
  }

  void
  aliveNeighbours (int i, std::vector<int>& out) const
  {
    out.clear ();
    for (const int j : adj_[i])
      if (alive_[j])
        out.push_back (j);
  }

  int
  aliveDegree (int i) const
  {
    int d = 0;
    for (const int j : adj_[i])
      d += alive_[j] ? 1 : 0;
    return (d);
  }

  Eigen::Vector3f position (int i) const { return positions_[kept_[i]]; }

private:
  /** \brief A line end: a single remaining neighbour, or all remaining neighbours inside a
    * narrow cone around their mean direction m seen from i, and lined up along m (the
    * principal direction of the neighbours is within the cone angle of m), so that a
    * point beside a line, whose neighbours lie across its view, is not an end. */
  bool
  isEnd (int i, const std::vector<int>& remaining) const
  {
    if (remaining.size () <= 1)
      return (true);
    const Eigen::Vector3f p = position (i);
    Eigen::Vector3f mean = Eigen::Vector3f::Zero ();
    Eigen::Vector3f centroid = Eigen::Vector3f::Zero ();
    dirs_.clear ();
    for (const int j : remaining)
    {
      const Eigen::Vector3f d = position (j) - p;
      centroid += d;
      const float len = d.norm ();
      if (len > 0.0f)
      {
        dirs_.push_back (d / len);
        mean += dirs_.back ();
      }
    }
    const float len = mean.norm ();
    if (dirs_.empty () || len < 1e-6f)
      return (false);
    mean /= len;
    for (const auto& d : dirs_)
      if (d.dot (mean) < end_cone_cos_)
        return (false);
    centroid /= static_cast<float> (remaining.size ());
    Eigen::Matrix3f cov = Eigen::Matrix3f::Zero ();
    for (const int j : remaining)
    {
      const Eigen::Vector3f d = position (j) - p - centroid;
      cov += d * d.transpose ();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> es (cov);
    const Eigen::Vector3f axis = es.eigenvectors ().col (2);
    return (std::abs (axis.dot (mean)) >= end_cone_cos_);
  }

  /** \brief The remaining neighbours of i are connected by paths of remaining points
    * (without i) inside the ball of radius reach around i. */
  bool
  isSimple (int i, const std::vector<int>& remaining)
  {
    stamp_ += 2;
    const std::uint32_t member = stamp_, reached = stamp_ + 1;
    for (const int j : remaining)
      mark_[j] = member;
    mark_[i] = reached;
    const Eigen::Vector3f p = position (i);
    stack_.clear ();
    stack_.push_back (remaining.front ());
    mark_[remaining.front ()] = reached;
    std::size_t count = 1;
    while (!stack_.empty () && count < remaining.size ())
    {
      const int q = stack_.back ();
      stack_.pop_back ();
      for (const int r : adj_[q])
      {
        if (mark_[r] == reached || !alive_[r])
          continue;
        if (mark_[r] == member)
          ++count;
        else if ((position (r) - p).squaredNorm () > reach2_)
          continue;
        mark_[r] = reached;
        stack_.push_back (r);
      }
    }
    return (count == remaining.size ());
  }

  using Entry = std::pair<int, int>;

  const std::vector<Eigen::Vector3f>& positions_;
  const std::vector<int>& kept_;
  const std::vector<std::vector<int>>& adj_;
  const float end_cone_cos_;
  const float reach2_;
  std::vector<char> alive_;
  std::vector<std::uint32_t> mark_;
  std::uint32_t stamp_ = 0;
  std::vector<int> stack_;
  mutable std::vector<Eigen::Vector3f> dirs_;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> heap_;
};

/** \brief Connected components of the points with alive[i] over adj, numbered in the
  * order of their smallest member. */
int
components (const std::vector<std::vector<int>>& adj, const std::vector<char>& alive,
            std::vector<int>& label)
{
  label.assign (adj.size (), -1);
  int count = 0;
  std::vector<int> stack;
  for (std::size_t s = 0; s < adj.size (); ++s)
  {
    if (!alive[s] || label[s] >= 0)
      continue;
    label[s] = count;
    stack.assign (1, static_cast<int> (s));
    while (!stack.empty ())
    {
      const int q = stack.back ();
      stack.pop_back ();
      for (const int r : adj[q])
        if (alive[r] && label[r] < 0)
        {
          label[r] = count;
          stack.push_back (r);
        }
    }
    ++count;
  }
  return (count);
}

} // namespace

///////////////////////////////////////////////////////////////////////////////////////////
void
thinCreases (const std::vector<Eigen::Vector3f>& positions, const std::vector<float>& kmax,
             const std::vector<int>& kept, const std::vector<std::vector<int>>& neighbours,
             const std::vector<char>& border, const CreaseThinningParameters& params,
             CreaseThinningResult& result)
{
  result = CreaseThinningResult ();
  result.skeleton.reset (new CreaseSkeleton);
  result.skeleton->radius = params.radius;
  const std::size_t m = kept.size ();
  if (m == 0)
    return;

  std::vector<int> local (positions.size (), -1);
  for (std::size_t i = 0; i < m; ++i)
    local[kept[i]] = static_cast<int> (i);
  std::vector<signed char> sign (m);
  for (std::size_t i = 0; i < m; ++i)
    sign[i] = kmax[kept[i]] > 0.0f ? 1 : -1;

  // Same-sign region graph (symmetrised) and the boundary flags.
  std::vector<std::vector<int>> adj (m);
  std::vector<char> erodable (m, 0);
  for (std::size_t i = 0; i < m; ++i)
  {
    erodable[i] = border[i];
    for (const int c : neighbours[i])
    {
      const int j = c >= 0 && static_cast<std::size_t> (c) < local.size () ? local[c] : -1;
      if (j >= 0 && sign[j] == sign[i])
        adj[i].push_back (j);
      else
        erodable[i] = 1;
    }
  }
  {
    std::vector<std::vector<int>> reverse (m);
    for (std::size_t i = 0; i < m; ++i)
      for (const int j : adj[i])
        reverse[j].push_back (static_cast<int> (i));
    for (std::size_t i = 0; i < m; ++i)
    {
      adj[i].insert (adj[i].end (), reverse[i].begin (), reverse[i].end ());
      std::sort (adj[i].begin (), adj[i].end ());
      adj[i].erase (std::unique (adj[i].begin (), adj[i].end ()), adj[i].end ());
    }
  }

  // Erosion order: distance to the region's outside (the nearest graph neighbour that is
  // not in the region, propagated along region edges by Dijkstra; the surface's open
  // border is not a source, so lines run up to it), then |k_max|, then index.
  std::vector<float> depth (m, std::numeric_limits<float>::infinity ());
  {
    using Item = std::pair<float, int>;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
    for (std::size_t i = 0; i < m; ++i)
    {
      const Eigen::Vector3f& p = positions[kept[i]];
      for (const int c : neighbours[i])
      {
        const int j = c >= 0 && static_cast<std::size_t> (c) < local.size () ? local[c] : -1;
        if (j >= 0 && sign[j] == sign[i])
          continue;
        const float d = (positions[c] - p).norm ();
        if (std::isfinite (d) && d < depth[i])
          depth[i] = d;
      }
      if (std::isfinite (depth[i]))
        queue.emplace (depth[i], static_cast<int> (i));
    }
    while (!queue.empty ())
    {
      const Item top = queue.top ();
      queue.pop ();
      if (top.first > depth[top.second])
        continue;
      const Eigen::Vector3f& p = positions[kept[top.second]];
      for (const int j : adj[top.second])
      {
        const float d = top.first + (positions[kept[j]] - p).norm ();
        if (d < depth[j])
        {
          depth[j] = d;
          queue.emplace (d, j);
        }
      }
    }
  }
  std::vector<int> priority (m);
  {
    std::vector<int> order (m);
    std::iota (order.begin (), order.end (), 0);
    std::sort (order.begin (), order.end (), [&] (int a, int b) {
      if (depth[a] != depth[b])
        return (depth[a] < depth[b]);
      const float ka = std::abs (kmax[kept[a]]), kb = std::abs (kmax[kept[b]]);
      if (ka != kb)
        return (ka < kb);
      return (a < b);
    });
    for (std::size_t r = 0; r < m; ++r)
      priority[order[r]] = static_cast<int> (r);
  }

  // Regions.
  std::vector<char> all (m, 1);
  std::vector<int> region;
  const int num_regions = components (adj, all, region);
  std::vector<int> region_size (num_regions, 0);
  for (std::size_t i = 0; i < m; ++i)
    ++region_size[region[i]];
  std::vector<int> region_id (num_regions, -1);
  for (std::size_t i = 0; i < m; ++i)
  {
    const int r = region[i];
    if (region_size[r] < params.min_cluster_size)
      continue;
    if (region_id[r] < 0)
    {
      region_id[r] = static_cast<int> (result.regions.size ());
      result.regions.emplace_back ();
      result.region_kinds.push_back (sign[i]);
    }
    result.regions[region_id[r]].indices.push_back (kept[i]);
  }

  // Ordered homotopic thinning.
  Thinner thinner (positions, kept, adj, params.end_cone_cos, 2.0f * params.radius);
  std::vector<char>& alive = thinner.alive ();
  for (std::size_t i = 0; i < m; ++i)
    alive[i] = region_id[region[i]] >= 0 ? 1 : 0;
  for (std::size_t i = 0; i < m; ++i)
    if (alive[i] && erodable[i])
      thinner.push (priority[i], static_cast<int> (i));
  thinner.erode (priority);

  // Spur pruning, then thinning again around the crossings that lost a branch.
  if (params.min_branch_length > 0.0f)
  {
    std::vector<int> degree (m, 0), path, remaining;
    for (int iteration = 0; iteration < 3; ++iteration)
    {
      for (std::size_t i = 0; i < m; ++i)
        degree[i] = alive[i] ? thinner.aliveDegree (static_cast<int> (i)) : 0;
      std::vector<int> removed, crossings;
      for (std::size_t s = 0; s < m; ++s)
      {
        if (!alive[s] || degree[s] != 1)
          continue;
        path.assign (1, static_cast<int> (s));
        int prev = static_cast<int> (s);
        thinner.aliveNeighbours (prev, remaining);
        int cur = remaining.front ();
        float length = (thinner.position (cur) - thinner.position (prev)).norm ();
        while (degree[cur] == 2 && length < params.min_branch_length)
        {
          thinner.aliveNeighbours (cur, remaining);
          const int next = remaining[0] == prev ? remaining[1] : remaining[0];
          path.push_back (cur);
          length += (thinner.position (next) - thinner.position (cur)).norm ();
          prev = cur;
          cur = next;
        }
        if (degree[cur] >= 3 && length < params.min_branch_length)
        {
          removed.insert (removed.end (), path.begin (), path.end ());
          crossings.push_back (cur);
        }
      }
      if (removed.empty ())
        break;
      for (const int i : removed)
        alive[i] = 0;
      for (const int c : crossings)
      {
        if (!alive[c])
          continue;
        thinner.push (priority[c], c);
        thinner.aliveNeighbours (c, remaining);
        for (const int j : remaining)
          thinner.push (priority[j], j);
      }
      thinner.erode (priority);
    }
  }

  // Lines = connected thinned components (single points dropped), and the skeleton.
  std::vector<int> line;
  const int num_lines = components (adj, alive, line);
  std::vector<int> line_size (num_lines, 0);
  for (std::size_t i = 0; i < m; ++i)
    if (alive[i])
      ++line_size[line[i]];
  std::vector<int> line_id (num_lines, -1);
  CreaseSkeleton& skeleton = *result.skeleton;
  std::vector<int> skeleton_id (m, -1);
  for (std::size_t i = 0; i < m; ++i)
  {
    if (!alive[i] || line_size[line[i]] < 2)
      continue;
    int& id = line_id[line[i]];
    if (id < 0)
    {
      id = static_cast<int> (result.lines.size ());
      result.lines.emplace_back ();
      result.line_kinds.push_back (sign[i]);
    }
    result.lines[id].indices.push_back (kept[i]);
    skeleton_id[i] = static_cast<int> (skeleton.indices.size ());
    skeleton.indices.push_back (kept[i]);
    skeleton.positions.push_back (positions[kept[i]]);
    skeleton.kinds.push_back (sign[i]);
    skeleton.kmax.push_back (kmax[kept[i]]);
    skeleton.components.push_back (id);
  }
  skeleton.neighbours.resize (skeleton.indices.size ());
  skeleton.centres.resize (skeleton.indices.size ());
  for (std::size_t i = 0; i < m; ++i)
  {
    if (skeleton_id[i] < 0)
      continue;
    auto& out = skeleton.neighbours[skeleton_id[i]];
    Eigen::Vector3d centre = positions[kept[i]].cast<double> ();
    for (const int j : adj[i])
    {
      if (skeleton_id[j] >= 0)
        out.push_back (skeleton_id[j]);
      centre += positions[kept[j]].cast<double> ();
    }
    skeleton.centres[skeleton_id[i]] = (centre / static_cast<double> (adj[i].size () + 1)).cast<float> ();
  }
}

} // namespace detail
} // namespace pcl_subsym

#ifndef PCL_NO_PRECOMPILE
#include <boost/preprocessor/expand.hpp>
#include <boost/preprocessor/seq/for_each_product.hpp>
#include <boost/preprocessor/seq/to_tuple.hpp>

// The same curated subset of PCL_XYZ_POINT_TYPES x PCL_NORMAL_POINT_TYPES as
// SignedCurvatureEstimation (the full product is over a hundred instantiations).
#define PCL_SUBSYM_CREASE_XYZ_TYPES                                                      \
  (pcl::PointXYZ)(pcl::PointXYZI)(pcl::PointXYZRGB)(pcl::PointXYZRGBA)(pcl::PointNormal) \
  (pcl::PointXYZRGBNormal)(pcl::PointXYZINormal)
#define PCL_SUBSYM_CREASE_NORMAL_TYPES \
  (pcl::Normal)(pcl::PointNormal)(pcl::PointXYZRGBNormal)(pcl::PointXYZINormal)

#define PCL_SUBSYM_CREASE_INSTANTIATE_IMPL(r, product) \
  BOOST_PP_EXPAND (PCL_SUBSYM_INSTANTIATE_CreaseSegmentation BOOST_PP_SEQ_TO_TUPLE (product))

BOOST_PP_SEQ_FOR_EACH_PRODUCT (PCL_SUBSYM_CREASE_INSTANTIATE_IMPL,
                               (PCL_SUBSYM_CREASE_XYZ_TYPES)(PCL_SUBSYM_CREASE_NORMAL_TYPES))
#endif // PCL_NO_PRECOMPILE
