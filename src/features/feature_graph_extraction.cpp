/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * FeatureGraphExtraction: the feature graph from a crease skeleton, as the named steps of
 * the class documentation (gap closing, nodes and edges, pruning, corners, unresolved
 * steps, node positions, polylines). Each step is a method of GraphBuilder, which holds
 * the working graph between them.
 */
#include <pcl_subsym/features/feature_graph.h>

#include "point_grid.h"

#include <pcl/console/print.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>
#include <unordered_set>
#include <utility>

namespace pcl_subsym
{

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
{}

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
  for (std::size_t k = 1; k < in.size (); ++k) {
    const float gap = std::log (in[k] / in[k - 1]);
    if (gap > widest) {
      widest = gap;
      best = std::sqrt (in[k] * in[k - 1]);
    }
  }
  return best;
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
    for (const float factor : {0.5f, -0.53f}) {
      for (std::size_t k = 1; k + 1 < n; ++k)
        next[k] = polyline[k] + factor * (0.5f * (polyline[k - 1] + polyline[k + 1]) - polyline[k]);
      polyline.swap (next);
      next.front () = polyline.front ();
      next.back () = polyline.back ();
    }
}

/** \brief False (with PCL_ERROR) when the skeleton's arrays disagree in size, a neighbour
  * id is out of range or a position is not finite. */
bool
checkSkeleton (const CreaseSkeleton& s, const std::string& name)
{
  const std::size_t m = s.size ();
  if (s.positions.size () != m || s.kinds.size () != m || s.kmax.size () != m || s.components.size () != m ||
      s.neighbours.size () != m || (!s.centres.empty () && s.centres.size () != m)) {
    PCL_ERROR ("[pcl_subsym::%s::compute] Inconsistent skeleton (array sizes differ)!\n", name.c_str ());
    return (false);
  }
  for (const auto& list : s.neighbours)
    for (const int j : list)
      if (j < 0 || static_cast<std::size_t> (j) >= m) {
        PCL_ERROR ("[pcl_subsym::%s::compute] Skeleton neighbour id %d out of range!\n", name.c_str (), j);
        return (false);
      }
  for (const auto* list : {&s.positions, &s.centres})
    for (const auto& p : *list)
      if (!p.allFinite ()) {
        PCL_ERROR ("[pcl_subsym::%s::compute] Non-finite skeleton position!\n", name.c_str ());
        return (false);
      }
  return (true);
}

/** \brief The skeleton radius, else the mean distance of adjacent crease points. */
float
skeletonScale (const CreaseSkeleton& s)
{
  if (s.radius > 0.0f)
    return (s.radius);
  double sum = 0.0;
  std::size_t count = 0;
  for (std::size_t i = 0; i < s.size (); ++i)
    for (const int j : s.neighbours[i]) {
      sum += (s.positions[i] - s.positions[j]).norm ();
      ++count;
    }
  return (count ? static_cast<float> (sum / static_cast<double> (count)) : 0.0f);
}

/** \brief The lengths in force, defaults resolved (see the setters' documentation). */
struct Lengths
{
  float radius = 0.0f;       // skeleton radius
  float min_edge = 0.0f;     // pruning length
  float join = 0.0f;         // gap closing distance (0 = off)
  float contract = 0.0f;     // nominal bridge length
  float merge = 0.0f;        // nominal step merge distance (0 = off)
  float corner_reach = 0.0f; // chord length measuring a corner's turn
  float corner_angle = 0.0f; // turn that makes a corner (0 = off)
  float tangent = 0.0f;      // arm / tangent fitting length
};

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

/** \brief The working graph of FeatureGraphExtraction::compute and its steps. Nodes and
  * edges are only ever marked dead, never erased, so ids stay valid between steps. */
class GraphBuilder
{
public:
  GraphBuilder (const CreaseSkeleton& s, const Lengths& lengths)
    : s_ (s), pos_ (s.centres.empty () ? s.positions : s.centres), l_ (lengths), m_ (s.size ())
  {
    buildAdjacency ();
  }

  /** Step 1: line ends to the nearest point of another line within the join distance. */
  void
  closeGaps ();
  /** Step 2: nodes at clusters of special points, edges along the chains between them. */
  void
  traceNodesAndEdges ();
  /** Step 3: pruning and contraction until nothing changes. */
  void
  prune ();
  /** Step 3b: nodes where a line turns by more than the corner angle. True if any. */
  bool
  splitAtCorners ();
  /** Step 3c: ridge-only and valley-only nodes of one unresolved step merged. True if any. */
  bool
  mergeSteps ();
  /** Edge lengths measured again (after 3b / 3c moved nodes). */
  void
  remeasure ();
  /** Step 4: node positions (crossings refined onto their arms' intersection). */
  void
  placeNodes (bool refine);
  /** Steps 5 and 6: the FeatureGraph of the alive nodes and edges. */
  void
  emit (FeatureGraph& graph, int smoothing_iterations) const;

