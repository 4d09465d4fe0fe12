/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * FeatureGraph, FeatureGraphExtraction and the graph.json / graph.ply writers, plus the
 * instantiations of buildCreaseSkeleton for the common point types.
 */
#include <pcl_subsym/features/feature_graph.h>
#include <pcl_subsym/features/impl/feature_graph.hpp>
#include <pcl_subsym/point_types.h>

#include "point_grid.h"

#include <pcl/console/print.h>
#include <pcl/impl/instantiate.hpp>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <charconv>
#include <fstream>
#include <iomanip>
#include <limits>
#include <locale>
#include <numeric>
#include <sstream>
#include <tuple>
#include <unordered_map>
#include <unordered_set>
#include <utility>

#include <unistd.h>

namespace pcl_subsym
{

///////////////////////////////////////////////////////////////////////////////////////////
void
CreaseSkeleton::clear ()
{
  indices.clear ();
  positions.clear ();
  centres.clear ();
  kinds.clear ();
  kmax.clear ();
  components.clear ();
  neighbours.clear ();
  radius = 0.0f;
}

namespace
{

using detail::Grid;

/** \brief A threshold moved into the widest gap (in log scale) of the values within a
  * factor √2 of it (and above floor): where a repeated structure's values (the lengths of
  * its bridges, the distances of its step nodes) lie near a fixed threshold, one that
  * falls among them treats some copies one way and the rest the other, and the copies'
  * graphs no longer match. Returns nominal when no value is in the range. */
float
thresholdInWidestGap (const std::vector<float>& values, float nominal, float floor)
{
  if (!(nominal > 0.0f))
    return nominal;
  const float lo = std::max (floor, nominal / std::sqrt (2.0f)), hi = nominal * std::sqrt (2.0f);
  if (!(hi > lo))
    return nominal;
  std::vector<float> in{lo, hi};
  for (const float v : values)
    if (v > lo && v < hi)
      in.push_back (v);
  if (in.size () == 2)
    return nominal;
  std::sort (in.begin (), in.end ());
  float best = nominal, widest = -1.0f;
  for (std::size_t k = 1; k < in.size (); ++k)
  {
    const float gap = std::log (in[k] / in[k - 1]);
    if (gap > widest)
    {
      widest = gap;
      best = std::sqrt (in[k] * in[k - 1]);
    }
  }
  return best;
}

float
polylineLength (const std::vector<Eigen::Vector3f>& polyline)
{
  double length = 0.0;
  for (std::size_t k = 1; k < polyline.size (); ++k)
    length += (polyline[k] - polyline[k - 1]).norm ();
  return (static_cast<float> (length));
}

/** \brief Unit initial tangent of a polyline at its first point: the principal direction
  * of the points within arc length reach of it (at least the first two), oriented away
  * from the first point. */
Eigen::Vector3f
initialTangent (const std::vector<Eigen::Vector3f>& polyline, bool reversed, float reach)
{
  const std::size_t n = polyline.size ();
  auto at = [&] (std::size_t k) -> const Eigen::Vector3f& {
    return (reversed ? polyline[n - 1 - k] : polyline[k]);
  };
  std::size_t count = 1;
  float arc = 0.0f;
  for (std::size_t k = 1; k < n; ++k)
  {
    arc += (at (k) - at (k - 1)).norm ();
    if (k > 1 && arc > reach)
      break;
    count = k + 1;
  }
  Eigen::Vector3d mean = Eigen::Vector3d::Zero ();
  for (std::size_t k = 0; k < count; ++k)
    mean += at (k).cast<double> ();
  mean /= static_cast<double> (count);
  const Eigen::Vector3d away = mean - at (0).cast<double> ();
  if (away.norm () <= 0.0)
    return (Eigen::Vector3f::Zero ());
  Eigen::Vector3d dir = away.normalized ();
  if (count > 2)
  {
    const std::size_t first = 0;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero ();
    for (std::size_t k = first; k < count; ++k)
      centre += at (k).cast<double> ();
    centre /= static_cast<double> (count - first);
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
    for (std::size_t k = first; k < count; ++k)
    {
      const Eigen::Vector3d d = at (k).cast<double> () - centre;
      cov += d * d.transpose ();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (cov);
    dir = es.eigenvectors ().col (2);
    if (dir.dot (away) < 0.0)
      dir = -dir;
  }
  return (dir.cast<float> ());
}

/** \brief Taubin smoothing (lambda | mu pairs) of the interior points, ends fixed; a
  * closed polyline (first == last point) wraps around. */
void
smoothPolyline (std::vector<Eigen::Vector3f>& polyline, int iterations)
{
  const std::size_t n = polyline.size ();
  if (n < 3 || iterations <= 0)
    return;
  std::vector<Eigen::Vector3f> next (polyline);
  for (int it = 0; it < iterations; ++it)
    for (const float factor : {0.5f, -0.53f})
    {
      for (std::size_t k = 1; k + 1 < n; ++k)
        next[k] = polyline[k] + factor * (0.5f * (polyline[k - 1] + polyline[k + 1]) - polyline[k]);
      polyline.swap (next);
      next.front () = polyline.front ();
      next.back () = polyline.back ();
    }
}

} // namespace

///////////////////////////////////////////////////////////////////////////////////////////
void
FeatureGraph::updateAttributes (float tangent_length)
{
  for (auto& node : nodes)
  {
    node.edges.clear ();
    node.degree = 0;
  }
  for (std::size_t e = 0; e < edges.size (); ++e)
  {
    Edge& edge = edges[e];
    nodes[edge.source].edges.push_back (static_cast<int> (e));
    nodes[edge.target].edges.push_back (static_cast<int> (e));
  }
  for (auto& node : nodes)
    node.degree = static_cast<int> (node.edges.size ());
  for (auto& edge : edges)
  {
    edge.length = polylineLength (edge.polyline);
    const float reach = std::min (tangent_length, 0.5f * edge.length);
    for (int end = 0; end < 2; ++end)
    {
      End& e = edge.ends[end];
      e.node = end == 0 ? edge.source : edge.target;
      e.degree = nodes[e.node].degree;
      e.tangent = initialTangent (edge.polyline, end == 1, reach);
      e.adjacent.clear ();
    }
  }
  // Edge ends at every node, in node.edges order (a self-loop: source end first).
  std::vector<std::pair<int, int>> ends;
  for (std::size_t v = 0; v < nodes.size (); ++v)
  {
    ends.clear ();
    const Node& node = nodes[v];
    for (std::size_t k = 0; k < node.edges.size (); ++k)
    {
      const int e = node.edges[k];
      const Edge& edge = edges[e];
      int end = edge.source == static_cast<int> (v) ? 0 : 1;
      if (edge.source == edge.target && k > 0 && node.edges[k - 1] == e)
        end = 1;
      ends.emplace_back (e, end);
    }
    for (const auto& a : ends)
    {
      End& from = edges[a.first].ends[a.second];
      for (const auto& b : ends)
      {
        if (a == b)
          continue;
        const Eigen::Vector3f& t = edges[b.first].ends[b.second].tangent;
        const float c = std::max (-1.0f, std::min (1.0f, from.tangent.dot (t)));
        Adjacency adj;
        adj.edge = b.first;
        adj.end = b.second;
        adj.angle = std::acos (c);
        from.adjacent.push_back (adj);
      }
    }
  }
}

///////////////////////////////////////////////////////////////////////////////////////////
FeatureGraphExtraction::FeatureGraphExtraction ()
  : min_edge_length_ (0.0f)
  , tangent_length_ (0.0f)
  , join_distance_ (0.0f)
  , refine_nodes_ (true)
  , smoothing_iterations_ (3)
  , resolution_ (0.0f)
  , bridge_length_ (0.0f)
  , merge_distance_ (0.0f)
  , corner_angle_ (1.0471975511965976f)
  , corner_reach_ (0.0f)
  , tangent_resolutions_ (5.0f)
  , used_min_edge_length_ (0.0f)
  , used_tangent_length_ (0.0f)
  , used_bridge_length_ (0.0f)
  , used_merge_distance_ (0.0f)
  , name_ ("FeatureGraphExtraction")
{
}

namespace
{

struct WorkNode
{
  std::vector<int> members; // skeleton ids
  Eigen::Vector3f centroid = Eigen::Vector3f::Zero ();
  bool alive = true;
  bool corner = false; // a corner of a line (step 3b): kept at degree 2
};

struct WorkEdge
{
  int a = -1, b = -1;
  std::vector<int> points; // interior skeleton ids, ordered from a to b
  int kind = 0;
  float length = 0.0f;
  bool alive = true;
};

} // namespace

///////////////////////////////////////////////////////////////////////////////////////////
bool
FeatureGraphExtraction::compute (FeatureGraph& graph)
{
  graph.clear ();
  used_min_edge_length_ = used_tangent_length_ = used_bridge_length_ = used_merge_distance_ = 0.0f;
  if (!skeleton_)
  {
    PCL_ERROR ("[pcl_subsym::%s::compute] No input skeleton given!\n", name_.c_str ());
    return (false);
  }
  const CreaseSkeleton& s = *skeleton_;
  const std::size_t m = s.size ();
  if (s.positions.size () != m || s.kinds.size () != m || s.kmax.size () != m ||
      s.components.size () != m || s.neighbours.size () != m ||
      (!s.centres.empty () && s.centres.size () != m))
  {
    PCL_ERROR ("[pcl_subsym::%s::compute] Inconsistent skeleton (array sizes differ)!\n",
               name_.c_str ());
    return (false);
  }
  for (const auto& list : s.neighbours)
    for (const int j : list)
      if (j < 0 || static_cast<std::size_t> (j) >= m)
      {
        PCL_ERROR ("[pcl_subsym::%s::compute] Skeleton neighbour id %d out of range!\n",
                   name_.c_str (), j);
        return (false);
      }
  for (const auto* list : {&s.positions, &s.centres})
    for (const auto& p : *list)
      if (!p.allFinite ())
      {
        PCL_ERROR ("[pcl_subsym::%s::compute] Non-finite skeleton position!\n", name_.c_str ());
        return (false);
      }
  if (m == 0)
    return (true);

  // Scale: the skeleton radius, else the mean distance of adjacent crease points.
  float radius = s.radius;
  if (!(radius > 0.0f))
  {
    double sum = 0.0;
    std::size_t count = 0;
    for (std::size_t i = 0; i < m; ++i)
      for (const int j : s.neighbours[i])
      {
        sum += (s.positions[i] - s.positions[j]).norm ();
        ++count;
      }
    radius = count ? static_cast<float> (sum / static_cast<double> (count)) : 0.0f;
  }
  const float min_length = min_edge_length_ > 0.0f ? min_edge_length_ : 2.0f * radius;

  const float join = join_distance_ < 0.0f ? 0.0f : (join_distance_ > 0.0f ? join_distance_ : 2.5f * radius);
  // The curvature resolution R and the lengths derived from it.
  const float resolution = resolution_ > 0.0f ? resolution_ : 1.5f * radius;
  const float contract_length =
      std::max (min_length, bridge_length_ < 0.0f ? 0.0f : (bridge_length_ > 0.0f ? bridge_length_ : 3.0f * resolution));
  const float merge_distance =
      merge_distance_ < 0.0f ? 0.0f : (merge_distance_ > 0.0f ? merge_distance_ : 3.0f * resolution);
  const float corner_reach = corner_reach_ > 0.0f ? corner_reach_ : 2.0f * resolution;
  const float tangent_length =
      tangent_length_ > 0.0f ? tangent_length_ : std::max (4.0f * radius, tangent_resolutions_ * resolution);
  const float corner_angle = corner_angle_;
  used_min_edge_length_ = min_length;
  used_tangent_length_ = tangent_length;
  used_bridge_length_ = contract_length;
  used_merge_distance_ = merge_distance;
  const auto& pos = s.centres.empty () ? s.positions : s.centres;

  // Symmetric adjacency without self links.
  std::vector<std::vector<int>> nb (m);
  for (std::size_t i = 0; i < m; ++i)
    for (const int j : s.neighbours[i])
      if (j != static_cast<int> (i))
      {
        nb[i].push_back (j);
        nb[j].push_back (static_cast<int> (i));
      }
  for (auto& list : nb)
  {
    std::sort (list.begin (), list.end ());
    list.erase (std::unique (list.begin (), list.end ()), list.end ());
  }

  // 1. Gap closing: line ends to the nearest point of another line within the join distance.
  if (join > 0.0f)
  {
    const Grid grid (pos, join);
    const float join2 = join * join;
    std::vector<std::pair<int, int>> links;
    std::unordered_set<int> own;
    for (std::size_t i = 0; i < m; ++i)
    {
      if (nb[i].size () > 1)
        continue;
      // The line's direction at its end: from the first point at least half a radius
      // back along it.
      Eigen::Vector3f ahead = Eigen::Vector3f::Zero ();
      if (nb[i].size () == 1)
      {
        int prev = static_cast<int> (i), cur = nb[i][0];
        while (nb[cur].size () == 2 && (pos[cur] - pos[i]).norm () < 0.5f * radius)
        {
          const int next = nb[cur][0] == prev ? nb[cur][1] : nb[cur][0];
          prev = cur;
          cur = next;
        }
        ahead = pos[i] - pos[cur];
        if (ahead.norm () > 0.0f)
          ahead.normalize ();
      }
      // Points of the line itself within twice the join distance along it are not
      // targets (the end would link back onto its own last stretch); farther points of
      // the same line are: a traced line that turns a corner and stops short of its own
      // start closes there.
      own.clear ();
      {
        std::vector<std::pair<int, float>> stack (1, {static_cast<int> (i), 0.0f});
        own.insert (static_cast<int> (i));
        while (!stack.empty ())
        {
          const auto [q, d] = stack.back ();
          stack.pop_back ();
          for (const int r : nb[q])
          {
            const float dr = d + (pos[r] - pos[q]).norm ();
            if (dr <= 2.0f * join && own.insert (r).second)
              stack.emplace_back (r, dr);
          }
        }
      }
      int best = -1;
      float best_d2 = join2;
      grid.forEachNear (pos[i], [&] (int j) {
        if (own.count (j))
          return;
        const Eigen::Vector3f link = pos[j] - pos[i];
        const float d2 = link.squaredNorm ();
        if (d2 > radius * radius && !ahead.isZero () && link.dot (ahead) < 0.5f * std::sqrt (d2))
          return;
        if (d2 < best_d2 || (d2 == best_d2 && best >= 0 && j < best))
        {
          best = j;
          best_d2 = d2;
        }
      });
      if (best >= 0)
        links.emplace_back (static_cast<int> (i), best);
    }
    for (const auto& l : links)
    {
      if (std::find (nb[l.first].begin (), nb[l.first].end (), l.second) != nb[l.first].end ())
        continue;
      nb[l.first].push_back (l.second);
      nb[l.second].push_back (l.first);
    }
  }

  // 2. Nodes: clusters of special points (degree != 2, or next to a point of another kind).
  std::vector<char> special (m, 0);
  for (std::size_t i = 0; i < m; ++i)
  {
    special[i] = nb[i].size () != 2 ? 1 : 0;
    for (const int j : nb[i])
      if (s.kinds[j] != s.kinds[i])
        special[i] = 1;
  }
  std::vector<WorkNode> nodes;
  std::vector<int> node_of (m, -1);
  for (std::size_t i = 0; i < m; ++i)
  {
    if (!special[i] || node_of[i] >= 0)
      continue;
    const int id = static_cast<int> (nodes.size ());
    nodes.emplace_back ();
    std::vector<int> stack (1, static_cast<int> (i));
    node_of[i] = id;
    while (!stack.empty ())
    {
      const int q = stack.back ();
      stack.pop_back ();
      nodes[id].members.push_back (q);
      for (const int r : nb[q])
        if (special[r] && node_of[r] < 0)
        {
          node_of[r] = id;
          stack.push_back (r);
        }
    }
    std::sort (nodes[id].members.begin (), nodes[id].members.end ());
  }

  std::vector<WorkEdge> edges;
  std::vector<char> visited (m, 0);
  auto trace = [&] (int node, int from, int first) {
    WorkEdge e;
    e.a = node;
    int prev = from, cur = first;
    while (!special[cur])
    {
      visited[cur] = 1;
      e.points.push_back (cur);
      const int next = nb[cur][0] == prev ? nb[cur][1] : nb[cur][0];
      prev = cur;
      cur = next;
    }
    e.b = node_of[cur];
    e.kind = s.kinds[e.points.front ()];
    edges.push_back (std::move (e));
  };
  const std::size_t cluster_nodes = nodes.size ();
  for (std::size_t v = 0; v < cluster_nodes; ++v)
    for (const int p : nodes[v].members)
      for (const int x : nb[p])
        if (!special[x] && !visited[x])
          trace (static_cast<int> (v), p, x);
  // Closed loops without a node: a node at the loop's lowest point.
  for (std::size_t i = 0; i < m; ++i)
  {
    if (special[i] || visited[i])
      continue;
    special[i] = 1;
    node_of[i] = static_cast<int> (nodes.size ());
    nodes.emplace_back ();
    nodes.back ().members.push_back (static_cast<int> (i));
    visited[i] = 1;
    trace (node_of[i], static_cast<int> (i), nb[i][0]);
  }

  auto centroid = [&] (WorkNode& node) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero ();
    for (const int q : node.members)
      c += pos[q].cast<double> ();
    node.centroid = (c / static_cast<double> (node.members.size ())).cast<float> ();
  };
  for (auto& node : nodes)
    centroid (node);
  auto edgeLength = [&] (WorkEdge& e) {
    Eigen::Vector3f prev = nodes[e.a].centroid;
    double length = 0.0;
    for (const int q : e.points)
    {
      length += (pos[q] - prev).norm ();
      prev = pos[q];
    }
    length += (nodes[e.b].centroid - prev).norm ();
    e.length = static_cast<float> (length);
  };
  for (auto& e : edges)
    edgeLength (e);

