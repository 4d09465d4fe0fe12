/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * CreaseSegmentation: the non-template core (threshold, regions, ordered homotopic
 * thinning, spur pruning) and the explicit instantiations for the common point types.
 * Other combinations: include <pcl_subsym/features/impl/crease_segmentation.hpp>.
 */
#include <pcl_subsym/features/crease_segmentation.h>
#include <pcl_subsym/features/impl/crease_segmentation.hpp>
#include <pcl_subsym/order_statistics.h>

#include "point_grid.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <numeric>
#include <queue>
#include <unordered_map>
#include <utility>
#include <vector>

namespace pcl_subsym
{
namespace detail
{

///////////////////////////////////////////////////////////////////////////////////////////
float
automaticCreaseThreshold (std::vector<float>& abs_kmax, float mad_factor, float peak_fraction, float peak_quantile)
{
  const std::size_t n = abs_kmax.size ();
  if (n == 0)
    return (0.0f);
  const std::size_t kq = std::min (
      n - 1, static_cast<std::size_t> (static_cast<double> (peak_quantile) * static_cast<double> (n - 1) + 0.5));
  const float peak = nthSmallest (abs_kmax, kq);
  const float median = nthSmallest (abs_kmax, n / 2);
  const float background = nthSmallest (abs_kmax, n / 4);
  // Robust spread of the lower half around the background level.
  std::vector<float> deviation;
  deviation.reserve (n / 2 + 1);
  for (std::size_t i = 0; i < n; ++i)
    if (abs_kmax[i] <= median)
      deviation.push_back (std::abs (abs_kmax[i] - background));
  const float mad = deviation.empty () ? 0.0f : upperMedian (deviation);
  const float sigma = std::max (1.4826f * mad, 0.1f * background);
  return (std::max (background + mad_factor * sigma, peak_fraction * peak));
}

///////////////////////////////////////////////////////////////////////////////////////////
void
meshAdjacency (std::size_t n, const std::vector<pcl::Vertices>& polygons, std::vector<std::vector<int>>& neighbours,
               std::vector<char>& border)
{
  neighbours.assign (n, {});
  border.assign (n, 0);
  std::vector<std::uint64_t> edges;
  for (const auto& poly : polygons) {
    const std::size_t s = poly.vertices.size ();
    if (s < 2)
      continue;
    bool valid = true;
    for (const auto v : poly.vertices)
      valid = valid && static_cast<std::size_t> (v) < n;
    if (!valid)
      continue;
    const std::size_t count = s == 2 ? 1 : s;
    for (std::size_t k = 0; k < count; ++k) {
      std::uint64_t a = poly.vertices[k], b = poly.vertices[(k + 1) % s];
      if (a == b)
        continue;
      if (a > b)
        std::swap (a, b);
      edges.push_back ((a << 32) | b);
    }
  }
  std::sort (edges.begin (), edges.end ());
  for (std::size_t i = 0; i < edges.size ();) {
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
                   const std::vector<std::vector<int>>& neighbours, std::vector<char>& border, int threads)
{
  border.assign (kept.size (), 0);
  const std::ptrdiff_t m = static_cast<std::ptrdiff_t> (kept.size ());
#pragma omp parallel for default(none) shared(positions, kept, neighbours, border) firstprivate(m)                     \
    schedule(dynamic, 256) num_threads(threads)
  for (std::ptrdiff_t i = 0; i < m; ++i) {
    const Eigen::Vector3f p = positions[kept[i]];
    const std::vector<int>& nb = neighbours[i];
    if (nb.size () < 3) {
      border[i] = 1;
      continue;
    }
    Eigen::Vector3d mean = p.cast<double> ();
    for (const int j : nb)
      mean += positions[j].cast<double> ();
    mean /= static_cast<double> (nb.size () + 1);
    Eigen::Matrix3d cov = (p.cast<double> () - mean) * (p.cast<double> () - mean).transpose ();
    for (const int j : nb) {
      const Eigen::Vector3d d = positions[j].cast<double> () - mean;
      cov += d * d.transpose ();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (cov);
    const Eigen::Vector3d u = es.eigenvectors ().col (2);
    const Eigen::Vector3d v = es.eigenvectors ().col (1);
    std::vector<double> angles;
    angles.reserve (nb.size ());
    for (const int j : nb) {
      const Eigen::Vector3d d = (positions[j] - p).cast<double> ();
      const double x = d.dot (u), y = d.dot (v);
      if (x != 0.0 || y != 0.0)
        angles.push_back (std::atan2 (y, x));
    }
    if (angles.size () < 3) {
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

/** \brief Reset a result to an empty skeleton of the given radius, and map cloud indices
  * to candidate ids (-1 for non-candidates). Both crease algorithms start so. */
std::vector<int>
startResult (std::size_t cloud_size, const std::vector<int>& kept, float radius, CreaseThinningResult& result)
{
  result = CreaseThinningResult ();
  result.skeleton.reset (new CreaseSkeleton);
  result.skeleton->radius = radius;
  std::vector<int> local (cloud_size, -1);
  for (std::size_t i = 0; i < kept.size (); ++i)
    local[kept[i]] = static_cast<int> (i);
  return (local);
}

/** \brief The thinning state: same-sign region graph over the kept points (local ids). */
class Thinner
{
public:
  Thinner (const std::vector<Eigen::Vector3f>& positions, const std::vector<int>& kept,
           const std::vector<std::vector<int>>& adjacency, float end_cone_cos, float reach)
    : positions_ (positions)
    , kept_ (kept)
    , adj_ (adjacency)
    , end_cone_cos_ (end_cone_cos)
    , reach2_ (reach * reach)
    , alive_ (kept.size (), 0)
    , mark_ (kept.size (), 0)
  {}

  std::vector<char>&
  alive ()
  {
    return alive_;
  }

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
    while (!heap_.empty ()) {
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

  Eigen::Vector3f
  position (int i) const
  {
    return positions_[kept_[i]];
  }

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
    for (const int j : remaining) {
      const Eigen::Vector3f d = position (j) - p;
      centroid += d;
      const float len = d.norm ();
      if (len > 0.0f) {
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
    for (const int j : remaining) {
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
    while (!stack_.empty () && count < remaining.size ()) {
      const int q = stack_.back ();
      stack_.pop_back ();
      for (const int r : adj_[q]) {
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
components (const std::vector<std::vector<int>>& adj, const std::vector<char>& alive, std::vector<int>& label)
{
  label.assign (adj.size (), -1);
  int count = 0;
  std::vector<int> stack;
  for (std::size_t s = 0; s < adj.size (); ++s) {
    if (!alive[s] || label[s] >= 0)
      continue;
    label[s] = count;
    stack.assign (1, static_cast<int> (s));
    while (!stack.empty ()) {
      const int q = stack.back ();
      stack.pop_back ();
      for (const int r : adj[q])
        if (alive[r] && label[r] < 0) {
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
             const std::vector<char>& border, const CreaseThinningParameters& params, CreaseThinningResult& result)
{
  const std::vector<int> local = startResult (positions.size (), kept, params.radius, result);
  const std::size_t m = kept.size ();
  if (m == 0)
    return;
  std::vector<signed char> sign (m);
  for (std::size_t i = 0; i < m; ++i)
    sign[i] = kmax[kept[i]] > 0.0f ? 1 : -1;

  // Same-sign region graph (symmetrised) and the boundary flags.
  std::vector<std::vector<int>> adj (m);
  std::vector<char> erodable (m, 0);
  for (std::size_t i = 0; i < m; ++i) {
    erodable[i] = border[i];
    for (const int c : neighbours[i]) {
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
    for (std::size_t i = 0; i < m; ++i) {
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
    for (std::size_t i = 0; i < m; ++i) {
      const Eigen::Vector3f& p = positions[kept[i]];
      for (const int c : neighbours[i]) {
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
    while (!queue.empty ()) {
      const Item top = queue.top ();
      queue.pop ();
      if (top.first > depth[top.second])
        continue;
      const Eigen::Vector3f& p = positions[kept[top.second]];
      for (const int j : adj[top.second]) {
        const float d = top.first + (positions[kept[j]] - p).norm ();
        if (d < depth[j]) {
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
  for (std::size_t i = 0; i < m; ++i) {
    const int r = region[i];
    if (region_size[r] < params.min_cluster_size)
      continue;
    if (region_id[r] < 0) {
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
  if (params.min_branch_length > 0.0f) {
    std::vector<int> degree (m, 0), path, remaining;
    for (int iteration = 0; iteration < 3; ++iteration) {
      for (std::size_t i = 0; i < m; ++i)
        degree[i] = alive[i] ? thinner.aliveDegree (static_cast<int> (i)) : 0;
      std::vector<int> removed, crossings;
      for (std::size_t s = 0; s < m; ++s) {
        if (!alive[s] || degree[s] != 1)
          continue;
        path.assign (1, static_cast<int> (s));
        int prev = static_cast<int> (s);
        thinner.aliveNeighbours (prev, remaining);
        int cur = remaining.front ();
        float length = (thinner.position (cur) - thinner.position (prev)).norm ();
        while (degree[cur] == 2 && length < params.min_branch_length) {
          thinner.aliveNeighbours (cur, remaining);
          const int next = remaining[0] == prev ? remaining[1] : remaining[0];
          path.push_back (cur);
          length += (thinner.position (next) - thinner.position (cur)).norm ();
          prev = cur;
          cur = next;
        }
        if (degree[cur] >= 3 && length < params.min_branch_length) {
          removed.insert (removed.end (), path.begin (), path.end ());
          crossings.push_back (cur);
        }
      }
      if (removed.empty ())
        break;
      for (const int i : removed)
        alive[i] = 0;
      for (const int c : crossings) {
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
  for (std::size_t i = 0; i < m; ++i) {
    if (!alive[i] || line_size[line[i]] < 2)
      continue;
    int& id = line_id[line[i]];
    if (id < 0) {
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
  for (std::size_t i = 0; i < m; ++i) {
    if (skeleton_id[i] < 0)
      continue;
    auto& out = skeleton.neighbours[skeleton_id[i]];
    Eigen::Vector3d centre = positions[kept[i]].cast<double> ();
    for (const int j : adj[i]) {
      if (skeleton_id[j] >= 0)
        out.push_back (skeleton_id[j]);
      centre += positions[kept[j]].cast<double> ();
    }
    skeleton.centres[skeleton_id[i]] = (centre / static_cast<double> (adj[i].size () + 1)).cast<float> ();
  }
}

///////////////////////////////////////////////////////////////////////////////////////////
namespace
{

/** \brief Union-find with path halving. */
struct DisjointSets
{
  explicit DisjointSets (std::size_t n) : parent (n) { std::iota (parent.begin (), parent.end (), 0); }
  int
  find (int x)
  {
    while (parent[x] != x)
      x = parent[x] = parent[parent[x]];
    return (x);
  }
  void
  unite (int a, int b)
  {
    parent[find (a)] = find (b);
  }
  std::vector<int> parent;
};

/** \brief The state of the crease tracer over the candidate points (local ids). */
class Tracer
{
public:
  /** \brief What the candidates around a position say: their weight, the crest position
    * across the line, the line direction, and whose line they already belong to. */
  struct Probe
  {
    float weight = 0.0f;
    Eigen::Vector3f position = Eigen::Vector3f::Zero ();
    Eigen::Vector3f tangent = Eigen::Vector3f::Zero ();
    /** \brief The largest |k_max| in the probe (the vertex's strength). */
    float peak = 0.0f;
    /** \brief Weight of candidates owned by another line, or by this line more than the
      * loop distance away along it, and the vertex of the heaviest such owner. */
    float foreign_weight = 0.0f;
    int foreign_vertex = -1;
  };

  Tracer (const std::vector<Eigen::Vector3f>& x, const std::vector<float>& s, const std::vector<signed char>& sign,
          const std::vector<Eigen::Vector3f>& tangent, const std::vector<Eigen::Vector3f>& normals,
          const std::vector<char>& alive, const TraceParameters& params)
    : x_ (x)
    , s_ (s)
    , sign_ (sign)
    , t_ (tangent)
    , n_ (normals)
    , alive_ (alive)
    , p_ (params)
    , grid_ (x, params.radius)
    , claim_grid_ (x, std::max (params.radius, params.claim_width))
    , owner_ (x.size (), -1)
  {}

  /** \brief Trace every line, strongest seeds first. */
  void
  run (const std::vector<int>& seeds)
  {
    for (const int a : seeds)
      if (owner_[a] < 0)
        traceLine (a);
  }

  // Output: vertices (position, strength, sign, line) and links between them.
  std::vector<Eigen::Vector3f> vertex_position;
  std::vector<float> vertex_strength;
  std::vector<signed char> vertex_sign;
  std::vector<int> vertex_line;
  std::vector<std::pair<int, int>> links;

private:
  /** \brief The candidates of one sign within the radius of q that reach half the
    * largest |k_max| among them, weighted by their excess over that half and a quadratic
    * fall-off. The crest is their weighted mean, moved only across the line (in the plane
    * normal to the tangent): on the bump of |k_max| across a crease that is its maximum,
    * a soft non-maximum suppression that does not depend on where the samples fell. (The
    * k_max directions themselves are no guide across a concave crease: on each face the
    * fit turns them into that face's plane.) Only the upper half of the bump counts, so that a curved
    * surface beside the crease (the arch's cylindrical reveal beside the glass: |k_max|
    * above the low threshold, but with its k_max direction around the arch and its line
    * direction across the reveal) neither pulls the crest nor turns the line. Only
    * candidates whose own line direction is within the alignment angle of the line's
    * count: where two creases meet, the other crease neither bends this one's path (which
    * would cut the corner) nor extends it. */
  Probe
  probe (const Eigen::Vector3f& q, const Eigen::Vector3f& t_ref, signed char sign, int line, float arc) const
  {
    Probe r;
    const float r2 = p_.radius * p_.radius;
    Eigen::Vector3f tangent = Eigen::Vector3f::Zero ();
    Eigen::Vector3f centroid = Eigen::Vector3f::Zero ();
    Eigen::Matrix3f planes = Eigen::Matrix3f::Zero ();
    Eigen::Vector3f offsets = Eigen::Vector3f::Zero ();
    std::vector<std::pair<int, float>> foreign;
    const float cos_align = std::cos (p_.align_angle);
    const auto member = [&] (int j) {
      return alive_[j] && sign_[j] == sign && (x_[j] - q).squaredNorm () < r2 &&
             std::abs (t_[j].dot (t_ref)) >= cos_align;
    };
    grid_.forEachNear (q, [&] (int j) {
      if (member (j))
        r.peak = std::max (r.peak, s_[j]);
    });
    const float floor = 0.5f * r.peak;
    grid_.forEachNear (q, [&] (int j) {
      if (!member (j) || s_[j] <= floor)
        return;
      const float d2 = (x_[j] - q).squaredNorm ();
      if (d2 >= r2)
        return;
      const float w = (s_[j] - floor) * (1.0f - d2 / r2);
      r.weight += w;
      centroid += w * x_[j];
      tangent += w * (t_[j].dot (t_ref) < 0.0f ? -t_[j] : t_[j]);
      if (!n_.empty ()) {
        const Eigen::Vector3f& nj = n_[j];
        planes += w * nj * nj.transpose ();
        offsets += w * nj * nj.dot (x_[j]);
      }
      const int o = owner_[j];
      if (o >= 0 && (vertex_line[o] != line || std::abs (vertex_arc_[o] - arc) > p_.loop_distance))
        foreign.emplace_back (o, w);
    });
    if (!(r.weight > 0.0f))
      return (r);
    centroid /= r.weight;
    r.tangent = tangent.norm () > 0.0f ? tangent.normalized () : t_ref;
    const Eigen::Vector3f shift = centroid - q;
    r.position = q + shift - shift.dot (r.tangent) * r.tangent;
    // With normals: the point of the cross-section nearest (in the least-squares sense) to
    // the members' tangent planes, regularised towards the centroid (the vertex placement
    // of quadric error metrics, as Kobbelt et al.'s extended marching cubes places sharp
    // features). On a sharp crease it is the intersection of the faces, where the centroid
    // of the points on both faces lies inside the solid (half a spacing on a sampled box).
    if (!n_.empty ()) {
      const Eigen::Vector3f u = r.tangent.unitOrthogonal (), v = r.tangent.cross (u);
      Eigen::Matrix<float, 3, 2> basis;
      basis << u, v;
      const Eigen::Matrix2f a = basis.transpose () * planes * basis;
      const float mu = 1e-2f * std::max (a.trace (), 1e-12f);
      const Eigen::Vector2f y =
          (a + mu * Eigen::Matrix2f::Identity ()).ldlt ().solve (basis.transpose () * (offsets - planes * r.position));
      if (y.allFinite () && y.norm () < p_.radius)
        r.position += basis * y;
    }
    // The link goes to the owning vertex nearest the crest found here: at a corner the
    // heaviest owner may lie a step or two along the other line, and a link to it cuts
    // the corner into two half turns that no longer read as a corner.
    float best = std::numeric_limits<float>::max ();
    for (const auto& f : foreign) {
      r.foreign_weight += f.second;
      const float d2 = (vertex_position[f.first] - r.position).squaredNorm ();
      if (d2 < best || (d2 == best && f.first < r.foreign_vertex)) {
        best = d2;
        r.foreign_vertex = f.first;
      }
    }
    return (r);
  }

  int
  addVertex (const Probe& at, signed char sign, int line, float arc)
  {
    const int v = static_cast<int> (vertex_position.size ());
    vertex_position.push_back (at.position);
    vertex_strength.push_back (at.peak);
    vertex_sign.push_back (sign);
    vertex_line.push_back (line);
    vertex_arc_.push_back (arc);
    claim (at.position, at.tangent, sign, v);
    return (v);
  }

  /** \brief Claim for vertex v the unclaimed candidates of the line's cross-section at c:
    * within a step along the tangent and the claim width across. The plateau of |k_max|
    * across a crease can be wider than the probe (a concave crease under a fit with the
    * faces' normals); unclaimed, its edge would seed a second line beside the first. */
  void
  claim (const Eigen::Vector3f& c, const Eigen::Vector3f& tangent, signed char sign, int v)
  {
    const float w2 = p_.claim_width * p_.claim_width;
    claim_grid_.forEachNear (c, [&] (int j) {
      if (!alive_[j] || sign_[j] != sign || owner_[j] >= 0)
        return;
      const Eigen::Vector3f delta = x_[j] - c;
      const float along = delta.dot (tangent);
      if (std::abs (along) <= p_.step && (delta - along * tangent).squaredNorm () < w2)
        owner_[j] = v;
    });
  }

  void
  traceLine (int seed)
  {
    const signed char sign = sign_[seed];
    const int line = line_count_;
    // Centre the seed on its crest (twice: the first tangent is the seed's own).
    Probe at = probe (x_[seed], t_[seed], sign, line, 0.0f);
    if (!(at.weight > 0.0f))
      return;
    at = probe (at.position, at.tangent, sign, line, 0.0f);
    if (at.foreign_weight > 0.5f * at.weight) {
      owner_[seed] = at.foreign_vertex; // the crest of an existing line: nothing new
      return;
    }
    ++line_count_;
    const int first = addVertex (at, sign, line, 0.0f);
    owner_[seed] = first;
    for (const float direction : {1.0f, -1.0f})
      walk (first, at.position, direction * at.tangent, sign, line, direction);
  }

  /** \brief Step along the line from vertex `from` until it ends, turns too sharply, or
    * runs into another line (or itself, closing a loop), bridging gaps where the tangent
    * continues. */
  void
  walk (int from, Eigen::Vector3f p, Eigen::Vector3f t, signed char sign, int line, float direction)
  {
    int last = from;
    float arc = 0.0f;
    // The crest's strength so far (a moving average of the probes' peaks): a line ends
    // where the peak falls below a fraction of it (a crease running out into a smooth
    // curved surface whose |k_max| still passes the low threshold).
    float running = vertex_strength[from];
    const float cos_turn = std::cos (p_.max_turn);
    const float cos_bridge = std::cos (p_.bridge_angle);
    for (int guard = 0; guard < 1000000; ++guard) {
      Probe next;
      float step = p_.step;
      bool found = false;
      for (; step <= std::max (p_.step, p_.gap) + 1e-6f; step += p_.step) {
        next = probe (p + step * t, t, sign, line, arc + direction * step);
        if (next.weight > p_.min_weight)
          next = probe (next.position, t, sign, line, arc + direction * step);
        if (next.weight > p_.min_weight && next.peak >= p_.min_peak_ratio * running) {
          // Beyond the first step this is a bridge over a gap: only where the line's
          // direction carries on.
          found = step <= p_.step + 1e-6f || next.tangent.dot (t) >= cos_bridge;
          break;
        }
      }
      if (!found)
        return;
      if (next.foreign_weight > 0.5f * next.weight) {
        links.emplace_back (last, next.foreign_vertex);
        return;
      }
      const Eigen::Vector3f t_new = next.tangent.dot (t) < 0.0f ? -next.tangent : next.tangent;
      if (t_new.dot (t) < cos_turn)
        return;
      arc += direction * step;
      running += 0.2f * (next.peak - running);
      const int v = addVertex (next, sign, line, arc);
      // A bridge claims the cross-sections along the whole gap, not only at its far end.
      if (step > p_.step + 1e-6f) {
        const Eigen::Vector3f chord = next.position - p;
        const Eigen::Vector3f dir = chord.normalized ();
        for (float along = p_.step; along < chord.norm (); along += p_.step)
          claim (p + along * dir, dir, sign, v);
      }
      links.emplace_back (last, v);
      last = v;
      // The step from p to the new vertex is the better tangent where the crest bends.
      const Eigen::Vector3f chord = next.position - p;
      p = next.position;
      t = chord.norm () > 1e-6f ? (0.5f * (chord.normalized () + t_new)).normalized () : t_new;
    }
  }

  const std::vector<Eigen::Vector3f>& x_;
  const std::vector<float>& s_;
  const std::vector<signed char>& sign_;
  const std::vector<Eigen::Vector3f>& t_;
  const std::vector<Eigen::Vector3f>& n_; // unit normals, or empty
  const std::vector<char>& alive_;
  const TraceParameters p_;
  const Grid grid_;
  const Grid claim_grid_;
  std::vector<int> owner_;
  std::vector<float> vertex_arc_;
  int line_count_ = 0;
};

} // namespace

namespace
{

/** \brief The skeleton of the traced lines. Every vertex stands for one input point, the
  * nearest same-sign candidate no other vertex took (within twice the probe radius): the
  * skeleton keeps the one-point-per-input-point contract of the thinning, its positions
  * are input points and its centres the traced crest. A vertex without a free point is
  * spliced out (its neighbours joined). Lines shorter than the minimum length that touch
  * no other line are dropped. The points are ordered by input index, the lines (connected
  * components) by their smallest input index. */
void
buildTracedSkeleton (const std::vector<Eigen::Vector3f>& vertex_position, const std::vector<float>& vertex_strength,
                     const std::vector<signed char>& vertex_sign, const std::vector<int>& vertex_line,
                     const std::vector<std::pair<int, int>>& links, const std::vector<Eigen::Vector3f>& x,
                     const std::vector<signed char>& sign, const std::vector<char>& alive, const std::vector<int>& kept,
                     const TraceParameters& params, CreaseThinningResult& result)
{
  const std::size_t nv = vertex_position.size ();
  int lines = 0;
  for (const int l : vertex_line)
    lines = std::max (lines, l + 1);
  std::vector<int> line_vertices (lines, 0);
  std::vector<char> line_touches (lines, 0);
  for (const int l : vertex_line)
    ++line_vertices[l];
  std::vector<std::vector<int>> adj (nv);
  for (const auto& lk : links) {
    if (lk.first == lk.second)
      continue;
    adj[lk.first].push_back (lk.second);
    adj[lk.second].push_back (lk.first);
    if (vertex_line[lk.first] != vertex_line[lk.second])
      line_touches[vertex_line[lk.first]] = line_touches[vertex_line[lk.second]] = 1;
  }

  // One free input point per vertex.
  const float reach = 2.0f * params.radius;
  const Grid grid (x, reach);
  std::vector<int> point (nv, -1);
  std::vector<char> taken (x.size (), 0);
  std::vector<std::pair<float, int>> near;
  for (std::size_t v = 0; v < nv; ++v) {
    const int l = vertex_line[v];
    if (line_vertices[l] < 2 ||
        (!line_touches[l] && static_cast<float> (line_vertices[l] - 1) * params.step < params.min_length))
      continue;
    const Eigen::Vector3f& q = vertex_position[v];
    near.clear ();
    grid.forEachNear (q, [&] (int j) {
      const float d2 = (x[j] - q).squaredNorm ();
      if (alive[j] && !taken[j] && sign[j] == vertex_sign[v] && d2 < reach * reach)
        near.emplace_back (d2, j);
    });
    if (near.empty ())
      continue;
    const int j = std::min_element (near.begin (), near.end ())->second;
    point[v] = j;
    taken[j] = 1;
  }
  // Splice out vertices without a point: their neighbours are joined.
  for (std::size_t v = 0; v < nv; ++v) {
    if (point[v] >= 0 || adj[v].empty ())
      continue;
    const std::vector<int> around = adj[v];
    for (const int a : around) {
      auto& la = adj[a];
      la.erase (std::remove (la.begin (), la.end (), static_cast<int> (v)), la.end ());
    }
    for (std::size_t k = 1; k < around.size (); ++k)
      if (around[0] != around[k]) {
        adj[around[0]].push_back (around[k]);
        adj[around[k]].push_back (around[0]);
      }
    adj[v].clear ();
  }

  // The skeleton in input-index order.
  std::vector<int> order;
  for (std::size_t v = 0; v < nv; ++v)
    if (point[v] >= 0)
      order.push_back (static_cast<int> (v));
  std::sort (order.begin (), order.end (), [&] (int a, int b) { return kept[point[a]] < kept[point[b]]; });
  std::vector<int> skeleton_id (nv, -1);
  CreaseSkeleton& skeleton = *result.skeleton;
  for (const int v : order) {
    skeleton_id[v] = static_cast<int> (skeleton.indices.size ());
    skeleton.indices.push_back (kept[point[v]]);
    skeleton.positions.push_back (x[point[v]]);
    skeleton.centres.push_back (vertex_position[v]);
    skeleton.kinds.push_back (vertex_sign[v]);
    skeleton.kmax.push_back (static_cast<float> (vertex_sign[v]) * vertex_strength[v]);
  }
  const std::size_t k = skeleton.indices.size ();
  skeleton.neighbours.assign (k, {});
  DisjointSets parts (k);
  for (const int v : order)
    for (const int w : adj[v])
      if (skeleton_id[w] >= 0 && w != v) {
        skeleton.neighbours[skeleton_id[v]].push_back (skeleton_id[w]);
        parts.unite (skeleton_id[v], skeleton_id[w]);
      }
  for (auto& list : skeleton.neighbours) {
    std::sort (list.begin (), list.end ());
    list.erase (std::unique (list.begin (), list.end ()), list.end ());
  }
  // Components in the order of their smallest input index (the points are in that order).
  std::vector<int> component_id (k, -1);
  skeleton.components.assign (k, -1);
  for (std::size_t v = 0; v < k; ++v) {
    const int r = parts.find (static_cast<int> (v));
    if (component_id[r] < 0) {
      component_id[r] = static_cast<int> (result.lines.size ());
      result.lines.emplace_back ();
      result.line_kinds.push_back (skeleton.kinds[v]);
    }
    skeleton.components[v] = component_id[r];
    result.lines[component_id[r]].indices.push_back (skeleton.indices[v]);
  }
}

} // namespace

///////////////////////////////////////////////////////////////////////////////////////////
void
traceCreases (const std::vector<Eigen::Vector3f>& positions, const std::vector<float>& kmax,
              const std::vector<Eigen::Vector3f>& tangents, const std::vector<Eigen::Vector3f>& normals,
              const std::vector<int>& kept, const std::vector<std::vector<int>>& neighbours,
              const TraceParameters& params, CreaseThinningResult& result)
{
  const std::vector<int> local = startResult (positions.size (), kept, params.radius, result);
  const std::size_t m = kept.size ();
  if (m == 0)
    return;

  std::vector<Eigen::Vector3f> x (m), t (m);
  std::vector<float> s (m);
  std::vector<signed char> sign (m);
  for (std::size_t a = 0; a < m; ++a) {
    const int i = kept[a];
    x[a] = positions[i];
    s[a] = std::abs (kmax[i]);
    sign[a] = kmax[i] > 0.0f ? 1 : -1;
  }
  // Same-sign regions (connected within the radius) and the hysteresis: a region counts
  // when it is big enough and one of its points reaches the high threshold.
  DisjointSets sets (m);
  for (std::size_t a = 0; a < m; ++a)
    for (const int c : neighbours[a])
      if (c >= 0 && static_cast<std::size_t> (c) < local.size () && local[c] >= 0 && sign[local[c]] == sign[a])
        sets.unite (static_cast<int> (a), local[c]);
  std::vector<int> size (m, 0);
  std::vector<char> seeded (m, 0);
  for (std::size_t a = 0; a < m; ++a) {
    const int r = sets.find (static_cast<int> (a));
    ++size[r];
    if (s[a] >= params.high)
      seeded[r] = 1;
  }
  std::vector<char> alive (m, 0);
  std::vector<int> region_id (m, -1);
  for (std::size_t a = 0; a < m; ++a) {
    const int r = sets.find (static_cast<int> (a));
    if (!seeded[r] || size[r] < params.min_cluster_size)
      continue;
    alive[a] = 1;
    if (region_id[r] < 0) {
      region_id[r] = static_cast<int> (result.regions.size ());
      result.regions.emplace_back ();
      result.region_kinds.push_back (sign[a]);
    }
    result.regions[region_id[r]].indices.push_back (kept[a]);
  }

  // Line directions: the given tangent (normal x k_max direction), else the principal axis
  // of the same-sign candidates around the point.
  for (std::size_t a = 0; a < m; ++a) {
    const int i = kept[a];
    if (tangents[i].allFinite () && tangents[i].squaredNorm () > 0.25f) {
      t[a] = tangents[i].normalized ();
      continue;
    }
    Eigen::Vector3f mean = x[a];
    int count = 1;
    for (const int c : neighbours[a])
      if (c >= 0 && static_cast<std::size_t> (c) < local.size () && local[c] >= 0 && sign[local[c]] == sign[a]) {
        mean += x[local[c]];
        ++count;
      }
    mean /= static_cast<float> (count);
    Eigen::Matrix3f cov = (x[a] - mean) * (x[a] - mean).transpose ();
    for (const int c : neighbours[a])
      if (c >= 0 && static_cast<std::size_t> (c) < local.size () && local[c] >= 0 && sign[local[c]] == sign[a])
        cov += (x[local[c]] - mean) * (x[local[c]] - mean).transpose ();
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3f> es (cov);
    t[a] = es.eigenvectors ().col (2);
  }

  std::vector<int> seeds;
  for (std::size_t a = 0; a < m; ++a)
    if (alive[a] && s[a] >= params.high)
      seeds.push_back (static_cast<int> (a));
  std::stable_sort (seeds.begin (), seeds.end (), [&] (int p, int q) { return s[p] > s[q]; });

  // Normals per candidate (all of them finite and unit, or none used).
  std::vector<Eigen::Vector3f> nl;
  if (normals.size () == positions.size ()) {
    nl.resize (m);
    for (std::size_t a = 0; a < m && !nl.empty (); ++a) {
      const Eigen::Vector3f& nn = normals[kept[a]];
      if (!nn.allFinite () || nn.norm () < 0.5f)
        nl.clear ();
      else
        nl[a] = nn.normalized ();
    }
  }
  Tracer tracer (x, s, sign, t, nl, alive, params);
  tracer.run (seeds);

  buildTracedSkeleton (tracer.vertex_position, tracer.vertex_strength, tracer.vertex_sign, tracer.vertex_line,
                       tracer.links, x, sign, alive, kept, params, result);
}

} // namespace detail
} // namespace pcl_subsym

#include <pcl_subsym/point_types.h>

#include <pcl/impl/instantiate.hpp>

// PCL_INSTANTIATE_PRODUCT names the instantiation macro PCL_INSTANTIATE_<template>.
#define PCL_INSTANTIATE_CreaseSegmentation PCL_SUBSYM_INSTANTIATE_CreaseSegmentation
PCL_INSTANTIATE_PRODUCT (CreaseSegmentation,
                         (PCL_SUBSYM_XYZ_POINT_TYPES)(PCL_SUBSYM_NORMAL_POINT_TYPES)((pcl_subsym::SignedCurvature)))