  float
  bridgeThreshold () const
  {
    return bridge_threshold_;
  }
  float
  mergeThreshold () const
  {
    return merge_threshold_;
  }

private:
  void
  buildAdjacency ();
  Eigen::Vector3f
  endDirection (int i) const;
  void
  ownStretch (int i, float reach, std::unordered_set<int>& own) const;
  void
  trace (int node, int from, int first, std::vector<char>& visited);
  void
  centroid (WorkNode& node) const;
  void
  edgeLength (WorkEdge& e) const;
  void
  recount ();
  std::vector<int>
  byLength () const;
  float
  bridgeGap () const;
  bool
  dissolveDegreeTwoNodes ();
  bool
  removeShortEnds ();
  bool
  contractBridges ();
  float
  mergedExtent (const WorkNode& a, const WorkEdge& e, const WorkNode& b) const;
  bool
  splitEdgeAtCorners (std::size_t ei);
  void
  stepPairs (std::vector<std::tuple<float, int, int>>& pairs);
  void
  armPoints (const WorkEdge& e, int v, std::vector<Eigen::Vector3f>& out) const;
  void
  refineCrossing (int v);
  void
  trimmedRange (const WorkEdge& e, std::size_t& first, std::size_t& last) const;

  const CreaseSkeleton& s_;
  const std::vector<Eigen::Vector3f>& pos_;
  const Lengths l_;
  const std::size_t m_;
  std::vector<std::vector<int>> nb_; // symmetric skeleton adjacency (plus gap links)
  std::vector<char> special_;        // node points: degree != 2 or next to another kind
  std::vector<int> node_of_;         // skeleton id -> node of step 2
  std::vector<WorkNode> nodes_;
  std::vector<WorkEdge> edges_;
  std::vector<int> degree_;                // alive edge ends per node (recount)
  std::vector<std::vector<int>> incident_; // alive edges per node (recount)
  std::vector<Eigen::Vector3f> node_position_;
  float bridge_threshold_ = 0.0f;
  float merge_threshold_ = 0.0f;
};

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::buildAdjacency ()
{
  // Symmetric, without self links.
  nb_.assign (m_, {});
  for (std::size_t i = 0; i < m_; ++i)
    for (const int j : s_.neighbours[i])
      if (j != static_cast<int> (i)) {
        nb_[i].push_back (j);
        nb_[j].push_back (static_cast<int> (i));
      }
  for (auto& list : nb_) {
    std::sort (list.begin (), list.end ());
    list.erase (std::unique (list.begin (), list.end ()), list.end ());
  }
}