  // 3. Pruning until nothing changes.
  std::vector<int> degree;
  std::vector<std::vector<int>> incident;
  auto recount = [&] () {
    degree.assign (nodes.size (), 0);
    incident.assign (nodes.size (), {});
    for (std::size_t e = 0; e < edges.size (); ++e)
    {
      if (!edges[e].alive)
        continue;
      ++degree[edges[e].a];
      ++degree[edges[e].b];
      incident[edges[e].a].push_back (static_cast<int> (e));
      incident[edges[e].b].push_back (static_cast<int> (e));
    }
  };
  auto byLength = [&] () {
    std::vector<int> order;
    for (std::size_t e = 0; e < edges.size (); ++e)
      if (edges[e].alive)
        order.push_back (static_cast<int> (e));
    std::stable_sort (order.begin (), order.end (),
                      [&] (int x, int y) { return edges[x].length < edges[y].length; });
    return (order);
  };
  // The bridge length in force: the contraction length moved into the widest gap of the
  // bridge candidates' lengths within a factor √2 of it. A repeated structure's bridges
  // (a window's reveal corners) have nearly one length; a threshold that falls among
  // them contracts some instances' bridges and not others', and the instances' graphs
  // no longer match. Set once, when the first contraction pass starts.
  float bridge_threshold = 0.0f;
  auto bridgeGap = [&] () {
    std::vector<float> lengths;
    for (const auto& edge : edges)
      if (edge.alive && edge.a != edge.b && degree[edge.a] >= 2 && degree[edge.b] >= 2)
        lengths.push_back (edge.length);
    return thresholdInWidestGap (lengths, contract_length, min_length);
  };
  auto prune = [&] () {
  bool changed = true;
  for (int round = 0; changed && round < 10000; ++round)
  {
    changed = false;

    // (d) dissolve degree-2 nodes between two different edges of the same kind.
    recount ();
    for (std::size_t v = 0; v < nodes.size (); ++v)
    {
      if (!nodes[v].alive || nodes[v].corner || degree[v] != 2 || incident[v].size () != 2)
        continue;
      const int e1 = incident[v][0], e2 = incident[v][1];
      if (e1 == e2 || edges[e1].kind != edges[e2].kind)
        continue;
      WorkEdge& f = edges[e1];
      WorkEdge& g = edges[e2];
      const int vv = static_cast<int> (v);
      if (f.a == vv)
      {
        std::reverse (f.points.begin (), f.points.end ());
        std::swap (f.a, f.b);
      }
      if (g.b == vv)
      {
        std::reverse (g.points.begin (), g.points.end ());
        std::swap (g.a, g.b);
      }
      // Keep the node's crease point that makes the shortest detour between the two
      // edges (not a stub of a pruned spur).
      {
        const Eigen::Vector3f a = f.points.empty () ? nodes[f.a].centroid : pos[f.points.back ()];
        const Eigen::Vector3f b = g.points.empty () ? nodes[g.b].centroid : pos[g.points.front ()];
        int best = nodes[v].members.front ();
        float best_detour = std::numeric_limits<float>::max ();
        for (const int q : nodes[v].members)
        {
          const float detour = (pos[q] - a).norm () + (b - pos[q]).norm ();
          if (detour < best_detour)
          {
            best = q;
            best_detour = detour;
          }
        }
        f.points.push_back (best);
      }
      f.points.insert (f.points.end (), g.points.begin (), g.points.end ());
      f.b = g.b;
      g.alive = false;
      nodes[v].alive = false;
      std::replace (incident[g.b].begin (), incident[g.b].end (), e2, e1);
      incident[v].clear ();
      degree[v] = 0;
      edgeLength (f);
      changed = true;
    }

    // (a-c) spurs, short loops, short isolated edges (shortest first, live degrees).
    recount ();
    for (const int e : byLength ())
    {
      WorkEdge& edge = edges[e];
      // A loop shorter than the bridge length (a circle of radius below half a fit
      // radius, e.g. left where a corner's short creases were contracted) is not resolved,
      // and neither is a spur at a crossing shorter than it: a crease below the curvature
      // resolution is traced at some copies of a pattern and not at others (a window's
      // reveal corner, where the trace of the glass valley stopped short of the corner
      // node), just like a bridge.
      const bool spur = edge.a != edge.b && ((degree[edge.a] == 1) != (degree[edge.b] == 1));
      if (!edge.alive ||
          edge.length >= (edge.a == edge.b || spur ? std::max (contract_length, min_length) : min_length))
        continue;
      if (edge.a == edge.b)
      {
        edge.alive = false;
        degree[edge.a] -= 2;
        changed = true;
        continue;
      }
      const int da = degree[edge.a], db = degree[edge.b];
      if (da == 1 && db == 1)
      {
        edge.alive = false;
        nodes[edge.a].alive = nodes[edge.b].alive = false;
        degree[edge.a] = degree[edge.b] = 0;
        changed = true;
      }
      else if ((da == 1 && db >= 3) || (db == 1 && da >= 3))
      {
        const int free_node = da == 1 ? edge.a : edge.b;
        const int kept_node = da == 1 ? edge.b : edge.a;
        edge.alive = false;
        nodes[free_node].alive = false;
        degree[free_node] = 0;
        --degree[kept_node];
        changed = true;
      }
    }
    if (changed)
      continue;

    // (e) contract short edges between two nodes that are not free ends (crossings, and
    //     the degree-2 nodes where a ridge meets a valley).
    recount ();
    if (!(bridge_threshold > 0.0f))
      bridge_threshold = bridgeGap ();
    for (const int e : byLength ())
    {
      WorkEdge& edge = edges[e];
      if (!edge.alive || edge.length >= bridge_threshold || edge.a == edge.b)
        continue;
      if (degree[edge.a] < 2 || degree[edge.b] < 2)
        continue;
      const int a = edge.a, b = edge.b;
      WorkNode& na = nodes[a];
      na.members.insert (na.members.end (), edge.points.begin (), edge.points.end ());
      na.members.insert (na.members.end (), nodes[b].members.begin (), nodes[b].members.end ());
      std::sort (na.members.begin (), na.members.end ());
      na.corner = na.corner || nodes[b].corner;
      nodes[b].alive = false;
      edge.alive = false;
      for (const int f : incident[b])
      {
        if (f == e || !edges[f].alive)
          continue;
        if (edges[f].a == b)
          edges[f].a = a;
        if (edges[f].b == b)
          edges[f].b = a;
        incident[a].push_back (f);
      }
      incident[a].erase (std::remove (incident[a].begin (), incident[a].end (), e), incident[a].end ());
      std::sort (incident[a].begin (), incident[a].end ());
      incident[a].erase (std::unique (incident[a].begin (), incident[a].end ()), incident[a].end ());
      degree[a] = degree[a] + degree[b] - 2;
      degree[b] = 0;
      incident[b].clear ();
      centroid (na);
      for (const int f : incident[a])
        edgeLength (edges[f]);
      changed = true;
    }
  }
  recount ();
  };
  prune ();
  if (bridge_threshold > 0.0f)
    used_bridge_length_ = bridge_threshold;

