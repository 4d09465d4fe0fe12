/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Corresponding points on the instances of a matched group (the start of stage 6): chain
 * alignment by turning, arc-length samples, and the reference subgraph's symmetries. See
 * discrete_samples.h.
 */
#include <pcl_subsym/subspace/discrete_samples.h>
#include <pcl_subsym/subspace/subspace_model.h>

#include <pcl/console/print.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>

namespace pcl_subsym
{

////////////////////////////////////////////////////////////////////////////////////////
namespace
{

double
polylineLength (const std::vector<Eigen::Vector3f>& polyline)
{
  double l = 0.0;
  for (std::size_t k = 1; k < polyline.size (); ++k)
    l += (polyline[k] - polyline[k - 1]).cast<double> ().norm ();
  return (l);
}

/** \brief Arc-length offsets of the polyline points (offsets[0] = 0). */
void
arcOffsets (const std::vector<Eigen::Vector3f>& polyline, std::vector<double>& offsets)
{
  offsets.assign (polyline.size (), 0.0);
  for (std::size_t k = 1; k < polyline.size (); ++k)
    offsets[k] = offsets[k - 1] + (polyline[k] - polyline[k - 1]).cast<double> ().norm ();
}

/** \brief The point at arc length a (clamped) along an edge walked forwards; nearest
  * polyline point index in *vertex. */
Eigen::Vector3d
pointAtArc (const FeatureGraph::Edge& edge, double a, int* vertex)
{
  const auto& pl = edge.polyline;
  if (pl.empty ()) {
    if (vertex)
      *vertex = -1;
    return (Eigen::Vector3d::Constant (std::numeric_limits<double>::quiet_NaN ()));
  }
  if (pl.size () == 1 || !(a > 0.0)) {
    if (vertex)
      *vertex = 0;
    return (pl.front ().cast<double> ());
  }
  double acc = 0.0;
  for (std::size_t k = 1; k < pl.size (); ++k) {
    const double seg = (pl[k] - pl[k - 1]).cast<double> ().norm ();
    if (acc + seg >= a || k + 1 == pl.size ()) {
      const double t = seg > 0.0 ? std::min (1.0, std::max (0.0, (a - acc) / seg)) : 0.0;
      if (vertex)
        *vertex = static_cast<int> (t < 0.5 ? k - 1 : k);
      return ((1.0 - t) * pl[k - 1].cast<double> () + t * pl[k].cast<double> ());
    }
    acc += seg;
  }
  if (vertex)
    *vertex = static_cast<int> (pl.size () - 1);
  return (pl.back ().cast<double> ());
}

/** \brief Locate normalised chain parameter sigma on a chain: the point and the input
  * index of the nearest polyline point (-1 when unknown). */
Eigen::Vector3d
chainPoint (const FeatureGraph& g, const std::vector<OrientedEdge>& chain, double sigma, int* index)
{
  double total = 0.0;
  std::vector<double> lengths (chain.size ());
  for (std::size_t k = 0; k < chain.size (); ++k)
    total += (lengths[k] = polylineLength (g.edges[chain[k].edge].polyline));
  double a = sigma * total;
  std::size_t k = 0;
  while (k + 1 < chain.size () && a > lengths[k]) {
    a -= lengths[k];
    ++k;
  }
  const auto& edge = g.edges[chain[k].edge];
  int vertex = -1;
  const Eigen::Vector3d x = pointAtArc (edge, chain[k].reversed ? lengths[k] - a : a, &vertex);
  if (index)
    *index = vertex >= 0 && vertex < static_cast<int> (edge.indices.size ()) ? edge.indices[vertex] : -1;
  return (x);
}

/** \brief Normalised chain parameter of parameter tau (forward) on source edge s, which
  * is step k of the chain. */
double
chainParameter (const FeatureGraph& g, const std::vector<OrientedEdge>& chain, std::size_t k, double tau)
{
  double total = 0.0, before = 0.0, len_k = 0.0;
  for (std::size_t i = 0; i < chain.size (); ++i) {
    const double l = polylineLength (g.edges[chain[i].edge].polyline);
    if (i < k)
      before += l;
    if (i == k)
      len_k = l;
    total += l;
  }
  if (!(total > 0.0))
    return (tau);
  const double local = chain[k].reversed ? (1.0 - tau) * len_k : tau * len_k;
  return ((before + local) / total);
}

/** \brief The turning function of a chain: at n points of uniform normalised arc length,
  * the angle of the tangent (the chord over ±half samples, a light smoothing of crease
  * noise) against the chain's end-to-end chord, measured in the chain's least-squares
  * plane (for a closed chain: against the tangent at its node), its normal oriented so
  * that the chain turns counter-clockwise on the whole.
  * Near the ends (2·half samples, at least end_margin of length, at most a quarter of
  * the chain), where crease polylines hook into their nodes' corners, the angle is held
  * at its value just inside. Sets *net to the net turning
  * (end angle − start angle, ≥ 0) and *range to max − min of the angle. */
std::vector<double>
chainTurning (const FeatureGraph& g, const std::vector<OrientedEdge>& chain, int n, int half, double end_margin,
              double* net, double* range)
{
  std::vector<Eigen::Vector3d> p (n);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero ();
  for (int i = 0; i < n; ++i)
    mean += (p[i] = chainPoint (g, chain, static_cast<double> (i) / (n - 1), nullptr));
  mean /= n;
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
  for (const auto& x : p)
    cov += (x - mean) * (x - mean).transpose ();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es (cov);
  Eigen::Vector3d normal = es.eigenvectors ().col (0);
  double length = 0.0;
  for (int i = 1; i < n; ++i)
    length += (p[i] - p[i - 1]).norm ();
  int margin = 2 * half;
  if (length > 0.0)
    margin = std::max (margin, static_cast<int> (std::ceil (std::min (0.25, end_margin / length) * (n - 1))));
  margin = std::min (margin, (n - 1) / 4);
  const int lo = margin, hi = n - 1 - margin;
  // The reference direction: the end-to-end chord; for a closed chain (a loop through
  // one node, or ends closer than a thousandth of the length) the chord across the node
  // between the two ends of the ignored margins, i.e. the tangent at the node.
  const auto& first = g.edges[chain.front ().edge];
  const auto& last = g.edges[chain.back ().edge];
  const int start = chain.front ().reversed ? first.target : first.source;
  const int end = chain.back ().reversed ? last.source : last.target;
  Eigen::Vector3d ex = p.back () - p.front ();
  if (start == end || !(ex.norm () > 1e-3 * length))
    ex = p[lo] - p[hi];
  ex -= ex.dot (normal) * normal;
  std::vector<double> theta (n, 0.0);
  if (!(ex.norm () > 0.0)) {
    *net = *range = 0.0;
    return (theta);
  }
  ex.normalize ();
  double previous = 0.0;
  for (int i = lo; i <= hi; ++i) {
    const Eigen::Vector3d t = p[std::min (n - 1, i + half)] - p[std::max (0, i - half)];
    const Eigen::Vector3d ey = normal.cross (ex);
    double angle = std::atan2 (t.dot (ey), t.dot (ex));
    if (i > lo) // unwrap
      angle = previous + std::remainder (angle - previous, 2.0 * std::acos (-1.0));
    theta[i] = previous = angle;
  }
  std::fill (theta.begin (), theta.begin () + lo, theta[lo]);
  std::fill (theta.begin () + hi + 1, theta.end (), theta[hi]);
  if (theta[hi] < theta[lo]) // orient: net counter-clockwise
    for (double& x : theta)
      x = -x;
  *net = theta[hi] - theta[lo];
  const auto mm = std::minmax_element (theta.begin (), theta.end ());
  *range = *mm.second - *mm.first;
  return (theta);
}

} // namespace

////////////////////////////////////////////////////////////////////////////////////////
ChainParameterMap
alignChainsByTurning (const FeatureGraph& g, const std::vector<OrientedEdge>& source,
                      const std::vector<OrientedEdge>& target, const TurningAlignment& params)
{
  ChainParameterMap map; // empty = identity
  const int n_s = std::max (2, params.source_samples);
  const int q = std::max (1, params.resolution);
  const int n_t = (n_s - 1) * q + 1;
  // Both profiles on the fine grid, so that the smoothing spans the same fraction of
  // each chain.
  const int half = std::max (1, static_cast<int> (std::lround (params.smoothing * (n_t - 1))));
  double net_s = 0.0, net_t = 0.0, range_s = 0.0, range_t = 0.0;
  const std::vector<double> ts = chainTurning (g, source, n_t, half, params.end_margin, &net_s, &range_s);
  const std::vector<double> tt = chainTurning (g, target, n_t, half, params.end_margin, &net_t, &range_t);
  const double min_turn = params.min_turning_deg * std::acos (-1.0) / 180.0;
  // Straight chains: arc length is right. Chains that turn but not on the whole (an S)
  // have no orientation to compare their turning by: arc length too.
  if (!(std::min (range_s, range_t) >= min_turn && std::min (net_s, net_t) >= min_turn))
    return (map);
  // Dynamic programming over monotone maps i (source sample) → j (target sample), ends
  // fixed: cost |θs(i) − θt(j)| (the tangent angles, radians; L1, so that a turning
  // feature is aligned fully instead of in part) + stretch · ((Δj − q) / q)², the local
  // stretch against the uniform one (0 ≤ Δj ≤ max_stretch · q).
  const int k_max = std::max (q, static_cast<int> (std::lround (params.max_stretch * q)));
  const double inf = std::numeric_limits<double>::infinity ();
  std::vector<double> cost (static_cast<std::size_t> (n_s) * n_t, inf);
  std::vector<int> from (cost.size (), -1);
  auto at = [n_t] (int i, int j) { return (static_cast<std::size_t> (i) * n_t + j); };
  cost[at (0, 0)] = 0.0;
  std::vector<double> stretch (k_max + 1);
  for (int k = 0; k <= k_max; ++k)
    stretch[k] = params.stretch_weight * std::pow (static_cast<double> (k - q) / q, 2);
  for (int i = 1; i < n_s; ++i) {
    const double si = ts[static_cast<std::size_t> (i) * q];
    for (int j = 0; j < n_t; ++j) {
      double best = inf;
      int arg = -1;
      for (int k = 0; k <= k_max && k <= j; ++k) {
        const double c = cost[at (i - 1, j - k)] + stretch[k];
        if (c < best) {
          best = c;
          arg = j - k;
        }
      }
      if (arg < 0)
        continue;
      cost[at (i, j)] = best + std::abs (si - tt[j]);
      from[at (i, j)] = arg;
    }
  }
  if (!std::isfinite (cost[at (n_s - 1, n_t - 1)]))
    return (map);
  map.source.resize (n_s);
  map.target.resize (n_s);
  for (int i = n_s - 1, j = n_t - 1; i >= 0; j = i > 0 ? from[at (i, j)] : 0, --i) {
    map.source[i] = static_cast<double> (i) / (n_s - 1);
    map.target[i] = static_cast<double> (j) / (n_t - 1);
  }
  return (map);
}

double
ChainParameterMap::operator() (double sigma) const
{
  if (source.size () < 2)
    return (sigma);
  sigma = std::min (1.0, std::max (0.0, sigma));
  const auto it = std::upper_bound (source.begin (), source.end (), sigma);
  const std::size_t k =
      std::min (source.size () - 1, static_cast<std::size_t> (std::max<std::ptrdiff_t> (1, it - source.begin ())));
  const double a = source[k - 1], b = source[k];
  const double t = b > a ? (sigma - a) / (b - a) : 0.0;
  return (target[k - 1] + t * (target[k] - target[k - 1]));
}

////////////////////////////////////////////////////////////////////////////////////////
bool
computeArcLengthSamples (const FeatureGraph& g, const GraphMatchGroup& group, const ArcLengthParameters& params,
                         ArcLengthSamples& samples)
{
  samples = ArcLengthSamples ();
  if (params.samples_per_edge < 1 || !(params.sample_spacing >= 0.0f) || params.min_samples < 1) {
    PCL_ERROR ("[pcl_subsym::computeArcLengthSamples] Invalid sampling parameters!\n");
    return (false);
  }
  const int n_nodes = static_cast<int> (g.nodes.size ());
  const int n_edges = static_cast<int> (g.edges.size ());
  auto edge_ok = [n_edges] (int e) { return (e >= 0 && e < n_edges); };
  auto node_ok = [n_nodes] (int v) { return (v >= 0 && v < n_nodes); };
  for (const int e : group.source_edges)
    if (!edge_ok (e)) {
      PCL_ERROR ("[pcl_subsym::computeArcLengthSamples] Edge %d out of range!\n", e);
      return (false);
    }
  for (const int v : group.source_nodes)
    if (!node_ok (v)) {
      PCL_ERROR ("[pcl_subsym::computeArcLengthSamples] Node %d out of range!\n", v);
      return (false);
    }

  std::vector<const GraphInstance*> chosen{&group.reference};
  samples.instances.push_back (-1);
  for (std::size_t i = 0; i < group.instances.size (); ++i)
    if (group.instances[i].complete || params.include_partial) {
      chosen.push_back (&group.instances[i]);
      samples.instances.push_back (static_cast<int> (i));
    }
  for (const auto* inst : chosen) {
    for (const auto& el : inst->elements) {
      if (el.source.empty () || el.target.empty ()) {
        PCL_ERROR ("[pcl_subsym::computeArcLengthSamples] Empty chain in an instance!\n");
        samples = ArcLengthSamples ();
        return (false);
      }
      for (const auto& x : el.source)
        if (!edge_ok (x.edge)) {
          samples = ArcLengthSamples ();
          return (false);
        }
      for (const auto& x : el.target)
        if (!edge_ok (x.edge)) {
          samples = ArcLengthSamples ();
          return (false);
        }
    }
    for (const auto& nm : inst->nodes)
      if (!node_ok (nm.first) || !node_ok (nm.second)) {
        samples = ArcLengthSamples ();
        return (false);
      }
  }

  // Columns.
  if (params.include_nodes)
    for (const int v : group.source_nodes) {
      samples.column_node.push_back (v);
      samples.column_edge.push_back (-1);
      samples.column_parameter.push_back (-1.0f);
    }
  for (const int e : group.source_edges) {
    int n = params.samples_per_edge;
    if (params.sample_spacing > 0.0f)
      n = std::max (params.min_samples,
                    static_cast<int> (std::lround (polylineLength (g.edges[e].polyline) / params.sample_spacing)));
    for (int j = 1; j <= n; ++j) {
      samples.column_node.push_back (-1);
      samples.column_edge.push_back (e);
      samples.column_parameter.push_back (static_cast<float> (j) / static_cast<float> (n + 1));
    }
  }
  const int cols = static_cast<int> (samples.column_edge.size ());
  const double nan = std::numeric_limits<double>::quiet_NaN ();

  std::vector<int> elem_of (n_edges, -1), step_of (n_edges, -1), node_img (n_nodes, -1);
  // Source nodes skipped inside a source chain: their element and chain parameter.
  std::vector<int> node_elem (n_nodes, -1);
  std::vector<double> node_sigma (n_nodes, 0.0);
  std::vector<double> offsets;
  for (const auto* inst : chosen) {
    for (std::size_t i = 0; i < inst->elements.size (); ++i)
      for (std::size_t k = 0; k < inst->elements[i].source.size (); ++k) {
        elem_of[inst->elements[i].source[k].edge] = static_cast<int> (i);
        step_of[inst->elements[i].source[k].edge] = static_cast<int> (k);
      }
    for (const auto& nm : inst->nodes)
      node_img[nm.first] = nm.second;
    // Per element: source chain parameter → target chain parameter.
    std::vector<ChainParameterMap> chain_map (inst->elements.size ());
    if (params.align_turning && inst != &group.reference)
      for (std::size_t i = 0; i < inst->elements.size (); ++i)
        chain_map[i] = alignChainsByTurning (g, inst->elements[i].source, inst->elements[i].target, params.turning);
    for (std::size_t i = 0; i < inst->elements.size (); ++i) {
      const auto& src = inst->elements[i].source;
      for (std::size_t k = 0; k + 1 < src.size (); ++k) {
        const auto& edge = g.edges[src[k].edge];
        const int v = src[k].reversed ? edge.source : edge.target;
        node_elem[v] = static_cast<int> (i);
        node_sigma[v] = chainParameter (g, src, k, 1.0);
      }
    }

    Eigen::Matrix3Xd shape (3, cols);
    for (int c = 0; c < cols; ++c) {
      const int v = samples.column_node[c];
      if (v >= 0) {
        if (node_img[v] >= 0)
          shape.col (c) = g.nodes[node_img[v]].position.cast<double> ();
        else if (node_elem[v] >= 0)
          shape.col (c) =
              chainPoint (g, inst->elements[node_elem[v]].target, chain_map[node_elem[v]](node_sigma[v]), nullptr);
        else
          shape.col (c).setConstant (nan);
        continue;
      }
      const int e = samples.column_edge[c];
      const int i = elem_of[e];
      if (i < 0) {
        shape.col (c).setConstant (nan);
        continue;
      }
      const auto& el = inst->elements[i];
      const double sigma = chainParameter (g, el.source, step_of[e], samples.column_parameter[c]);
      shape.col (c) = chainPoint (g, el.target, chain_map[i](sigma), nullptr);
    }
    samples.shapes.push_back (std::move (shape));

    // Crease point correspondences: every polyline point of the source edges.
    pcl::Correspondences corr;
    for (const int e : group.source_edges) {
      const int i = elem_of[e];
      if (i < 0)
        continue;
      const auto& edge = g.edges[e];
      arcOffsets (edge.polyline, offsets);
      const double len = offsets.empty () ? 0.0 : offsets.back ();
      const auto& el = inst->elements[i];
      for (std::size_t k = 1; k + 1 < edge.polyline.size (); ++k) {
        if (k >= edge.indices.size () || edge.indices[k] < 0)
          continue;
        const double tau = len > 0.0 ? offsets[k] / len : 0.0;
        int index = -1;
        const Eigen::Vector3d x =
            chainPoint (g, el.target, chain_map[i](chainParameter (g, el.source, step_of[e], tau)), &index);
        if (index < 0)
          continue;
        corr.emplace_back (edge.indices[k], index, static_cast<float> ((x - edge.polyline[k].cast<double> ()).norm ()));
      }
    }
    for (const int v : group.source_nodes) {
      const int w = node_img[v];
      if (g.nodes[v].point_index < 0)
        continue;
      if (w >= 0 && g.nodes[w].point_index >= 0)
        corr.emplace_back (g.nodes[v].point_index, g.nodes[w].point_index,
                           (g.nodes[v].position - g.nodes[w].position).norm ());
      else if (w < 0 && node_elem[v] >= 0) {
        int index = -1;
        const Eigen::Vector3d x =
            chainPoint (g, inst->elements[node_elem[v]].target, chain_map[node_elem[v]](node_sigma[v]), &index);
        if (index >= 0)
          corr.emplace_back (g.nodes[v].point_index, index,
                             static_cast<float> ((x - g.nodes[v].position.cast<double> ()).norm ()));
      }
    }
    samples.correspondences.push_back (std::move (corr));

    for (const auto& el : inst->elements)
      for (const auto& x : el.source)
        elem_of[x.edge] = step_of[x.edge] = -1;
    for (const auto& nm : inst->nodes)
      node_img[nm.first] = -1;
    std::fill (node_elem.begin (), node_elem.end (), -1);
  }
  return (true);
}

////////////////////////////////////////////////////////////////////////////////////////
std::vector<std::vector<int>>
referenceSymmetries (const FeatureGraph& g, const GraphMatchGroup& group, const ArcLengthSamples& samples,
                     double max_length_ratio, std::size_t max_count, long max_steps)
{
  const int cols = static_cast<int> (samples.column_edge.size ());
  std::vector<int> identity (cols);
  for (int c = 0; c < cols; ++c)
    identity[c] = c;
  std::vector<std::vector<int>> perms{identity};
  const std::vector<int>& edges = group.source_edges;
  const int k = static_cast<int> (edges.size ());
  if (k == 0)
    return perms;
  // Columns of every source node and of every source edge (in parameter order).
  std::vector<int> node_column (g.nodes.size (), -1);
  std::vector<std::vector<int>> edge_columns (k);
  std::vector<int> local (g.edges.size (), -1);
  for (int i = 0; i < k; ++i)
    local[edges[i]] = i;
  for (int c = 0; c < cols; ++c) {
    if (samples.column_node[c] >= 0)
      node_column[samples.column_node[c]] = c;
    else if (samples.column_edge[c] >= 0 && local[samples.column_edge[c]] >= 0)
      edge_columns[local[samples.column_edge[c]]].push_back (c);
  }
  // Edge order: breadth first over shared nodes, so the node map constrains early.
  std::vector<int> order;
  std::vector<char> seen (k, 0);
  for (int start = 0; start < k; ++start) {
    if (seen[start])
      continue;
    seen[start] = 1;
    order.push_back (start);
    for (std::size_t q = order.size () - 1; q < order.size (); ++q) {
      const auto& e = g.edges[edges[order[q]]];
      for (int j = 0; j < k; ++j) {
        const auto& f = g.edges[edges[j]];
        if (!seen[j] &&
            (f.source == e.source || f.source == e.target || f.target == e.source || f.target == e.target)) {
          seen[j] = 1;
          order.push_back (j);
        }
      }
    }
  }
  std::vector<int> node_map (g.nodes.size (), -1), node_inv (g.nodes.size (), -1);
  std::vector<int> edge_map (k, -1);
  std::vector<char> edge_rev (k, 0), used (k, 0);
  long steps = 0;
  const double bound = max_length_ratio * (1.0 + 1e-9);
  std::function<void (int)> assign = [&] (int idx) {
    if (perms.size () >= max_count || ++steps > max_steps)
      return;
    if (idx == k) {
      std::vector<int> perm (identity);
      bool is_identity = true;
      for (int i = 0; i < k; ++i) {
        const auto& from = edge_columns[i];
        const auto& to = edge_columns[edge_map[i]];
        if (from.size () != to.size ())
          return;
        for (std::size_t j = 0; j < from.size (); ++j)
          perm[from[j]] = to[edge_rev[i] ? to.size () - 1 - j : j];
        is_identity = is_identity && edge_map[i] == i && !edge_rev[i];
      }
      for (const int v : group.source_nodes)
        if (node_column[v] >= 0 && node_map[v] >= 0 && node_column[node_map[v]] >= 0)
          perm[node_column[v]] = node_column[node_map[v]];
      if (!is_identity)
        perms.push_back (std::move (perm));
      return;
    }
    const int i = order[idx];
    const auto& e = g.edges[edges[i]];
    for (int j = 0; j < k; ++j) {
      if (used[j])
        continue;
      const auto& f = g.edges[edges[j]];
      if (f.kind != e.kind || (e.source == e.target) != (f.source == f.target) ||
          !(std::max (e.length, f.length) <= bound * std::min (e.length, f.length)))
        continue;
      for (int rev = 0; rev < 2; ++rev) {
        const int a = e.source, b = e.target;
        const int a2 = rev ? f.target : f.source, b2 = rev ? f.source : f.target;
        if ((node_map[a] >= 0 && node_map[a] != a2) || (node_inv[a2] >= 0 && node_inv[a2] != a) ||
            (node_map[b] >= 0 && node_map[b] != b2) || (node_inv[b2] >= 0 && node_inv[b2] != b))
          continue;
        const bool new_a = node_map[a] < 0, new_b = node_map[b] < 0 && b != a;
        node_map[a] = a2;
        node_inv[a2] = a;
        node_map[b] = b2;
        node_inv[b2] = b;
        used[j] = 1;
        edge_map[i] = j;
        edge_rev[i] = static_cast<char> (rev);
        assign (idx + 1);
        used[j] = 0;
        if (new_a) {
          node_map[a] = -1;
          node_inv[a2] = -1;
        }
        if (new_b) {
          node_map[b] = -1;
          node_inv[b2] = -1;
        }
      }
    }
  };
  assign (0);
  return perms;
}

namespace
{

/** RMS residual of the rigid fit of `reference` onto `shape` over the columns finite in
  * both (+inf with fewer than 3), and the rotation angle of that fit (radians). */
double
rigidResidual (const Eigen::Matrix3Xd& reference, const Eigen::Matrix3Xd& shape, double* angle = nullptr)
{
  std::vector<int> valid;
  for (Eigen::Index c = 0; c < shape.cols (); ++c)
    if (shape.col (c).allFinite () && reference.col (c).allFinite ())
      valid.push_back (static_cast<int> (c));
  if (angle)
    *angle = 0.0;
  if (valid.size () < 3)
    return std::numeric_limits<double>::infinity ();
  Eigen::Matrix3Xd a (3, valid.size ()), b (3, valid.size ());
  for (std::size_t j = 0; j < valid.size (); ++j) {
    a.col (j) = reference.col (valid[j]);
    b.col (j) = shape.col (valid[j]);
  }
  const Eigen::Matrix4d t = estimateRigidTransform (a, b);
  if (angle)
    *angle = std::acos (std::clamp ((t.topLeftCorner<3, 3> ().trace () - 1.0) / 2.0, -1.0, 1.0));
  const Eigen::Matrix3Xd moved = (t.topLeftCorner<3, 3> () * a).colwise () + t.topRightCorner<3, 1> ();
  return std::sqrt ((moved - b).squaredNorm () / static_cast<double> (valid.size ()));
}

/** Among the reference subgraph's symmetries, those whose rigid residual is within this
  * factor of the best are equally good fits (an exact symmetry of the shape — a key's
  * 180° turn, a near-square key's 90° turn — fits as well as the identity, up to the
  * instances' own variation); of those the one with the smallest rotation relative to
  * the reference is taken, so repeated parts placed in one orientation (windows, keys)
  * correspond in that orientation instead of in whichever turn the matcher happened to
  * find. */
constexpr double kSymmetryResidualSlack = 1.5;

} // namespace

////////////////////////////////////////////////////////////////////////////////////////
ReferenceSymmetryAlignment
alignToReferenceSymmetries (const FeatureGraph& graph, const GraphMatchGroup& match, ArcLengthSamples& samples,
                            double max_length_ratio)
{
  ReferenceSymmetryAlignment out;
  if (samples.shapes.empty ())
    return (out);
  const auto symmetries = referenceSymmetries (graph, match, samples, max_length_ratio);
  out.symmetries = static_cast<int> (symmetries.size ());
  for (std::size_t s = 1; s < samples.shapes.size (); ++s) {
    Eigen::Matrix3Xd& shape = samples.shapes[s];
    std::vector<double> residual (symmetries.size ()), angle (symmetries.size ());
    residual[0] = rigidResidual (samples.shapes[0], shape, &angle[0]);
    for (std::size_t k = 1; k < symmetries.size (); ++k) {
      Eigen::Matrix3Xd permuted (3, shape.cols ());
      for (Eigen::Index c = 0; c < shape.cols (); ++c)
        permuted.col (c) = shape.col (symmetries[k][c]);
      residual[k] = rigidResidual (samples.shapes[0], permuted, &angle[k]);
    }
    const double fit = *std::min_element (residual.begin (), residual.end ());
    std::size_t best_k = 0;
    for (std::size_t k = 0; k < symmetries.size (); ++k) {
      const bool good = residual[k] <= kSymmetryResidualSlack * fit;
      const bool best_good = residual[best_k] <= kSymmetryResidualSlack * fit;
      if (good && (!best_good || angle[k] < angle[best_k] - 1e-6 ||
                   (std::abs (angle[k] - angle[best_k]) <= 1e-6 && residual[k] < residual[best_k])))
        best_k = k;
    }
    if (best_k > 0) {
      Eigen::Matrix3Xd permuted (3, shape.cols ());
      for (Eigen::Index c = 0; c < shape.cols (); ++c)
        permuted.col (c) = shape.col (symmetries[best_k][c]);
      shape = permuted;
      ++out.rematched;
    }
  }
  return (out);
}

} // namespace pcl_subsym