///////////////////////////////////////////////////////////////////////////////////////////
Eigen::Vector3f
GraphBuilder::endDirection (int i) const
{
  // From the first point at least half a radius back along the line (zero for an
  // isolated point).
  Eigen::Vector3f ahead = Eigen::Vector3f::Zero ();
  if (nb_[i].size () != 1)
    return (ahead);
  int prev = i, cur = nb_[i][0];
  while (nb_[cur].size () == 2 && (pos_[cur] - pos_[i]).norm () < 0.5f * l_.radius) {
    const int next = nb_[cur][0] == prev ? nb_[cur][1] : nb_[cur][0];
    prev = cur;
    cur = next;
  }
  ahead = pos_[i] - pos_[cur];
  if (ahead.norm () > 0.0f)
    ahead.normalize ();
  return (ahead);
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::ownStretch (int i, float reach, std::unordered_set<int>& own) const
{
  own.clear ();
  std::vector<std::pair<int, float>> stack (1, {i, 0.0f});
  own.insert (i);
  while (!stack.empty ()) {
    const auto [q, d] = stack.back ();
    stack.pop_back ();
    for (const int r : nb_[q]) {
      const float dr = d + (pos_[r] - pos_[q]).norm ();
      if (dr <= reach && own.insert (r).second)
        stack.emplace_back (r, dr);
    }
  }
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::closeGaps ()
{
  const float join = l_.join;
  if (!(join > 0.0f))
    return;
  const Grid grid (pos_, join);
  const float join2 = join * join, r2 = l_.radius * l_.radius;
  std::vector<std::pair<int, int>> links;
  std::unordered_set<int> own;
  for (std::size_t i = 0; i < m_; ++i) {
    if (nb_[i].size () > 1)
      continue;
    const Eigen::Vector3f ahead = endDirection (static_cast<int> (i));
    // Points of the line itself within twice the join distance along it are not targets
    // (the end would link back onto its own last stretch); farther points of the same
    // line are: a traced line that turns a corner and stops short of its own start
    // closes there.
    ownStretch (static_cast<int> (i), 2.0f * join, own);
    int best = -1;
    float best_d2 = join2;
    grid.forEachNear (pos_[i], [&] (int j) {
      if (own.count (j))
        return;
      const Eigen::Vector3f link = pos_[j] - pos_[i];
      const float d2 = link.squaredNorm ();
      if (d2 > r2 && !ahead.isZero () && link.dot (ahead) < 0.5f * std::sqrt (d2))
        return;
      if (d2 < best_d2 || (d2 == best_d2 && best >= 0 && j < best)) {
        best = j;
        best_d2 = d2;
      }
    });
    if (best >= 0)
      links.emplace_back (static_cast<int> (i), best);
  }
  for (const auto& l : links) {
    if (std::find (nb_[l.first].begin (), nb_[l.first].end (), l.second) != nb_[l.first].end ())
      continue;
    nb_[l.first].push_back (l.second);
    nb_[l.second].push_back (l.first);
  }
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::trace (int node, int from, int first, std::vector<char>& visited)
{
  WorkEdge e;
  e.a = node;
  int prev = from, cur = first;
  while (!special_[cur]) {
    visited[cur] = 1;
    e.points.push_back (cur);
    const int next = nb_[cur][0] == prev ? nb_[cur][1] : nb_[cur][0];
    prev = cur;
    cur = next;
  }
  e.b = node_of_[cur];
  e.kind = s_.kinds[e.points.front ()];
  edges_.push_back (std::move (e));
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::traceNodesAndEdges ()
{
  // Special points: degree != 2, or next to a point of another kind. Their connected
  // clusters are the nodes.
  special_.assign (m_, 0);
  for (std::size_t i = 0; i < m_; ++i) {
    special_[i] = nb_[i].size () != 2 ? 1 : 0;
    for (const int j : nb_[i])
      if (s_.kinds[j] != s_.kinds[i])
        special_[i] = 1;
  }
  node_of_.assign (m_, -1);
  for (std::size_t i = 0; i < m_; ++i) {
    if (!special_[i] || node_of_[i] >= 0)
      continue;
    const int id = static_cast<int> (nodes_.size ());
    nodes_.emplace_back ();
    std::vector<int> stack (1, static_cast<int> (i));
    node_of_[i] = id;
    while (!stack.empty ()) {
      const int q = stack.back ();
      stack.pop_back ();
      nodes_[id].members.push_back (q);
      for (const int r : nb_[q])
        if (special_[r] && node_of_[r] < 0) {
          node_of_[r] = id;
          stack.push_back (r);
        }
    }
    std::sort (nodes_[id].members.begin (), nodes_[id].members.end ());
  }

  std::vector<char> visited (m_, 0);
  const std::size_t cluster_nodes = nodes_.size ();
  for (std::size_t v = 0; v < cluster_nodes; ++v)
    for (const int p : nodes_[v].members)
      for (const int x : nb_[p])
        if (!special_[x] && !visited[x])
          trace (static_cast<int> (v), p, x, visited);
  // Closed loops without a node: a node at the loop's lowest point.
  for (std::size_t i = 0; i < m_; ++i) {
    if (special_[i] || visited[i])
      continue;
    special_[i] = 1;
    node_of_[i] = static_cast<int> (nodes_.size ());
    nodes_.emplace_back ();
    nodes_.back ().members.push_back (static_cast<int> (i));
    visited[i] = 1;
    trace (node_of_[i], static_cast<int> (i), nb_[i][0], visited);
  }
  for (auto& node : nodes_)
    centroid (node);
  for (auto& e : edges_)
    edgeLength (e);
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::centroid (WorkNode& node) const
{
  Eigen::Vector3d c = Eigen::Vector3d::Zero ();
  for (const int q : node.members)
    c += pos_[q].cast<double> ();
  node.centroid = (c / static_cast<double> (node.members.size ())).cast<float> ();
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::edgeLength (WorkEdge& e) const
{
  Eigen::Vector3f prev = nodes_[e.a].centroid;
  double length = 0.0;
  for (const int q : e.points) {
    length += (pos_[q] - prev).norm ();
    prev = pos_[q];
  }
  length += (nodes_[e.b].centroid - prev).norm ();
  e.length = static_cast<float> (length);
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::remeasure ()
{
  for (auto& e : edges_)
    if (e.alive)
      edgeLength (e);
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::recount ()
{
  degree_.assign (nodes_.size (), 0);
  incident_.assign (nodes_.size (), {});
  for (std::size_t e = 0; e < edges_.size (); ++e) {
    if (!edges_[e].alive)
      continue;
    ++degree_[edges_[e].a];
    ++degree_[edges_[e].b];
    incident_[edges_[e].a].push_back (static_cast<int> (e));
    incident_[edges_[e].b].push_back (static_cast<int> (e));
  }
}

///////////////////////////////////////////////////////////////////////////////////////////
std::vector<int>
GraphBuilder::byLength () const
{
  std::vector<int> order;
  for (std::size_t e = 0; e < edges_.size (); ++e)
    if (edges_[e].alive)
      order.push_back (static_cast<int> (e));
  std::stable_sort (order.begin (), order.end (), [&] (int x, int y) { return edges_[x].length < edges_[y].length; });
  return (order);
}

///////////////////////////////////////////////////////////////////////////////////////////
float
GraphBuilder::bridgeGap () const
{
  // The contraction length moved into the widest gap of the bridge candidates' lengths
  // within a factor √2 of it. A repeated structure's bridges (a window's reveal corners)
  // have nearly one length; a threshold that falls among them contracts some instances'
  // bridges and not others', and the instances' graphs no longer match.
  std::vector<float> lengths;
  for (const auto& edge : edges_)
    if (edge.alive && edge.a != edge.b && degree_[edge.a] >= 2 && degree_[edge.b] >= 2)
      lengths.push_back (edge.length);
  return thresholdInWidestGap (lengths, l_.contract, l_.min_edge);
}

///////////////////////////////////////////////////////////////////////////////////////////
bool
GraphBuilder::dissolveDegreeTwoNodes ()
{
  // Degree-2 nodes between two different edges of the same kind: the edges are joined.
  bool changed = false;
  recount ();
  for (std::size_t v = 0; v < nodes_.size (); ++v) {
    if (!nodes_[v].alive || nodes_[v].corner || degree_[v] != 2 || incident_[v].size () != 2)
      continue;
    const int e1 = incident_[v][0], e2 = incident_[v][1];
    if (e1 == e2 || edges_[e1].kind != edges_[e2].kind)
      continue;
    WorkEdge& f = edges_[e1];
    WorkEdge& g = edges_[e2];
    const int vv = static_cast<int> (v);
    if (f.a == vv) {
      std::reverse (f.points.begin (), f.points.end ());
      std::swap (f.a, f.b);
    }
    if (g.b == vv) {
      std::reverse (g.points.begin (), g.points.end ());
      std::swap (g.a, g.b);
    }
    // Keep the node's crease point that makes the shortest detour between the two edges
    // (not a stub of a pruned spur).
    const Eigen::Vector3f a = f.points.empty () ? nodes_[f.a].centroid : pos_[f.points.back ()];
    const Eigen::Vector3f b = g.points.empty () ? nodes_[g.b].centroid : pos_[g.points.front ()];
    int best = nodes_[v].members.front ();
    float best_detour = std::numeric_limits<float>::max ();
    for (const int q : nodes_[v].members) {
      const float detour = (pos_[q] - a).norm () + (b - pos_[q]).norm ();
      if (detour < best_detour) {
        best = q;
        best_detour = detour;
      }
    }
    f.points.push_back (best);
    f.points.insert (f.points.end (), g.points.begin (), g.points.end ());
    f.b = g.b;
    g.alive = false;
    nodes_[v].alive = false;
    std::replace (incident_[g.b].begin (), incident_[g.b].end (), e2, e1);
    incident_[v].clear ();
    degree_[v] = 0;
    edgeLength (f);
    changed = true;
  }
  return (changed);
}

///////////////////////////////////////////////////////////////////////////////////////////
bool
GraphBuilder::removeShortEnds ()
{
  // Spurs, short loops and short isolated edges, shortest first, on live degrees.
  bool changed = false;
  recount ();
  for (const int e : byLength ()) {
    WorkEdge& edge = edges_[e];
    // A loop shorter than the bridge length (a circle of radius below half a fit radius,
    // e.g. left where a corner's short creases were contracted) is not resolved, and
    // neither is a spur at a crossing shorter than it: a crease below the curvature
    // resolution is traced at some copies of a pattern and not at others (a window's
    // reveal corner, where the trace of the glass valley stopped short of the corner
    // node), just like a bridge.
    const bool spur = edge.a != edge.b && ((degree_[edge.a] == 1) != (degree_[edge.b] == 1));
    if (!edge.alive || edge.length >= (edge.a == edge.b || spur ? std::max (l_.contract, l_.min_edge) : l_.min_edge))
      continue;
    if (edge.a == edge.b) {
      edge.alive = false;
      degree_[edge.a] -= 2;
      changed = true;
      continue;
    }
    const int da = degree_[edge.a], db = degree_[edge.b];
    if (da == 1 && db == 1) {
      edge.alive = false;
      nodes_[edge.a].alive = nodes_[edge.b].alive = false;
      degree_[edge.a] = degree_[edge.b] = 0;
      changed = true;
    }
    else if ((da == 1 && db >= 3) || (db == 1 && da >= 3)) {
      const int free_node = da == 1 ? edge.a : edge.b;
      const int kept_node = da == 1 ? edge.b : edge.a;
      edge.alive = false;
      nodes_[free_node].alive = false;
      degree_[free_node] = 0;
      --degree_[kept_node];
      changed = true;
    }
  }
  return (changed);
}

///////////////////////////////////////////////////////////////////////////////////////////
float
GraphBuilder::mergedExtent (const WorkNode& a, const WorkEdge& e, const WorkNode& b) const
{
  // The largest distance of the merged node's points from their centroid.
  Eigen::Vector3d c = Eigen::Vector3d::Zero ();
  std::size_t count = 0;
  for (const auto* list : {&a.members, &e.points, &b.members})
    for (const int q : *list) {
      c += pos_[q].cast<double> ();
      ++count;
    }
  const Eigen::Vector3f centre = (c / static_cast<double> (count)).cast<float> ();
  float extent = 0.0f;
  for (const auto* list : {&a.members, &e.points, &b.members})
    for (const int q : *list)
      extent = std::max (extent, (pos_[q] - centre).norm ());
  return (extent);
}

///////////////////////////////////////////////////////////////////////////////////////////
bool
GraphBuilder::contractBridges ()
{
  // Short edges between two nodes that are not free ends (crossings, and the degree-2
  // nodes where a ridge meets a valley) are contracted, shortest first. The threshold is
  // set once, when the first contraction pass starts. A contraction that would make a
  // node whose points spread farther than the bridge length from their centroid is not
  // made: in a tangle of short creases (noisy real scans) one contraction after another
  // would otherwise merge a whole neighbourhood into one hub of twenty edges.
  bool changed = false;
  recount ();
  if (!(bridge_threshold_ > 0.0f))
    bridge_threshold_ = bridgeGap ();
  for (const int e : byLength ()) {
    WorkEdge& edge = edges_[e];
    if (!edge.alive || edge.length >= bridge_threshold_ || edge.a == edge.b)
      continue;
    if (degree_[edge.a] < 2 || degree_[edge.b] < 2)
      continue;
    if (mergedExtent (nodes_[edge.a], edge, nodes_[edge.b]) > bridge_threshold_)
      continue;
    const int a = edge.a, b = edge.b;
    WorkNode& na = nodes_[a];
    na.members.insert (na.members.end (), edge.points.begin (), edge.points.end ());
    na.members.insert (na.members.end (), nodes_[b].members.begin (), nodes_[b].members.end ());
    std::sort (na.members.begin (), na.members.end ());
    na.corner = na.corner || nodes_[b].corner;
    nodes_[b].alive = false;
    edge.alive = false;
    auto& ia = incident_[a];
    for (const int f : incident_[b]) {
      if (f == e || !edges_[f].alive)
        continue;
      if (edges_[f].a == b)
        edges_[f].a = a;
      if (edges_[f].b == b)
        edges_[f].b = a;
      ia.push_back (f);
    }
    ia.erase (std::remove (ia.begin (), ia.end (), e), ia.end ());
    std::sort (ia.begin (), ia.end ());
    ia.erase (std::unique (ia.begin (), ia.end ()), ia.end ());
    degree_[a] = degree_[a] + degree_[b] - 2;
    degree_[b] = 0;
    incident_[b].clear ();
    centroid (na);
    for (const int f : ia)
      edgeLength (edges_[f]);
    changed = true;
  }
  return (changed);
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::prune ()
{
  bool changed = true;
  for (int round = 0; changed && round < 10000; ++round) {
    changed = dissolveDegreeTwoNodes ();
    changed = removeShortEnds () || changed;
    if (changed)
      continue;
    changed = contractBridges ();
  }
  recount ();
}

///////////////////////////////////////////////////////////////////////////////////////////
bool
GraphBuilder::splitAtCorners ()
{
  // Below the curvature resolution the short crease that meets a line at its corner (a
  // reveal's corner) is lost or kept depending on the sampling; the corner stays, so a
  // node there is there either way.
  if (!(l_.corner_angle > 0.0f && l_.corner_reach > 0.0f))
    return (false);
  recount ();
  bool restructured = false;
  const std::size_t edge_count = edges_.size ();
  for (std::size_t ei = 0; ei < edge_count; ++ei)
    if (edges_[ei].alive)
      restructured = splitEdgeAtCorners (ei) || restructured;
  return (restructured);
}

///////////////////////////////////////////////////////////////////////////////////////////
/** \brief The corners of the line q (indices), sharpest first and none within reach of
  * another or of a line end. cosine[k] is the turn at k between the chords from reach
  * back to k and from k to reach ahead (2 = not measurable). */
std::vector<int>
findCorners (const std::vector<Eigen::Vector3f>& q, bool cyclic, float reach, float cos_corner)
{
  const int n = static_cast<int> (q.size ());
  std::vector<float> arc (n, 0.0f);
  for (int k = 1; k < n; ++k)
    arc[k] = arc[k - 1] + (q[k] - q[k - 1]).norm ();
  const float total = cyclic ? arc[n - 1] + (q[0] - q[n - 1]).norm () : arc[n - 1];
  if (total < (cyclic ? 4.0f : 2.0f) * reach)
    return {};
  auto walk = [&] (int k, int step) {
    float travelled = 0.0f;
    int j = k;
    for (int count = 0; count < n; ++count) {
      int next = j + step;
      if (cyclic)
        next = (next + n) % n;
      else if (next < 0 || next >= n)
        return (-1);
      travelled += (q[next] - q[j]).norm ();
      j = next;
      if (travelled >= reach)
        return (j);
    }
    return (-1);
  };
  std::vector<float> cosine (n, 2.0f);
  for (int k = cyclic ? 0 : 1; k < (cyclic ? n : n - 1); ++k) {
    const int back = walk (k, -1), ahead = walk (k, 1);
    if (back < 0 || ahead < 0)
      continue;
    const Eigen::Vector3f d1 = q[k] - q[back], d2 = q[ahead] - q[k];
    if (d1.norm () <= 0.0f || d2.norm () <= 0.0f)
      continue;
    cosine[k] = d1.normalized ().dot (d2.normalized ());
  }
  std::vector<int> order;
  for (int k = 0; k < n; ++k)
    if (cosine[k] < cos_corner)
      order.push_back (k);
  std::stable_sort (order.begin (), order.end (), [&] (int x, int y) { return cosine[x] < cosine[y]; });
  std::vector<int> corners;
  for (const int k : order) {
    bool free = true;
    for (const int c : corners) {
      float d = std::abs (arc[k] - arc[c]);
      if (cyclic)
        d = std::min (d, total - d);
      free = free && d >= reach;
    }
    if (free)
      corners.push_back (k);
  }
  std::sort (corners.begin (), corners.end ());
  return (corners);
}

///////////////////////////////////////////////////////////////////////////////////////////
bool
GraphBuilder::splitEdgeAtCorners (std::size_t ei)
{
  const int a = edges_[ei].a, b = edges_[ei].b;
  // A loop alone at its node is walked cyclically through the node (its crease point
  // nearest the centroid), which may move to one of the loop's corners.
  const bool cyclic = a == b && degree_[a] == 2;
  std::vector<int> id;
  std::vector<Eigen::Vector3f> q;
  int through = -1;
  if (cyclic) {
    float best = std::numeric_limits<float>::max ();
    for (const int p : nodes_[a].members)
      if ((pos_[p] - nodes_[a].centroid).squaredNorm () < best) {
        best = (pos_[p] - nodes_[a].centroid).squaredNorm ();
        through = p;
      }
  }
  id.push_back (through);
  q.push_back (cyclic ? pos_[through] : nodes_[a].centroid);
  for (const int p : edges_[ei].points) {
    id.push_back (p);
    q.push_back (pos_[p]);
  }
  if (!cyclic) {
    id.push_back (-1);
    q.push_back (nodes_[b].centroid);
  }
  const int n = static_cast<int> (q.size ());
  if (n < 3)
    return (false);
  const std::vector<int> corners = findCorners (q, cyclic, l_.corner_reach, std::cos (l_.corner_angle));
  if (corners.empty ())
    return (false);
  // The pieces between consecutive corners (cyclic: starting at the first corner, which
  // becomes the loop's node).
  std::vector<int> cut;
  if (cyclic) {
    const int start = corners.front ();
    nodes_[a].members.assign (1, id[start]);
    nodes_[a].corner = true;
    centroid (nodes_[a]);
    cut = corners;
    cut.push_back (start + n);
  }
  else {
    cut.push_back (0);
    cut.insert (cut.end (), corners.begin (), corners.end ());
    cut.push_back (n - 1);
  }
  std::vector<int> node_at (cut.size (), -1);
  node_at.front () = a;
  node_at.back () = cyclic ? a : b;
  for (std::size_t c = 1; c + 1 < cut.size (); ++c) {
    WorkNode corner;
    corner.members.push_back (id[cut[c] % n]);
    corner.corner = true;
    centroid (corner);
    node_at[c] = static_cast<int> (nodes_.size ());
    nodes_.push_back (std::move (corner));
  }
  const int kind = edges_[ei].kind;
  for (std::size_t c = 0; c + 1 < cut.size (); ++c) {
    WorkEdge piece;
    piece.a = node_at[c];
    piece.b = node_at[c + 1];
    piece.kind = kind;
    for (int k = cut[c] + 1; k < cut[c + 1]; ++k)
      piece.points.push_back (id[k % n]);
    if (c == 0)
      edges_[ei] = std::move (piece);
    else
      edges_.push_back (std::move (piece));
  }
  return (true);
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::stepPairs (std::vector<std::tuple<float, int, int>>& pairs)
{
  // Candidates: alive nodes whose edges are all ridges (mask 1) or all valleys (mask 2);
  // border lines (kind 0, mask 4) are not steps.
  std::vector<int> mask (nodes_.size (), 0);
  for (const auto& e : edges_)
    if (e.alive) {
      const int bit = e.kind > 0 ? 1 : (e.kind < 0 ? 2 : 4);
      mask[e.a] |= bit;
      mask[e.b] |= bit;
    }
  std::vector<int> candidates;
  std::vector<Eigen::Vector3f> where;
  for (std::size_t v = 0; v < nodes_.size (); ++v)
    if (nodes_[v].alive && degree_[v] > 0 && (mask[v] == 1 || mask[v] == 2)) {
      candidates.push_back (static_cast<int> (v));
      where.push_back (nodes_[v].centroid);
    }
  if (candidates.empty ())
    return;
  // The distance in force: the merge distance moved into the widest gap of the candidate
  // pairs' distances near it (a window's rim and glass corners all lie one reveal depth
  // apart, which can be close to the merge distance).
  const Grid grid (where, std::sqrt (2.0f) * l_.merge);
  std::vector<float> distances;
  for (std::size_t i = 0; i < candidates.size (); ++i)
    grid.forEachNear (where[i], [&] (int j) {
      const int u = candidates[i], v = candidates[j];
      if (u < v && mask[u] != mask[v])
        distances.push_back ((where[i] - where[j]).norm ());
    });
  merge_threshold_ = thresholdInWidestGap (distances, l_.merge, 0.0f);
  for (std::size_t i = 0; i < candidates.size (); ++i)
    grid.forEachNear (where[i], [&] (int j) {
      const int u = candidates[i], v = candidates[j];
      if (u >= v || mask[u] == mask[v])
        return;
      const float d = (where[i] - where[j]).norm ();
      if (d >= merge_threshold_)
        return;
      for (const int e : incident_[u])
        if (edges_[e].a == v || edges_[e].b == v)
          return;
      pairs.emplace_back (d, u, v);
    });
}

///////////////////////////////////////////////////////////////////////////////////////////
bool
GraphBuilder::mergeSteps ()
{
  // A ridge and a valley closer than the curvature fit diameter are the two sides of one
  // step whose crease between them (a reveal's corner) the fit does not resolve, so their
  // feature points coincide. Nodes of one kind are never merged (the valleys around
  // neighbouring keys stay apart). Closest pairs first.
  merge_threshold_ = l_.merge;
  if (!(l_.merge > 0.0f))
    return (false);
  recount ();
  std::vector<std::tuple<float, int, int>> pairs;
  stepPairs (pairs);
  std::sort (pairs.begin (), pairs.end ());
  std::vector<char> merged (nodes_.size (), 0);
  bool restructured = false;
  for (const auto& pr : pairs) {
    const int u = std::get<1> (pr), v = std::get<2> (pr);
    if (merged[u] || merged[v])
      continue;
    merged[u] = merged[v] = 1;
    WorkNode& nu = nodes_[u];
    nu.members.insert (nu.members.end (), nodes_[v].members.begin (), nodes_[v].members.end ());
    std::sort (nu.members.begin (), nu.members.end ());
    nu.corner = nu.corner || nodes_[v].corner;
    nodes_[v].alive = false;
    for (const int e : incident_[v]) {
      if (edges_[e].a == v)
        edges_[e].a = u;
      if (edges_[e].b == v)
        edges_[e].b = u;
    }
    centroid (nu);
    restructured = true;
  }
  return (restructured);
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::armPoints (const WorkEdge& e, int v, std::vector<Eigen::Vector3f>& out) const
{
  // The points of edge e within the tangent length of node v, from v outwards.
  out.clear ();
  const bool forward = e.a == v;
  const std::size_t n = e.points.size ();
  Eigen::Vector3f prev = nodes_[v].centroid;
  float arc = 0.0f;
  for (std::size_t k = 0; k < n; ++k) {
    const Eigen::Vector3f& p = pos_[e.points[forward ? k : n - 1 - k]];
    arc += (p - prev).norm ();
    if (out.size () >= 2 && arc > l_.tangent)
      break;
    out.push_back (p);
    prev = p;
  }
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::refineCrossing (int v)
{
  // The least-squares intersection of the arms' lines (each fitted by PCA over the
  // tangent length), kept when well conditioned and within reach of the node's points.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero ();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero ();
  int lines = 0;
  std::vector<int> unique_edges = incident_[v];
  std::sort (unique_edges.begin (), unique_edges.end ());
  unique_edges.erase (std::unique (unique_edges.begin (), unique_edges.end ()), unique_edges.end ());
  std::vector<Eigen::Vector3f> arm;
  for (const int e : unique_edges) {
    const WorkEdge& edge = edges_[e];
    for (int side = 0; side < 2; ++side) {
      if ((side == 0 ? edge.a : edge.b) != v)
        continue;
      if (edge.a == edge.b && side == 1) {
        // A self-loop at a crossing: both ends are arms.
        WorkEdge reversed = edge;
        std::reverse (reversed.points.begin (), reversed.points.end ());
        armPoints (reversed, v, arm);
      }
      else
        armPoints (edge, v, arm);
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
    return;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (A);
  if (es.eigenvalues ()[0] < 0.05 * lines)
    return;
  const Eigen::Vector3f x = A.ldlt ().solve (rhs).cast<float> ();
  float reach = 2.0f * l_.radius;
  for (const int q : nodes_[v].members)
    reach = std::max (reach, 2.0f * (pos_[q] - nodes_[v].centroid).norm ());
  if (x.allFinite () && (x - nodes_[v].centroid).norm () <= reach)
    node_position_[v] = x;
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::placeNodes (bool refine)
{
  node_position_.resize (nodes_.size ());
  for (std::size_t v = 0; v < nodes_.size (); ++v)
    node_position_[v] = nodes_[v].centroid;
  if (!refine)
    return;
  for (std::size_t v = 0; v < nodes_.size (); ++v)
    if (nodes_[v].alive && degree_[v] >= 3)
      refineCrossing (static_cast<int> (v));
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::trimmedRange (const WorkEdge& e, std::size_t& first, std::size_t& last) const
{
  // Interior points behind a moved node (negative projection on the edge's direction
  // away from it) are trimmed, so the polyline does not fold back at crossings.
  first = 0;
  last = e.points.size ();
  if (e.a == e.b || e.points.empty ())
    return;
  const Eigen::Vector3f pa = node_position_[e.a], pb = node_position_[e.b];
  auto direction = [&] (bool from_a) {
    const std::size_t n = e.points.size ();
    Eigen::Vector3f sum = Eigen::Vector3f::Zero ();
    const Eigen::Vector3f origin = from_a ? pa : pb;
    float arc = 0.0f;
    Eigen::Vector3f prev = origin;
    for (std::size_t k = 0; k < n; ++k) {
      const Eigen::Vector3f& p = pos_[e.points[from_a ? k : n - 1 - k]];
      arc += (p - prev).norm ();
      if (k > 0 && arc > l_.tangent)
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
  while (first < last && (pos_[e.points[first]] - pa).dot (da) <= 0.0f)
    ++first;
  while (last > first && (pos_[e.points[last - 1]] - pb).dot (db) <= 0.0f)
    --last;
}

///////////////////////////////////////////////////////////////////////////////////////////
void
GraphBuilder::emit (FeatureGraph& graph, int smoothing_iterations) const
{
  // Alive nodes with edges, renumbered in order; each keeps the input index of its
  // crease point nearest its position.
  std::vector<int> new_id (nodes_.size (), -1);
  for (std::size_t v = 0; v < nodes_.size (); ++v) {
    if (!nodes_[v].alive || degree_[v] == 0)
      continue;
    new_id[v] = static_cast<int> (graph.nodes.size ());
    FeatureGraph::Node node;
    node.position = node_position_[v];
    int best = nodes_[v].members.front ();
    float best_d2 = std::numeric_limits<float>::max ();
    for (const int q : nodes_[v].members) {
      const float d2 = (pos_[q] - node.position).squaredNorm ();
      if (d2 < best_d2) {
        best = q;
        best_d2 = d2;
      }
    }
    node.point_index = s_.indices[best];
    graph.nodes.push_back (node);
  }
  for (const auto& e : edges_) {
    if (!e.alive)
      continue;
    FeatureGraph::Edge edge;
    edge.source = new_id[e.a];
    edge.target = new_id[e.b];
    edge.kind = e.kind;
    double ksum = 0.0;
    for (const int q : e.points)
      ksum += s_.kmax[q];
    edge.curvature = e.points.empty () ? 0.0f : static_cast<float> (ksum / static_cast<double> (e.points.size ()));
    std::size_t first, last;
    trimmedRange (e, first, last);
    edge.indices.push_back (graph.nodes[edge.source].point_index);
    edge.polyline.push_back (node_position_[e.a]);
    for (std::size_t k = first; k < last; ++k) {
      edge.indices.push_back (s_.indices[e.points[k]]);
      edge.polyline.push_back (pos_[e.points[k]]);
    }
    edge.indices.push_back (graph.nodes[edge.target].point_index);
    edge.polyline.push_back (node_position_[e.b]);
    smoothPolyline (edge.polyline, smoothing_iterations);
    graph.edges.push_back (std::move (edge));
  }
  graph.updateAttributes (l_.tangent);
}

} // namespace

///////////////////////////////////////////////////////////////////////////////////////////
bool
FeatureGraphExtraction::compute (FeatureGraph& graph)
{
  graph.clear ();
  used_min_edge_length_ = used_tangent_length_ = used_bridge_length_ = used_merge_distance_ = 0.0f;
  if (!skeleton_) {
    PCL_ERROR ("[pcl_subsym::%s::compute] No input skeleton given!\n", name_.c_str ());
    return (false);
  }
  if (!checkSkeleton (*skeleton_, name_))
    return (false);
  if (skeleton_->size () == 0)
    return (true);

  // The lengths in force, from the skeleton radius and the curvature resolution R.
  Lengths l;
  l.radius = skeletonScale (*skeleton_);
  l.min_edge = min_edge_length_ > 0.0f ? min_edge_length_ : 2.0f * l.radius;
  l.join = join_distance_ < 0.0f ? 0.0f : (join_distance_ > 0.0f ? join_distance_ : 2.5f * l.radius);
  const float resolution = resolution_ > 0.0f ? resolution_ : 1.5f * l.radius;
  l.contract = std::max (l.min_edge,
                         bridge_length_ < 0.0f ? 0.0f : (bridge_length_ > 0.0f ? bridge_length_ : 3.0f * resolution));
  l.merge = merge_distance_ < 0.0f ? 0.0f : (merge_distance_ > 0.0f ? merge_distance_ : 3.0f * resolution);
  l.corner_reach = corner_reach_ > 0.0f ? corner_reach_ : 2.0f * resolution;
  l.corner_angle = corner_angle_;
  l.tangent = tangent_length_ > 0.0f ? tangent_length_ : std::max (4.0f * l.radius, tangent_resolutions_ * resolution);
  used_min_edge_length_ = l.min_edge;
  used_tangent_length_ = l.tangent;
  used_bridge_length_ = l.contract;
  used_merge_distance_ = l.merge;

  GraphBuilder builder (*skeleton_, l);
  builder.closeGaps ();
  builder.traceNodesAndEdges ();
  builder.prune ();
  if (builder.bridgeThreshold () > 0.0f)
    used_bridge_length_ = builder.bridgeThreshold ();
  // 3b and 3c make the graph independent of whether a crease shorter than the curvature
  // resolution survived: where it survives it was contracted above; where it was lost,
  // the corners of the lines it joined become nodes and are merged, which gives the same
  // graph once pruning runs again.
  const bool corners = builder.splitAtCorners ();
  const bool steps = builder.mergeSteps ();
  if (l.merge > 0.0f)
    used_merge_distance_ = builder.mergeThreshold ();
  if (corners || steps) {
    builder.remeasure ();
    builder.prune ();
  }
  builder.placeNodes (refine_nodes_);
  builder.emit (graph, smoothing_iterations_);
  return (true);
}

} // namespace pcl_subsym