  // 3b. Corners: a crease line that turns by more than the corner angle within the corner
  //     reach gets a node there. Below the curvature resolution the short crease that
  //     meets a line at its corner (a reveal's corner) is lost or kept depending on the
  //     sampling; the corner stays, so the node is there either way.
  bool restructured = false;
  if (corner_angle > 0.0f && corner_reach > 0.0f)
  {
    recount ();
    const float cos_corner = std::cos (corner_angle);
    const std::size_t edge_count = edges.size ();
    std::vector<int> id;
    std::vector<Eigen::Vector3f> q;
    std::vector<float> arc, cosine;
    for (std::size_t ei = 0; ei < edge_count; ++ei)
    {
      if (!edges[ei].alive)
        continue;
      const int a = edges[ei].a, b = edges[ei].b;
      // A loop alone at its node is walked cyclically through the node (its crease point
      // nearest the centroid), which may move to one of the loop's corners.
      const bool cyclic = a == b && degree[a] == 2;
      id.clear ();
      q.clear ();
      int through = -1;
      if (cyclic)
      {
        float best = std::numeric_limits<float>::max ();
        for (const int m : nodes[a].members)
          if ((pos[m] - nodes[a].centroid).squaredNorm () < best)
          {
            best = (pos[m] - nodes[a].centroid).squaredNorm ();
            through = m;
          }
      }
      id.push_back (through);
      q.push_back (cyclic ? pos[through] : nodes[a].centroid);
      for (const int p : edges[ei].points)
      {
        id.push_back (p);
        q.push_back (pos[p]);
      }
      if (!cyclic)
      {
        id.push_back (-1);
        q.push_back (nodes[b].centroid);
      }
      const int n = static_cast<int> (q.size ());
      if (n < 3)
        continue;
      arc.assign (n, 0.0f);
      for (int k = 1; k < n; ++k)
        arc[k] = arc[k - 1] + (q[k] - q[k - 1]).norm ();
      const float total = cyclic ? arc[n - 1] + (q[0] - q[n - 1]).norm () : arc[n - 1];
      if (total < (cyclic ? 4.0f : 2.0f) * corner_reach)
        continue;
      // Cosine of the turn at k: the chords from the point corner_reach back along the line
      // to k and from k to the point corner_reach ahead (2 = not measurable).
      auto walk = [&] (int k, int step) {
        float travelled = 0.0f;
        int j = k;
        for (int count = 0; count < n; ++count)
        {
          int next = j + step;
          if (cyclic)
            next = (next + n) % n;
          else if (next < 0 || next >= n)
            return (-1);
          travelled += (q[next] - q[j]).norm ();
          j = next;
          if (travelled >= corner_reach)
            return (j);
        }
        return (-1);
      };
      cosine.assign (n, 2.0f);
      for (int k = cyclic ? 0 : 1; k < (cyclic ? n : n - 1); ++k)
      {
        const int back = walk (k, -1), ahead = walk (k, 1);
        if (back < 0 || ahead < 0)
          continue;
        const Eigen::Vector3f d1 = q[k] - q[back], d2 = q[ahead] - q[k];
        if (d1.norm () <= 0.0f || d2.norm () <= 0.0f)
          continue;
        cosine[k] = d1.normalized ().dot (d2.normalized ());
      }
      // Sharpest first; no two corners (nor a corner and a line end) within the reach.
      std::vector<int> order;
      for (int k = 0; k < n; ++k)
        if (cosine[k] < cos_corner)
          order.push_back (k);
      std::stable_sort (order.begin (), order.end (), [&] (int x, int y) { return cosine[x] < cosine[y]; });
      std::vector<int> corners;
      for (const int k : order)
      {
        bool free = true;
        for (const int c : corners)
        {
          float d = std::abs (arc[k] - arc[c]);
          if (cyclic)
            d = std::min (d, total - d);
          free = free && d >= corner_reach;
        }
        if (free)
          corners.push_back (k);
      }
      if (corners.empty ())
        continue;
      std::sort (corners.begin (), corners.end ());
      restructured = true;
      // The pieces between consecutive corners (cyclic: starting at the first corner,
      // which becomes the loop's node).
      std::vector<int> cut;
      int start = 0;
      if (cyclic)
      {
        start = corners.front ();
        nodes[a].members.assign (1, id[start]);
        nodes[a].corner = true;
        centroid (nodes[a]);
        for (const int c : corners)
          cut.push_back (c);
        cut.push_back (start + n);
      }
      else
      {
        cut.push_back (0);
        for (const int c : corners)
          cut.push_back (c);
        cut.push_back (n - 1);
      }
      std::vector<int> node_at (cut.size (), -1);
      node_at.front () = a;
      node_at.back () = cyclic ? a : b;
      for (std::size_t c = 1; c + 1 < cut.size (); ++c)
      {
        WorkNode corner;
        corner.members.push_back (id[cut[c] % n]);
        corner.corner = true;
        centroid (corner);
        node_at[c] = static_cast<int> (nodes.size ());
        nodes.push_back (std::move (corner));
      }
      const int kind = edges[ei].kind;
      for (std::size_t c = 0; c + 1 < cut.size (); ++c)
      {
        WorkEdge piece;
        piece.a = node_at[c];
        piece.b = node_at[c + 1];
        piece.kind = kind;
        for (int k = cut[c] + 1; k < cut[c + 1]; ++k)
          piece.points.push_back (id[k % n]);
        if (c == 0)
          edges[ei] = std::move (piece);
        else
          edges.push_back (std::move (piece));
      }
    }
  }

  // 3c. Unresolved steps: a ridge-only node and a valley-only node closer than the merge
  //     distance (and not joined by an edge) are merged, closest pairs first. A ridge and
  //     a valley closer than the curvature fit diameter are the two sides of one step
  //     whose crease between them (a reveal's corner) the fit does not resolve, so their
  //     feature points coincide. Nodes of one kind are never merged (the valleys around
  //     neighbouring keys stay apart).
  if (merge_distance > 0.0f)
  {
    recount ();
    std::vector<int> mask (nodes.size (), 0);
    for (const auto& e : edges)
      if (e.alive)
      {
        const int bit = e.kind > 0 ? 1 : 2;
        mask[e.a] |= bit;
        mask[e.b] |= bit;
      }
    std::vector<int> candidates;
    std::vector<Eigen::Vector3f> where;
    for (std::size_t v = 0; v < nodes.size (); ++v)
      if (nodes[v].alive && degree[v] > 0 && (mask[v] == 1 || mask[v] == 2))
      {
        candidates.push_back (static_cast<int> (v));
        where.push_back (nodes[v].centroid);
      }
    std::vector<std::tuple<float, int, int>> pairs;
    if (!candidates.empty ())
    {
      // The distance in force: the merge distance moved into the widest gap of the
      // candidate pairs' distances near it (a window's rim and glass corners all lie one
      // reveal depth apart, which can be close to the merge distance).
      const float reach = std::sqrt (2.0f) * merge_distance;
      const Grid grid (where, reach);
      std::vector<float> distances;
      for (std::size_t i = 0; i < candidates.size (); ++i)
        grid.forEachNear (where[i], [&] (int j) {
          const int u = candidates[i], v = candidates[j];
          if (u < v && mask[u] != mask[v])
            distances.push_back ((where[i] - where[j]).norm ());
        });
      used_merge_distance_ = thresholdInWidestGap (distances, merge_distance, 0.0f);
      for (std::size_t i = 0; i < candidates.size (); ++i)
        grid.forEachNear (where[i], [&] (int j) {
          const int u = candidates[i], v = candidates[j];
          if (u >= v || mask[u] == mask[v])
            return;
          const float d = (where[i] - where[j]).norm ();
          if (d >= used_merge_distance_)
            return;
          for (const int e : incident[u])
            if (edges[e].a == v || edges[e].b == v)
              return;
          pairs.emplace_back (d, u, v);
        });
    }
    std::sort (pairs.begin (), pairs.end ());
    std::vector<char> merged (nodes.size (), 0);
    for (const auto& pr : pairs)
    {
      const int u = std::get<1> (pr), v = std::get<2> (pr);
      if (merged[u] || merged[v])
        continue;
      merged[u] = merged[v] = 1;
      WorkNode& nu = nodes[u];
      nu.members.insert (nu.members.end (), nodes[v].members.begin (), nodes[v].members.end ());
      std::sort (nu.members.begin (), nu.members.end ());
      nu.corner = nu.corner || nodes[v].corner;
      nodes[v].alive = false;
      for (const int e : incident[v])
      {
        if (edges[e].a == v)
          edges[e].a = u;
        if (edges[e].b == v)
          edges[e].b = u;
      }
      centroid (nu);
      restructured = true;
    }
  }
  if (restructured)
  {
    for (auto& e : edges)
      if (e.alive)
        edgeLength (e);
    prune ();
  }

  // 4. Node positions.
  std::vector<Eigen::Vector3f> node_position (nodes.size ());
  for (std::size_t v = 0; v < nodes.size (); ++v)
    node_position[v] = nodes[v].centroid;
  // Arm line of edge e at node v: centroid and direction of its points within the
  // tangent length; the direction points away from the node.
  auto armPoints = [&] (const WorkEdge& e, int v, std::vector<Eigen::Vector3f>& out) {
    out.clear ();
    const bool forward = e.a == v;
    const std::size_t n = e.points.size ();
    Eigen::Vector3f prev = nodes[v].centroid;
    float arc = 0.0f;
    for (std::size_t k = 0; k < n; ++k)
    {
      const Eigen::Vector3f& p = pos[e.points[forward ? k : n - 1 - k]];
      arc += (p - prev).norm ();
      if (out.size () >= 2 && arc > tangent_length)
        break;
      out.push_back (p);
      prev = p;
    }
  };
  std::vector<Eigen::Vector3f> arm;
  if (refine_nodes_)
  {
    for (std::size_t v = 0; v < nodes.size (); ++v)
    {
      if (!nodes[v].alive || degree[v] < 3)
        continue;
      Eigen::Matrix3d A = Eigen::Matrix3d::Zero ();
      Eigen::Vector3d rhs = Eigen::Vector3d::Zero ();
      int lines = 0;
      std::vector<int> unique_edges = incident[v];
      std::sort (unique_edges.begin (), unique_edges.end ());
      unique_edges.erase (std::unique (unique_edges.begin (), unique_edges.end ()), unique_edges.end ());
      for (const int e : unique_edges)
      {
        const WorkEdge& edge = edges[e];
        for (int side = 0; side < 2; ++side)
        {
          if ((side == 0 ? edge.a : edge.b) != static_cast<int> (v))
            continue;
          if (edge.a == edge.b)
          {
            // A self-loop at a crossing: both ends are arms.
            WorkEdge reversed = edge;
            if (side == 1)
              std::reverse (reversed.points.begin (), reversed.points.end ());
            armPoints (reversed, static_cast<int> (v), arm);
          }
          else
            armPoints (edge, static_cast<int> (v), arm);
          if (arm.size () < 2)
            continue;
          Eigen::Vector3d c = Eigen::Vector3d::Zero ();
          for (const auto& p : arm)
            c += p.cast<double> ();
          c /= static_cast<double> (arm.size ());
          Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
          for (const auto& p : arm)
            cov += (p.cast<double> () - c) * (p.cast<double> () - c).transpose ();
          Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (cov);
          const Eigen::Vector3d d = es.eigenvectors ().col (2);
          const Eigen::Matrix3d P = Eigen::Matrix3d::Identity () - d * d.transpose ();
          A += P;
          rhs += P * c;
          ++lines;
        }
      }
      if (lines < 2)
        continue;
      Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (A);
      if (es.eigenvalues ()[0] < 0.05 * lines)
        continue;
      const Eigen::Vector3f x = A.ldlt ().solve (rhs).cast<float> ();
      float reach = 2.0f * radius;
      for (const int q : nodes[v].members)
        reach = std::max (reach, 2.0f * (pos[q] - nodes[v].centroid).norm ());
      if (x.allFinite () && (x - nodes[v].centroid).norm () <= reach)
        node_position[v] = x;
    }
  }

  // 5. The graph: alive nodes with edges, renumbered in order.
  std::vector<int> new_id (nodes.size (), -1);
  for (std::size_t v = 0; v < nodes.size (); ++v)
  {
    if (!nodes[v].alive || degree[v] == 0)
      continue;
    new_id[v] = static_cast<int> (graph.nodes.size ());
    FeatureGraph::Node node;
    node.position = node_position[v];
    int best = nodes[v].members.front ();
    float best_d2 = std::numeric_limits<float>::max ();
    for (const int q : nodes[v].members)
    {
      const float d2 = (pos[q] - node.position).squaredNorm ();
      if (d2 < best_d2)
      {
        best = q;
        best_d2 = d2;
      }
    }
    node.point_index = s.indices[best];
    graph.nodes.push_back (node);
  }
  for (const auto& e : edges)
  {
    if (!e.alive)
      continue;
    FeatureGraph::Edge edge;
    edge.source = new_id[e.a];
    edge.target = new_id[e.b];
    edge.kind = e.kind;
    double ksum = 0.0;
    for (const int q : e.points)
      ksum += s.kmax[q];
    edge.curvature = e.points.empty () ? 0.0f : static_cast<float> (ksum / static_cast<double> (e.points.size ()));
    // Interior points behind a moved node (negative projection on the edge's direction
    // away from it) are trimmed, so the polyline does not fold back at crossings.
    std::size_t first = 0, last = e.points.size ();
    const Eigen::Vector3f pa = node_position[e.a], pb = node_position[e.b];
    if (e.a != e.b && !e.points.empty ())
    {
      auto direction = [&] (bool from_a) {
        const std::size_t n = e.points.size ();
        Eigen::Vector3f sum = Eigen::Vector3f::Zero ();
        const Eigen::Vector3f origin = from_a ? pa : pb;
        float arc = 0.0f;
        Eigen::Vector3f prev = origin;
        for (std::size_t k = 0; k < n; ++k)
        {
          const Eigen::Vector3f& p = pos[e.points[from_a ? k : n - 1 - k]];
          arc += (p - prev).norm ();
          if (k > 0 && arc > tangent_length)
            break;
          sum += p - origin;
          prev = p;
        }
        const Eigen::Vector3f far = (from_a ? pb : pa) - origin;
        if (sum.norm () <= 0.0f)
          return (Eigen::Vector3f (far.normalized ()));
        return (Eigen::Vector3f (sum.normalized ()));
      };
      const Eigen::Vector3f da = direction (true), db = direction (false);
      while (first < last && (pos[e.points[first]] - pa).dot (da) <= 0.0f)
        ++first;
      while (last > first && (pos[e.points[last - 1]] - pb).dot (db) <= 0.0f)
        --last;
    }
    edge.indices.push_back (graph.nodes[edge.source].point_index);
    edge.polyline.push_back (pa);
    for (std::size_t k = first; k < last; ++k)
    {
      edge.indices.push_back (s.indices[e.points[k]]);
      edge.polyline.push_back (pos[e.points[k]]);
    }
    edge.indices.push_back (graph.nodes[edge.target].point_index);
    edge.polyline.push_back (pb);
    smoothPolyline (edge.polyline, smoothing_iterations_);
    graph.edges.push_back (std::move (edge));
  }
  graph.updateAttributes (tangent_length);
  return (true);
}

///////////////////////////////////////////////////////////////////////////////////////////
void
graphToCreaseCloud (const FeatureGraph& graph, pcl::PointCloud<CreasePoint>& cloud)
{
  cloud.clear ();
  for (const auto& node : graph.nodes)
  {
    CreasePoint p;
    p.getVector3fMap () = node.position;
    p.kind = node.edges.empty () ? 0 : graph.edges[node.edges.front ()].kind;
    p.edge = -1;
    cloud.push_back (p);
  }
  for (std::size_t e = 0; e < graph.edges.size (); ++e)
  {
    const auto& edge = graph.edges[e];
    for (std::size_t k = 1; k + 1 < edge.polyline.size (); ++k)
    {
      CreasePoint p;
      p.getVector3fMap () = edge.polyline[k];
      p.kind = edge.kind;
      p.edge = static_cast<std::int32_t> (e);
      cloud.push_back (p);
    }
  }
  cloud.width = static_cast<std::uint32_t> (cloud.size ());
  cloud.height = 1;
  cloud.is_dense = true;
}

///////////////////////////////////////////////////////////////////////////////////////////
namespace
{

/** \brief The double with the fewest significant digits that reads back as f (so the
  * JSON says 0.1, not 0.100000001490116); locale independent (std::to_chars). */
json::Value
shortFloat (float f)
{
  if (!std::isfinite (f))
    return (json::Value (static_cast<double> (f)));
  char buffer[64];
  const auto written = std::to_chars (buffer, buffer + sizeof (buffer), f);
  double d = static_cast<double> (f);
  std::from_chars (buffer, written.ptr, d);
  return (json::Value (d));
}

} // namespace

json::Value
graphToJson (const FeatureGraph& graph)
{
  auto point = [] (const Eigen::Vector3f& p) {
    json::Value v = json::Value::array ();
    for (int k = 0; k < 3; ++k)
      v.push_back (shortFloat (p[k]));
    return (v);
  };
  json::Value root = json::Value::object ();
  json::Value nodes = json::Value::array ();
  for (std::size_t v = 0; v < graph.nodes.size (); ++v)
  {
    json::Value node = json::Value::object ();
    node["id"] = json::Value (static_cast<long long> (v));
    node["position"] = point (graph.nodes[v].position);
    node["degree"] = json::Value (graph.nodes[v].degree);
    nodes.push_back (std::move (node));
  }
  json::Value edges = json::Value::array ();
  for (std::size_t e = 0; e < graph.edges.size (); ++e)
  {
    const auto& edge = graph.edges[e];
    json::Value out = json::Value::object ();
    out["id"] = json::Value (static_cast<long long> (e));
    out["source"] = json::Value (edge.source);
    out["target"] = json::Value (edge.target);
    out["kind"] = json::Value (edge.kind);
    out["length"] = shortFloat (edge.length);
    out["curvature"] = shortFloat (edge.curvature);
    json::Value polyline = json::Value::array ();
    for (const auto& p : edge.polyline)
      polyline.push_back (point (p));
    out["polyline"] = std::move (polyline);
    edges.push_back (std::move (out));
  }
  root["nodes"] = std::move (nodes);
  root["edges"] = std::move (edges);
  return (root);
}

///////////////////////////////////////////////////////////////////////////////////////////
FeatureGraph
graphFromJson (const json::Value& value, float tangent_length)
{
  auto vec3 = [] (const json::Value& v, const std::string& what) {
    if (!v.isArray () || v.size () != 3)
      throw json::Error (what + ": expected an array of 3 numbers");
    return Eigen::Vector3f (static_cast<float> (v[0].asNumber ()), static_cast<float> (v[1].asNumber ()),
                            static_cast<float> (v[2].asNumber ()));
  };
  FeatureGraph graph;
  const json::Value& nodes = value.at ("nodes");
  const json::Value& edges = value.at ("edges");
  if (!nodes.isArray () || !edges.isArray ())
    throw json::Error ("graph: \"nodes\" and \"edges\" must be arrays");
  for (std::size_t v = 0; v < nodes.size (); ++v)
  {
    const json::Value& n = nodes[v];
    if (n.at ("id").asInt () != static_cast<long long> (v))
      throw json::Error ("graph: node " + std::to_string (v) + " has id " +
                         std::to_string (n.at ("id").asInt ()));
    FeatureGraph::Node node;
    node.position = vec3 (n.at ("position"), "node " + std::to_string (v) + " position");
    graph.nodes.push_back (node);
  }
  std::vector<float> lengths, curvatures;
  double segment_sum = 0.0;
  std::size_t segments = 0;
  for (std::size_t e = 0; e < edges.size (); ++e)
  {
    const json::Value& j = edges[e];
    const std::string name = "edge " + std::to_string (e);
    if (j.at ("id").asInt () != static_cast<long long> (e))
      throw json::Error ("graph: " + name + " has id " + std::to_string (j.at ("id").asInt ()));
    FeatureGraph::Edge edge;
    const long long source = j.at ("source").asInt (), target = j.at ("target").asInt ();
    if (source < 0 || target < 0 || source >= static_cast<long long> (graph.nodes.size ()) ||
        target >= static_cast<long long> (graph.nodes.size ()))
      throw json::Error ("graph: " + name + " refers to a missing node");
    edge.source = static_cast<int> (source);
    edge.target = static_cast<int> (target);
    lengths.push_back (static_cast<float> (j.at ("length").asNumber ()));
    curvatures.push_back (static_cast<float> (j.at ("curvature").asNumber ()));
    edge.curvature = curvatures.back ();
    if (const json::Value* kind = j.find ("kind"))
      edge.kind = kind->asInt () >= 0 ? 1 : -1;
    else
      edge.kind = edge.curvature >= 0.0f ? 1 : -1;
    const json::Value& polyline = j.at ("polyline");
    if (!polyline.isArray ())
      throw json::Error ("graph: " + name + " polyline must be an array");
    for (std::size_t k = 0; k < polyline.size (); ++k)
      edge.polyline.push_back (vec3 (polyline[k], name + " polyline point"));
    if (edge.polyline.size () < 2)
    {
      edge.polyline.clear ();
      edge.polyline.push_back (graph.nodes[edge.source].position);
      edge.polyline.push_back (graph.nodes[edge.target].position);
    }
    for (std::size_t k = 1; k < edge.polyline.size (); ++k)
    {
      segment_sum += (edge.polyline[k] - edge.polyline[k - 1]).norm ();
      ++segments;
    }
    edge.indices.assign (edge.polyline.size (), -1);
    graph.edges.push_back (std::move (edge));
  }
  if (!(tangent_length > 0.0f))
    tangent_length = segments ? 4.0f * static_cast<float> (segment_sum / static_cast<double> (segments)) : 1.0f;
  graph.updateAttributes (tangent_length);
  for (std::size_t e = 0; e < graph.edges.size (); ++e)
    graph.edges[e].length = lengths[e];
  return (graph);
}

namespace
{

bool
writeAtomically (const std::string& path, const std::string& text, std::string* error)
{
  const std::string tmp = path + ".tmp." + std::to_string (static_cast<long> (::getpid ()));
  {
    std::ofstream out (tmp, std::ios::binary | std::ios::trunc);
    if (!out)
    {
      if (error)
        *error = path + ": cannot open for writing";
      return (false);
    }
    out << text;
    out.flush ();
    if (!out)
    {
      if (error)
        *error = path + ": write failed";
      out.close ();
      std::remove (tmp.c_str ());
      return (false);
    }
  }
  if (std::rename (tmp.c_str (), path.c_str ()) != 0)
  {
    if (error)
      *error = path + ": cannot rename the temporary file into place";
    std::remove (tmp.c_str ());
    return (false);
  }
  return (true);
}

} // namespace

///////////////////////////////////////////////////////////////////////////////////////////
bool
saveGraphJson (const std::string& path, const FeatureGraph& graph, std::string* error)
{
  return (writeAtomically (path, graphToJson (graph).dump (2) + "\n", error));
}

///////////////////////////////////////////////////////////////////////////////////////////
std::string
graphToPly (const FeatureGraph& graph)
{
  std::size_t vertices = graph.nodes.size (), segments = 0;
  for (const auto& edge : graph.edges)
  {
    const std::size_t n = edge.polyline.size ();
    vertices += n >= 2 ? n - 2 : 0;
    segments += n >= 2 ? n - 1 : 0;
  }
  std::ostringstream out;
  out.imbue (std::locale::classic ());
  out << "ply\n"
      << "format ascii 1.0\n"
      << "comment pcl_subsym feature graph: " << graph.nodes.size () << " nodes, "
      << graph.edges.size () << " edges; nodes white, ridges red, valleys blue\n"
      << "element vertex " << vertices << "\n"
      << "property float x\nproperty float y\nproperty float z\n"
      << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
      << "element edge " << segments << "\n"
      << "property int vertex1\nproperty int vertex2\n"
      << "end_header\n";
  out << std::setprecision (std::numeric_limits<float>::max_digits10);
  for (const auto& node : graph.nodes)
    out << node.position[0] << " " << node.position[1] << " " << node.position[2]
        << " 255 255 255\n";
  for (const auto& edge : graph.edges)
  {
    const char* colour = edge.kind >= 0 ? " 255 0 0\n" : " 0 0 255\n";
    for (std::size_t k = 1; k + 1 < edge.polyline.size (); ++k)
      out << edge.polyline[k][0] << " " << edge.polyline[k][1] << " " << edge.polyline[k][2]
          << colour;
  }
  std::size_t next = graph.nodes.size ();
  for (const auto& edge : graph.edges)
  {
    const std::size_t n = edge.polyline.size ();
    if (n < 2)
      continue;
    std::size_t prev = static_cast<std::size_t> (edge.source);
    for (std::size_t k = 1; k + 1 < n; ++k)
    {
      out << prev << " " << next << "\n";
      prev = next++;
    }
    out << prev << " " << edge.target << "\n";
  }
  return (out.str ());
}

///////////////////////////////////////////////////////////////////////////////////////////
bool
saveGraphPly (const std::string& path, const FeatureGraph& graph, std::string* error)
{
  return (writeAtomically (path, graphToPly (graph), error));
}

namespace detail
{

///////////////////////////////////////////////////////////////////////////////////////////
void
groupRadiusAdjacency (const std::vector<Eigen::Vector3f>& positions, const std::vector<int>& groups,
                      float radius, std::vector<std::vector<int>>& neighbours)
{
  neighbours.assign (positions.size (), {});
  if (positions.empty () || !(radius > 0.0f))
    return;
  const Grid grid (positions, radius);
  const float r2 = radius * radius;
  for (std::size_t i = 0; i < positions.size (); ++i)
  {
    grid.forEachNear (positions[i], [&] (int j) {
      if (j != static_cast<int> (i) && groups[j] == groups[i] &&
          (positions[j] - positions[i]).squaredNorm () <= r2)
        neighbours[i].push_back (j);
    });
    std::sort (neighbours[i].begin (), neighbours[i].end ());
  }
}

} // namespace detail
} // namespace pcl_subsym

#ifndef PCL_NO_PRECOMPILE
#define PCL_SUBSYM_SKELETON_XYZ_TYPES                                                    \
  (pcl::PointXYZ)(pcl::PointXYZI)(pcl::PointXYZRGB)(pcl::PointXYZRGBA)(pcl::PointNormal) \
  (pcl::PointXYZRGBNormal)(pcl::PointXYZINormal)
#define PCL_SUBSYM_SKELETON_INSTANTIATE_IMPL(r, data, T) PCL_SUBSYM_INSTANTIATE_buildCreaseSkeleton (T)
BOOST_PP_SEQ_FOR_EACH (PCL_SUBSYM_SKELETON_INSTANTIATE_IMPL, _, PCL_SUBSYM_SKELETON_XYZ_TYPES)
#endif // PCL_NO_PRECOMPILE
