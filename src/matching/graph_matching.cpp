/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * GraphMatching (stage 5, Berner et al. 2011 §4.1). See graph_matching.h for the rules.
 *
 * Layout of this file:
 *   Context        read-only data shared by all threads during compute (edge validity
 *                  and availability, per-node edge-end lists, segment weights, static
 *                  compatibility and the lazily computed candidate lists);
 *   Scratch        per-thread state of one pairwise growth (node map, edge marks, ...),
 *                  reset through touched lists so a growth costs what it visits;
 *   Grower         one pairwise match from a seed pair (with over-segmented chains);
 *   RoundEvaluator one round: all candidates of a seed edge → a "multiple instances"
 *                  solution;
 *   GraphMatching::compute   the rounds × outer iterations of every group search,
 *                  speculative parallel evaluation + sequential replay, group removal;
 *   edgePairs, nodeCorrespondences   flat views of an instance.
 */
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/matching/graph_matching.h>
#include <pcl_subsym/threads.h>
#include <pcl_subsym/order_statistics.h>

#include <pcl/console/print.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numeric>
#include <random>

namespace pcl_subsym
{

namespace
{

constexpr double kPi = M_PI;

inline int
packEnd (int edge, int end)
{
  return (2 * edge + end);
}

/** \brief A statically compatible candidate of an edge: orient 0 maps the edge's source
  * node to the candidate's source node, orient 1 to its target node. */
struct Candidate
{
  int edge;
  int orient;
};

/** \brief A chain step: an edge left through its end `end` (0: walked forwards). */
struct Step
{
  int edge;
  int end;
};

/** \brief Accumulated attributes of the chain prefix ending with step `count - 1`. */
struct Prefix
{
  double length;
  double curvature_length; // Σ l_i k_i
  double kind_length;      // Σ l_i kind_i
  int far_node;
  int far_end; // packed end of the last edge at far_node
};

/** \brief Metric attributes of an edge or chain as seen from its start. */
struct Attributes
{
  double length;
  double curvature;
  int kind;
  int degree0; // start node
  int degree1; // far node
};

inline std::uint64_t
splitmix64 (std::uint64_t x)
{
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return (x ^ (x >> 31));
}

/** \brief Uniform index in [0, n) from a 64-bit draw (multiply-shift, portable). */
inline std::size_t
drawIndex (std::uint64_t x, std::size_t n)
{
#ifdef __SIZEOF_INT128__
  return (static_cast<std::size_t> ((static_cast<unsigned __int128> (x) * n) >> 64));
#else
  const std::size_t i = static_cast<std::size_t> (static_cast<double> (x >> 11) * 0x1.0p-53 * static_cast<double> (n));
  return (i < n ? i : n - 1);
#endif
}

////////////////////////////////////////////////////////////////////////////////////////
struct Context
{
  Context (const FeatureGraph& graph, const GraphMatchingParameters& params) : g (graph), p (params) {}

  const FeatureGraph& g;
  const GraphMatchingParameters& p;
  /** \brief The ratio bounds with a relative slack of 1e-9 for round-off. */
  const double length_bound_ = p.max_length_ratio * (1.0 + 1e-9);
  const double curvature_bound_ = p.max_curvature_factor * (1.0 + 1e-9);
  /** \brief The angle tolerance in radians, compared with the float angles of the edge ends. */
  const float max_angle_ = static_cast<float> (p.max_angle_difference_deg * (M_PI / 180.0));
  /** \brief Packed edge ends at every node, in node.edges order (self-loop: source end
    * first), as in FeatureGraph::updateAttributes. */
  std::vector<std::vector<int>> node_ends;
  /** \brief Edges that take part at all (finite attributes, positive length, selected). */
  std::vector<char> valid;
  /** \brief Edges available to the current search (valid and not in an accepted group). */
  std::vector<char> available;
  /** \brief Static candidates of every edge (see candidatesOf), filled lazily. */
  mutable std::vector<std::vector<Candidate>> candidates;
  mutable std::vector<char> computed;
  /** \brief Valid edges of kind +1, -1 and 0, in id order. */
  std::array<std::vector<int>, 3> by_kind;
  /** \brief Segment weight of every edge: 1 / (number of pieces of the straight line
    * through skippable degree-2 nodes the edge belongs to). */
  std::vector<double> weight;

  int
  degree (int node) const
  {
    return (g.nodes[node].degree);
  }

  int
  endNode (int packed) const
  {
    return (g.edges[packed >> 1].ends[packed & 1].node);
  }

  /** \brief Angle between two edge ends at the same node (NaN if not adjacent). */
  float
  angle (int a, int b) const
  {
    const auto& adj = g.edges[a >> 1].ends[a & 1].adjacent;
    for (const auto& x : adj)
      if (x.edge == (b >> 1) && x.end == (b & 1))
        return (x.angle);
    return (std::numeric_limits<float>::quiet_NaN ());
  }

  Attributes
  edgeAttributes (int edge, int start_end) const
  {
    const auto& e = g.edges[edge];
    Attributes a;
    a.length = e.length;
    a.curvature = e.curvature;
    a.kind = e.kind;
    a.degree0 = degree (e.ends[start_end].node);
    a.degree1 = degree (e.ends[1 - start_end].node);
    return (a);
  }

  /** \brief The matching rules of §4.1 on metric attributes (ratios compared without
    * logarithms); when dev is given it gets metricDeviation. */
  bool
  compatible (const Attributes& s, const Attributes& t, double* dev = nullptr) const
  {
    if (s.kind != t.kind)
      return (false);
    if (std::abs (s.degree0 - t.degree0) > p.max_degree_difference ||
        std::abs (s.degree1 - t.degree1) > p.max_degree_difference)
      return (false);
    if (!(s.length > 0.0) || !(t.length > 0.0))
      return (false);
    if (!(std::max (s.length, t.length) <= length_bound_ * std::min (s.length, t.length)))
      return (false);
    const double ks = std::abs (s.curvature), kt = std::abs (t.curvature);
    const double zero = p.zero_curvature;
    const bool zs = ks <= zero, zt = kt <= zero;
    if (zs || zt) {
      if (zs != zt)
        return (false);
    }
    else {
      if ((s.curvature > 0.0) != (t.curvature > 0.0))
        return (false);
      if (!(std::max (ks, kt) <= curvature_bound_ * std::min (ks, kt)))
        return (false);
    }
    if (dev)
      *dev = metricDeviation (s, t);
    return (true);
  }

  /** \brief |ln l/l'| + |ln k/k'| (the curvature term 0 for zero curvatures). */
  double
  metricDeviation (const Attributes& s, const Attributes& t) const
  {
    const double ks = std::abs (s.curvature), kt = std::abs (t.curvature);
    const double cr = ks <= p.zero_curvature || kt <= p.zero_curvature ? 0.0 : std::abs (std::log (ks / kt));
    return (std::abs (std::log (s.length / t.length)) + cr);
  }

  /** \brief Node other than the one at packed end x. */
  int
  farNode (int x) const
  {
    return (g.edges[x >> 1].ends[1 - (x & 1)].node);
  }

  /** \brief Necessary condition for the growth of e → f (orient) to go past the seed
    * edge: at one end, a pair of neighbouring edges agrees in angle, and in attributes
    * unless one of them could start a chain. Always true for self-loops and when a lone
    * edge already has enough elements. */
  bool
  growable (int e, int f, int orient) const
  {
    if (p.min_elements <= 3)
      return (true);
    const auto& ee = g.edges[e];
    const auto& ef = g.edges[f];
    if (ee.source == ee.target || ef.source == ef.target)
      return (true);
    for (int k = 0; k < 2; ++k) {
      const auto& xs = ee.ends[k].adjacent;
      const auto& ys = ef.ends[k ^ orient].adjacent;
      for (const auto& x : xs) {
        if (x.edge == f || !valid[x.edge])
          continue;
        for (const auto& y : ys) {
          if (y.edge == e || y.edge == x.edge || !valid[y.edge])
            continue;
          if (!(std::abs (x.angle - y.angle) <= max_angle_))
            continue;
          if (p.over_segmentation &&
              (degree (farNode (packEnd (x.edge, x.end))) == 2 || degree (farNode (packEnd (y.edge, y.end))) == 2))
            return (true);
          if (compatible (edgeAttributes (x.edge, x.end), edgeAttributes (y.edge, y.end)))
            return (true);
        }
      }
    }
    return (false);
  }

  /** \brief Segment weights (union of edges meeting at skippable degree-2 nodes). */
  void
  computeWeights ()
  {
    const int n_edges = static_cast<int> (g.edges.size ());
    std::vector<int> parent (n_edges);
    std::iota (parent.begin (), parent.end (), 0);
    auto find = [&parent] (int x) {
      while (parent[x] != x)
        x = parent[x] = parent[parent[x]];
      return (x);
    };
    if (p.over_segmentation)
      for (std::size_t v = 0; v < g.nodes.size (); ++v) {
        if (node_ends[v].size () != 2)
          continue;
        const int a = node_ends[v][0], b = node_ends[v][1];
        if ((a >> 1) == (b >> 1))
          continue;
        if (!(kPi - angle (a, b) <= p.max_skip_turn_angle))
          continue;
        parent[find (a >> 1)] = find (b >> 1);
      }
    std::vector<int> size (n_edges, 0);
    for (int e = 0; e < n_edges; ++e)
      ++size[find (e)];
    weight.assign (n_edges, 1.0);
    for (int e = 0; e < n_edges; ++e)
      weight[e] = 1.0 / size[find (e)];
  }

  /** \brief Fill node_ends, valid, available, weights and the per-kind edge lists. */
  void
  prepare (const std::vector<int>& edge_indices)
  {
    const int n_nodes = static_cast<int> (g.nodes.size ());
    const int n_edges = static_cast<int> (g.edges.size ());
    node_ends.assign (n_nodes, {});
    for (int v = 0; v < n_nodes; ++v) {
      const auto& node = g.nodes[v];
      for (std::size_t k = 0; k < node.edges.size (); ++k) {
        const int e = node.edges[k];
        const auto& edge = g.edges[e];
        int end = edge.source == v ? 0 : 1;
        if (edge.source == edge.target && k > 0 && node.edges[k - 1] == e)
          end = 1;
        node_ends[v].push_back (packEnd (e, end));
      }
    }
    std::vector<char> selected (n_edges, edge_indices.empty () ? 1 : 0);
    for (const int e : edge_indices)
      if (e >= 0 && e < n_edges)
        selected[e] = 1;
    valid.assign (n_edges, 0);
    for (int e = 0; e < n_edges; ++e) {
      const auto& edge = g.edges[e];
      valid[e] = selected[e] && std::isfinite (edge.length) && edge.length > 0.0f && std::isfinite (edge.curvature);
    }
    available = valid;
    candidates.assign (n_edges, {});
    computeWeights ();
    // Valid edges by kind, in id order (candidate lists come out sorted).
    for (int e = 0; e < n_edges; ++e)
      if (valid[e])
        by_kind[g.edges[e].kind > 0 ? 0 : (g.edges[e].kind < 0 ? 1 : 2)].push_back (e);
    computed.assign (n_edges, 0);
  }

  /** \brief The static candidates of edge e, sorted by (edge, orient), computed on first
    * use. Thread-safe as long as no two threads ask for the same e at the same time
    * (within a search every seed edge is evaluated by one thread). */
  const std::vector<Candidate>&
  candidatesOf (int e) const
  {
    if (computed[e])
      return (candidates[e]);
    std::vector<Candidate> list;
    const Attributes a = edgeAttributes (e, 0);
    const auto& pool = by_kind[a.kind > 0 ? 0 : (a.kind < 0 ? 1 : 2)];
    const double l = g.edges[e].length;
    for (const int f : pool) {
      if (f == e)
        continue;
      const double lf = g.edges[f].length;
      if (!(std::max (l, lf) <= length_bound_ * std::min (l, lf)))
        continue;
      for (int orient = 0; orient < 2; ++orient)
        if (compatible (a, edgeAttributes (f, orient)) && growable (e, f, orient))
          list.push_back (Candidate{f, orient});
    }
    candidates[e] = std::move (list);
    computed[e] = 1;
    return (candidates[e]);
  }
};

////////////////////////////////////////////////////////////////////////////////////////
/** \brief One element of a growing match (flat storage in Scratch). */
struct ElementRecord
{
  int src_begin, src_count, tgt_begin, tgt_count;
  double deviation;
};

/** \brief A finished pairwise match (at least min_elements elements), stored in the
  * flat arrays of RoundMatches. */
struct MatchInfo
{
  int el_begin, el_count;     // RoundMatches::elements
  int node_begin, node_count; // RoundMatches::nodes, sorted (source, target)
  int src_begin, src_count;   // RoundMatches::source_edges, sorted
  double weight;              // Σ segment weights of the source edges
  int num_elements;
  double deviation;
  double cost; // NaN until needed
  int candidate;
  int seed_target;
  bool seed_reversed;
};

/** \brief All matches of one round, in flat arrays (no allocation per match). */
struct RoundMatches
{
  std::vector<Step> steps;             // chains; ElementRecord offsets index this
  std::vector<ElementRecord> elements; // MatchInfo::el_begin indexes this
  std::vector<std::pair<int, int>> nodes;
  std::vector<int> source_edges;
  std::vector<MatchInfo> infos;

  void
  clear ()
  {
    steps.clear ();
    elements.clear ();
    nodes.clear ();
    source_edges.clear ();
    infos.clear ();
  }
};

struct Scratch
{
  explicit Scratch (const Context& c)
  {
    const std::size_t n = c.g.nodes.size (), m = c.g.edges.size ();
    node_map.assign (n, -1);
    node_inv.assign (n, -1);
    src_skipped.assign (n, 0);
    src_matched.assign (m, 0);
    tgt_used.assign (m, 0);
    end_image.assign (2 * m, -1);
    in_s.assign (m, 0);
    taken.assign (m, 0);
    edge_count.assign (m, 0);
  }

  std::vector<int> node_map, node_inv; // node_inv: -1 free, -2 skipped target node
  std::vector<char> src_skipped, src_matched, tgt_used;
  std::vector<int> end_image;
  std::vector<int> t_map, t_inv, t_skipped, t_src, t_tgt, t_end;
  std::vector<int> queue;
  std::vector<Step> steps;
  std::vector<ElementRecord> elements;
  // chain buffers
  std::vector<Step> schain, tchain, best_tchain;
  std::vector<Prefix> sprefix, tprefix;
  // round level
  std::vector<char> in_s, taken;
  std::vector<int> edge_count, tgt_edges, end_nodes;
  std::vector<std::pair<int, int>> node_pairs;
  double work = 0.0;
  long long growths = 0;

  void
  mapNode (int s, int t)
  {
    node_map[s] = t;
    node_inv[t] = s;
    t_map.push_back (s);
    t_inv.push_back (t);
  }

  void
  reset ()
  {
    for (const int v : t_map)
      node_map[v] = -1;
    for (const int v : t_inv)
      node_inv[v] = -1;
    for (const int v : t_skipped)
      src_skipped[v] = 0;
    for (const int e : t_src)
      src_matched[e] = 0;
    for (const int e : t_tgt)
      tgt_used[e] = 0;
    for (const int x : t_end)
      end_image[x] = -1;
    t_map.clear ();
    t_inv.clear ();
    t_skipped.clear ();
    t_src.clear ();
    t_tgt.clear ();
    t_end.clear ();
    queue.clear ();
    steps.clear ();
    elements.clear ();
  }
};

////////////////////////////////////////////////////////////////////////////////////////
class Grower
{
public:
  Grower (const Context& c, Scratch& s) : c_ (c), s_ (s), p_ (c.p) {}

  /** \brief Grow the match of seed → candidate; true (and the match appended to out)
    * when it has at least min_elements elements. */
  bool
  grow (int seed, const Candidate& cand, int candidate_index, RoundMatches& out)
  {
    ++s_.growths;
    s_.work += 1.0;
    const bool ok = growImpl (seed, cand);
    bool kept = false;
    if (ok) {
      int n_src_edges = 0;
      for (const auto& el : s_.elements)
        n_src_edges += el.src_count;
      const int n_elements = n_src_edges + static_cast<int> (s_.t_map.size () + s_.t_skipped.size ());
      if (n_elements >= p_.min_elements) {
        kept = true;
        MatchInfo info;
        info.num_elements = n_elements;
        info.candidate = candidate_index;
        info.seed_target = cand.edge;
        info.seed_reversed = cand.orient == 1;
        info.cost = std::numeric_limits<double>::quiet_NaN ();
        info.deviation = 0.0;
        info.weight = 0.0;
        const int step0 = static_cast<int> (out.steps.size ());
        out.steps.insert (out.steps.end (), s_.steps.begin (), s_.steps.end ());
        info.el_begin = static_cast<int> (out.elements.size ());
        info.el_count = static_cast<int> (s_.elements.size ());
        info.src_begin = static_cast<int> (out.source_edges.size ());
        info.src_count = n_src_edges;
        for (ElementRecord el : s_.elements) {
          info.deviation += el.deviation;
          for (int k = 0; k < el.src_count; ++k)
            out.source_edges.push_back (s_.steps[el.src_begin + k].edge);
          el.src_begin += step0;
          el.tgt_begin += step0;
          out.elements.push_back (el);
        }
        std::sort (out.source_edges.begin () + info.src_begin, out.source_edges.end ());
        for (auto it = out.source_edges.begin () + info.src_begin; it != out.source_edges.end (); ++it)
          info.weight += c_.weight[*it];
        info.node_begin = static_cast<int> (out.nodes.size ());
        info.node_count = static_cast<int> (s_.t_map.size ());
        for (const int v : s_.t_map)
          out.nodes.emplace_back (v, s_.node_map[v]);
        std::sort (out.nodes.begin () + info.node_begin, out.nodes.end ());
        out.infos.push_back (info);
      }
    }
    s_.reset ();
    return (kept);
  }

private:
  bool
  srcEligible (int e) const
  {
    return (c_.available[e] && !s_.src_matched[e] && !s_.tgt_used[e]);
  }

  bool
  tgtEligible (int e) const
  {
    return (c_.available[e] && !s_.tgt_used[e] && !s_.src_matched[e]);
  }

  static bool
  inChain (const std::vector<Step>& chain, int edge)
  {
    for (const auto& st : chain)
      if (st.edge == edge)
        return (true);
    return (false);
  }

  bool
  growImpl (int seed, const Candidate& cand)
  {
    const auto& es = c_.g.edges[seed];
    const auto& et = c_.g.edges[cand.edge];
    const int o = cand.orient;
    const int a0 = es.ends[0].node, a1 = es.ends[1].node;
    const int b0 = et.ends[o].node, b1 = et.ends[1 - o].node;
    const bool s_loop = a0 == a1, t_loop = b0 == b1;
    if (s_loop != t_loop || seed == cand.edge)
      return (false);
    double dev;
    if (!c_.compatible (c_.edgeAttributes (seed, 0), c_.edgeAttributes (cand.edge, o), &dev))
      return (false);
    if (s_loop) {
      const float d = std::abs (c_.angle (packEnd (seed, 0), packEnd (seed, 1)) -
                                c_.angle (packEnd (cand.edge, o), packEnd (cand.edge, 1 - o)));
      if (!(d <= c_.max_angle_))
        return (false);
      dev += d;
    }
    s_.mapNode (a0, b0);
    if (!s_loop)
      s_.mapNode (a1, b1);
    setEndImage (packEnd (seed, 0), packEnd (cand.edge, o));
    setEndImage (packEnd (seed, 1), packEnd (cand.edge, 1 - o));
    markSource (seed);
    markTarget (cand.edge);
    s_.elements.push_back (
        ElementRecord{static_cast<int> (s_.steps.size ()), 1, static_cast<int> (s_.steps.size ()) + 1, 1, dev});
    s_.steps.push_back (Step{seed, 0});
    s_.steps.push_back (Step{cand.edge, o});
    s_.queue.push_back (a0);
    if (!s_loop)
      s_.queue.push_back (a1);

    for (std::size_t head = 0; head < s_.queue.size (); ++head) {
      const int v = s_.queue[head];
      for (const int pe : c_.node_ends[v]) {
        const int s = pe >> 1;
        if (!srcEligible (s))
          continue;
        tryExtend (v, pe);
      }
    }
    return (true);
  }

  void
  setEndImage (int src_end, int tgt_end)
  {
    s_.end_image[src_end] = tgt_end;
    s_.t_end.push_back (src_end);
  }

  void
  markSource (int e)
  {
    s_.src_matched[e] = 1;
    s_.t_src.push_back (e);
  }

  void
  markTarget (int e)
  {
    s_.tgt_used[e] = 1;
    s_.t_tgt.push_back (e);
  }

  /** \brief Build a chain from a packed start end at `start`; prefixes[i] describes
    * chain[0..i]. source selects the side's eligibility rules. */
  void
  buildChain (int start, int start_end, bool source, const std::vector<Step>* exclude, std::vector<Step>& chain,
              std::vector<Prefix>& prefixes) const
  {
    chain.clear ();
    prefixes.clear ();
    int edge = start_end >> 1, end = start_end & 1;
    const auto& e0 = c_.g.edges[edge];
    chain.push_back (Step{edge, end});
    prefixes.push_back (Prefix{e0.length, static_cast<double> (e0.length) * e0.curvature,
                               static_cast<double> (e0.length) * e0.kind, e0.ends[1 - end].node,
                               packEnd (edge, 1 - end)});
    if (!p_.over_segmentation)
      return;
    while (static_cast<int> (chain.size ()) <= p_.max_skipped_nodes) {
      const Prefix& last = prefixes.back ();
      const int u = last.far_node;
      if (c_.degree (u) != 2 || u == start)
        break;
      if (source ? (s_.node_map[u] != -1 || s_.src_skipped[u]) : (s_.node_inv[u] != -1))
        break;
      const auto& adj = c_.g.edges[last.far_end >> 1].ends[last.far_end & 1].adjacent;
      if (adj.size () != 1)
        break;
      const int next = adj[0].edge, next_end = adj[0].end;
      if (next == (last.far_end >> 1))
        break;
      if (!(kPi - adj[0].angle <= p_.max_skip_turn_angle))
        break;
      if (source ? !srcEligible (next) : !tgtEligible (next))
        break;
      if (inChain (chain, next) || (exclude && inChain (*exclude, next)))
        break;
      const auto& en = c_.g.edges[next];
      // A border line (kind 0) and a crease line are different features even where one
      // runs on into the other.
      if ((en.kind == 0) != (e0.kind == 0))
        break;
      chain.push_back (Step{next, next_end});
      prefixes.push_back (Prefix{last.length + en.length,
                                 last.curvature_length + static_cast<double> (en.length) * en.curvature,
                                 last.kind_length + static_cast<double> (en.length) * en.kind,
                                 en.ends[1 - next_end].node, packEnd (next, 1 - next_end)});
    }
  }

  Attributes
  chainAttributes (int start, const Prefix& pr) const
  {
    Attributes a;
    a.length = pr.length;
    a.curvature = pr.curvature_length / pr.length;
    a.kind = pr.kind_length > 0.0 ? 1 : (pr.kind_length < 0.0 ? -1 : 0);
    a.degree0 = c_.degree (start);
    a.degree1 = c_.degree (pr.far_node);
    return (a);
  }

  /** \brief Angles between the new end and the matched ends at its node agree with
    * the target's; adds the differences to dev. extra_src/extra_tgt: one more end pair
    * not yet in end_image (the chain's own start when the chain closes a loop). */
  bool
  anglesAgree (int src_end, int tgt_end, int extra_src, int extra_tgt, double& dev) const
  {
    const auto& adj = c_.g.edges[src_end >> 1].ends[src_end & 1].adjacent;
    for (const auto& x : adj) {
      const int a = packEnd (x.edge, x.end);
      const int img = a == extra_src ? extra_tgt : s_.end_image[a];
      if (img < 0)
        continue;
      const float d = std::abs (x.angle - c_.angle (tgt_end, img));
      if (!(d <= c_.max_angle_))
        return (false);
      dev += d;
    }
    return (true);
  }

  /** \brief Test a source chain prefix against a target chain prefix; dev gets the
    * metric deviation + angle differences + lookahead penalty. */
  bool
  testPair (int v, int vp, int src_start, int tgt_start, const Prefix& sp, const Prefix& tp, double& dev)
  {
    s_.work += 1.0;
    const Attributes sa = chainAttributes (v, sp), ta = chainAttributes (vp, tp);
    if (!c_.compatible (sa, ta))
      return (false);
    double extra = 0.0;
    if (!anglesAgree (src_start, tgt_start, -1, -1, extra))
      return (false);
    const int u = sp.far_node, w = tp.far_node;
    if (s_.node_map[u] != -1) {
      if (s_.node_map[u] != w)
        return (false);
      if (!anglesAgree (sp.far_end, tp.far_end, src_start, tgt_start, extra))
        return (false);
    }
    else {
      if (s_.node_inv[w] != -1)
        return (false);
      if (p_.lookahead_penalty > 0.0f)
        extra += p_.lookahead_penalty *
                 (unmatchedAngles (sp.far_end, tp.far_end) + unmatchedAngles (tp.far_end, sp.far_end));
    }
    dev = c_.metricDeviation (sa, ta) + extra;
    return (true);
  }

  /** \brief Edge ends next to end a without an angle counterpart next to end b. */
  int
  unmatchedAngles (int a, int b) const
  {
    const auto& xs = c_.g.edges[a >> 1].ends[a & 1].adjacent;
    const auto& ys = c_.g.edges[b >> 1].ends[b & 1].adjacent;
    int misses = 0;
    for (const auto& x : xs) {
      bool found = false;
      for (const auto& y : ys)
        found = found || std::abs (x.angle - y.angle) <= c_.max_angle_;
      misses += found ? 0 : 1;
    }
    return (misses);
  }

  void
  tryExtend (int v, int src_start)
  {
    const int vp = s_.node_map[v];
    buildChain (v, src_start, true, nullptr, s_.schain, s_.sprefix);
    const int ns = static_cast<int> (s_.schain.size ());
    double best_dev = std::numeric_limits<double>::infinity ();
    int best_si = 0, best_tj = 0, best_tgt_start = -1;
    for (const int te : c_.node_ends[vp]) {
      const int t = te >> 1;
      if (!tgtEligible (t) || inChain (s_.schain, t))
        continue;
      buildChain (vp, te, false, &s_.schain, s_.tchain, s_.tprefix);
      const int nt = static_cast<int> (s_.tchain.size ());
      bool improved = false;
      for (int si = 1; si <= ns; ++si) {
        for (int tj = 1; tj <= (si == 1 ? nt : 1); ++tj) {
          double dev = 0.0;
          if (testPair (v, vp, src_start, te, s_.sprefix[si - 1], s_.tprefix[tj - 1], dev) && dev < best_dev) {
            best_dev = dev;
            best_si = si;
            best_tj = tj;
            best_tgt_start = te;
            improved = true;
          }
        }
      }
      if (improved)
        s_.best_tchain.assign (s_.tchain.begin (), s_.tchain.begin () + best_tj);
    }
    if (best_tgt_start < 0)
      return;
    // Accept.
    const Prefix& sp = s_.sprefix[best_si - 1];
    const int u = sp.far_node;
    // The target chain's far node/end from its last step.
    const Step& tl = s_.best_tchain.back ();
    const int w = c_.g.edges[tl.edge].ends[1 - tl.end].node;
    const int t_far_end = packEnd (tl.edge, 1 - tl.end);
    ElementRecord rec;
    rec.src_begin = static_cast<int> (s_.steps.size ());
    rec.src_count = best_si;
    for (int k = 0; k < best_si; ++k) {
      s_.steps.push_back (s_.schain[k]);
      markSource (s_.schain[k].edge);
      if (k + 1 < best_si) {
        const int x = s_.sprefix[k].far_node;
        s_.src_skipped[x] = 1;
        s_.t_skipped.push_back (x);
      }
    }
    rec.tgt_begin = static_cast<int> (s_.steps.size ());
    rec.tgt_count = best_tj;
    for (int k = 0; k < best_tj; ++k) {
      const Step st = s_.best_tchain[k];
      s_.steps.push_back (st);
      markTarget (st.edge);
      if (k + 1 < best_tj) {
        const int x = c_.g.edges[st.edge].ends[1 - st.end].node;
        s_.node_inv[x] = -2;
        s_.t_inv.push_back (x);
      }
    }
    rec.deviation = best_dev;
    s_.elements.push_back (rec);
    setEndImage (src_start, best_tgt_start);
    setEndImage (sp.far_end, t_far_end);
    if (s_.node_map[u] == -1) {
      s_.mapNode (u, w);
      s_.queue.push_back (u);
    }
  }

  const Context& c_;
  Scratch& s_;
  const GraphMatchingParameters& p_;
};

////////////////////////////////////////////////////////////////////////////////////////
/** \brief The tie-break cost of a node map: RMS residual of the best rigid fit relative
  * to the target spread, plus weight × rotation angle / π. */
/** \brief The crease points of every edge, for the slice test. */
struct CreasePoints
{
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud;
  pcl_subsym::KdTree<pcl::PointXYZ> tree;
  float radius = 0.0f; // four median steps between consecutive polyline points

  explicit CreasePoints (const FeatureGraph& g) : cloud (new pcl::PointCloud<pcl::PointXYZ>)
  {
    std::vector<float> steps;
    for (const auto& e : g.edges)
      for (std::size_t k = 0; k < e.polyline.size (); ++k) {
        cloud->push_back (pcl::PointXYZ (e.polyline[k].x (), e.polyline[k].y (), e.polyline[k].z ()));
        if (k > 0)
          steps.push_back ((e.polyline[k] - e.polyline[k - 1]).norm ());
      }
    if (!cloud->empty ())
      tree.setInputCloud (cloud);
    if (!steps.empty ()) {
      radius = 4.0f * upperMedian (steps);
    }
  }
};

/** \brief True when a group's pattern is a slice of an extrusion: moved along its own
  * longest axis by half and by 0.31 of its extent, one way or the other, nine tenths of its crease points or more
  * still lie on creases of the graph (within four polyline steps, about four point
  * spacings: the scale at which the graph bridges gaps). The creases of a cornice, a
  * moulding or a fillet continue beyond any piece of them (a wide band of constant
  * curvature thins into a ladder of broken parallel lines), so every piece matches every
  * other, and the matching would report arbitrary slices of one long part as repeated
  * parts. A repeated part is bounded by its own features: moved by half its length, the
  * lines across it (the sill and arch of a window, the ends of a groove, the sides of a
  * key) land on its faces, and half of every line along it runs past its end; even where
  * the neighbours' lines continue those (a row of keys), the lines across stay off, at
  * least a third of the pattern for a key twice as wide as deep. Patterns whose 0.31
  * shift is shorter than two radii are not tested. */
bool
isExtrusionSlice (const FeatureGraph& g, const std::vector<int>& edges, const CreasePoints& creases)
{
  if (creases.cloud->empty () || !(creases.radius > 0.0f))
    return false;
  std::vector<Eigen::Vector3f> pts;
  for (const int e : edges)
    pts.insert (pts.end (), g.edges[e].polyline.begin (), g.edges[e].polyline.end ());
  if (pts.size () < 3)
    return false;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero ();
  for (const auto& p : pts)
    mean += p.cast<double> ();
  mean /= static_cast<double> (pts.size ());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
  for (const auto& p : pts) {
    const Eigen::Vector3d d = p.cast<double> () - mean;
    cov += d * d.transpose ();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (cov);
  const Eigen::Vector3f axis = eig.eigenvectors ().col (2).cast<float> ();
  float lo = std::numeric_limits<float>::infinity (), hi = -lo;
  for (const auto& p : pts) {
    const float t = axis.dot (p);
    lo = std::min (lo, t);
    hi = std::max (hi, t);
  }
  // Two shifts whose ratio is far from any small fraction: a row of equal parts (windows
  // at a regular pitch) maps onto itself under a whole number of pitches, which one shift
  // can hit by chance but not both; an extrusion maps onto itself under every shift.
  if (!(0.31f * (hi - lo) >= 2.0f * creases.radius))
    return false; // too short to tell
  pcl::Indices nn (1);
  std::vector<float> d2 (1);
  const float r2 = creases.radius * creases.radius;
  // Either way suffices (a slice at the end of its moulding slides one way only).
  for (const float fraction : {0.5f, 0.31f}) {
    bool slides = false;
    for (const float sign : {1.0f, -1.0f}) {
      const float shift = sign * fraction * (hi - lo);
      std::size_t on = 0;
      for (const auto& p : pts) {
        const Eigen::Vector3f q = p + shift * axis;
        if (creases.tree.nearestKSearch (pcl::PointXYZ (q.x (), q.y (), q.z ()), 1, nn, d2) > 0 && d2[0] <= r2)
          ++on;
      }
      slides = slides || static_cast<double> (on) >= 0.9 * static_cast<double> (pts.size ());
    }
    if (!slides)
      return false;
  }
  return true;
}

double
nodeMapCost (const FeatureGraph& g, const std::pair<int, int>* nodes, int m, double weight)
{
  if (m == 0)
    return (0.0);
  Eigen::Matrix3Xd src (3, m), dst (3, m);
  for (int k = 0; k < m; ++k) {
    src.col (k) = g.nodes[nodes[k].first].position.cast<double> ();
    dst.col (k) = g.nodes[nodes[k].second].position.cast<double> ();
  }
  if (!src.allFinite () || !dst.allFinite ())
    return (std::numeric_limits<double>::max ());
  const Eigen::Matrix4d T = Eigen::umeyama (src, dst, false);
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3> ();
  const Eigen::Vector3d t = T.topRightCorner<3, 1> ();
  const double residual = std::sqrt (((R * src).colwise () + t - dst).colwise ().squaredNorm ().mean ());
  const Eigen::Vector3d mean = dst.rowwise ().mean ();
  const double spread = std::sqrt ((dst.colwise () - mean).colwise ().squaredNorm ().mean ());
  const double c = std::max (-1.0, std::min (1.0, 0.5 * (R.trace () - 1.0)));
  const double angle = std::acos (c);
  const double cost = (spread > 0.0 ? residual / spread : 0.0) + weight * angle / kPi;
  return (std::isfinite (cost) ? cost : std::numeric_limits<double>::max ());
}

double
nodeMapCost (const FeatureGraph& g, const std::vector<std::pair<int, int>>& nodes, double weight)
{
  return (nodeMapCost (g, nodes.data (), static_cast<int> (nodes.size ()), weight));
}

/** \brief Flip an element's walking direction (both chains). */
void
flipElement (GraphEdgeCorrespondence& el)
{
  std::reverse (el.source.begin (), el.source.end ());
  std::reverse (el.target.begin (), el.target.end ());
  for (auto& x : el.source)
    x.reversed = !x.reversed;
  for (auto& x : el.target)
    x.reversed = !x.reversed;
}

void
normalizeElement (GraphEdgeCorrespondence& el)
{
  if (el.source.size () == 1 ? el.source.front ().reversed : el.source.front ().edge > el.source.back ().edge)
    flipElement (el);
}

/** \brief The outcome of one round (seed edge). */
struct RoundSolution
{
  bool valid = false;
  double score = 0.0;
  int num_complete = 0; // reference counted
  std::vector<int> source_edges, source_nodes;
  double source_weight = 0.0;
  std::vector<GraphInstance> instances;
  double work = 0.0;
  long long growths = 0;
};

/** \brief Restrict a match to the source subgraph (in_s marks) as a GraphInstance
  * (elements, target edges, covered edges; coverage holds the covered weight). */
GraphInstance
restrictMatch (const RoundMatches& rm, const MatchInfo& m, const std::vector<char>& in_s,
               const std::vector<double>& weight)
{
  GraphInstance inst;
  for (int i = m.el_begin; i < m.el_begin + m.el_count; ++i) {
    const ElementRecord& el = rm.elements[i];
    bool inside = true;
    for (int k = 0; k < el.src_count; ++k)
      inside = inside && in_s[rm.steps[el.src_begin + k].edge];
    if (!inside)
      continue;
    GraphEdgeCorrespondence c;
    for (int k = 0; k < el.src_count; ++k) {
      const Step& st = rm.steps[el.src_begin + k];
      c.source.push_back (OrientedEdge{st.edge, st.end == 1});
      inst.coverage += weight[st.edge];
    }
    for (int k = 0; k < el.tgt_count; ++k) {
      const Step& st = rm.steps[el.tgt_begin + k];
      c.target.push_back (OrientedEdge{st.edge, st.end == 1});
      inst.edges.push_back (st.edge);
    }
    inst.covered_edges += el.src_count;
    inst.deviation += el.deviation;
    inst.elements.push_back (std::move (c));
  }
  std::sort (inst.edges.begin (), inst.edges.end ());
  inst.seed_target_edge = m.seed_target;
  inst.seed_reversed = m.seed_reversed;
  return (inst);
}

/** \brief Node map restricted to the chain ends of the kept elements, completeness,
  * normalised and sorted elements. The cost is left to the caller. */
void
finishInstance (const FeatureGraph& g, const RoundMatches& rm, const MatchInfo& m, int n_s, GraphInstance& inst)
{
  std::vector<int> end_nodes;
  for (const auto& el : inst.elements) {
    const auto& f = el.source.front ();
    const auto& l = el.source.back ();
    end_nodes.push_back (f.reversed ? g.edges[f.edge].target : g.edges[f.edge].source);
    end_nodes.push_back (l.reversed ? g.edges[l.edge].source : g.edges[l.edge].target);
  }
  std::sort (end_nodes.begin (), end_nodes.end ());
  for (int i = m.node_begin; i < m.node_begin + m.node_count; ++i)
    if (std::binary_search (end_nodes.begin (), end_nodes.end (), rm.nodes[i].first))
      inst.nodes.push_back (rm.nodes[i]);
  inst.complete = inst.covered_edges == n_s;
  for (auto& el : inst.elements)
    normalizeElement (el);
  std::sort (inst.elements.begin (), inst.elements.end (),
             [] (const GraphEdgeCorrespondence& a, const GraphEdgeCorrespondence& b) {
               return (a.source.front ().edge < b.source.front ().edge);
             });
}

/** \brief Output order of a group's instances (and acceptance order within a round):
  * complete first, larger coverage, lower cost, lower deviation, lower seed target. */
template <typename A, typename B>
int
compareMatchQuality (const A& a, const B& b)
{
  // The quality part of both orders below: complete first, larger coverage, lower cost,
  // lower deviation. < 0: a first, > 0: b first, 0: a tie on all four.
  if (a.complete != b.complete)
    return (a.complete ? -1 : 1);
  if (std::abs (a.coverage - b.coverage) > 1e-9)
    return (a.coverage > b.coverage ? -1 : 1);
  if (a.cost != b.cost)
    return (a.cost < b.cost ? -1 : 1);
  if (a.deviation != b.deviation)
    return (a.deviation < b.deviation ? -1 : 1);
  return (0);
}

bool
instanceBefore (const GraphInstance& a, const GraphInstance& b)
{
  if (const int q = compareMatchQuality (a, b))
    return (q < 0);
  if (a.seed_target_edge != b.seed_target_edge)
    return (a.seed_target_edge < b.seed_target_edge);
  return (a.seed_reversed < b.seed_reversed);
}

class RoundEvaluator
{
public:
  RoundEvaluator (const Context& c, Scratch& s) : c_ (c), s_ (s), grower_ (c, s) {}

  RoundSolution
  evaluate (int seed)
  {
    const double work0 = s_.work;
    const long long growths0 = s_.growths;
    RoundSolution sol;
    evaluateImpl (seed, sol);
    sol.work = s_.work - work0;
    sol.growths = s_.growths - growths0;
    return (sol);
  }

private:
  double
  cost (MatchInfo& m) const
  {
    if (std::isnan (m.cost))
      m.cost = nodeMapCost (c_.g, rm_.nodes.data () + m.node_begin, m.node_count, c_.p.rotation_preference);
    return (m.cost);
  }

  /** \brief a larger than b: weight, edges, elements, then (lazily) cost, deviation. */
  bool
  larger (MatchInfo& a, MatchInfo& b) const
  {
    if (std::abs (a.weight - b.weight) > 1e-9)
      return (a.weight > b.weight);
    if (a.src_count != b.src_count)
      return (a.src_count > b.src_count);
    if (a.num_elements != b.num_elements)
      return (a.num_elements > b.num_elements);
    const double ca = cost (a), cb = cost (b);
    if (ca != cb)
      return (ca < cb);
    return (a.deviation < b.deviation);
  }

  /** \brief Tie-break cost of a match restricted to the source subgraph (in_s): its node
    * pairs at the chain ends of the elements inside. */
  double
  restrictedCost (const MatchInfo& m)
  {
    auto& ends = s_.end_nodes;
    ends.clear ();
    for (int i = m.el_begin; i < m.el_begin + m.el_count; ++i) {
      const ElementRecord& el = rm_.elements[i];
      bool inside = true;
      for (int j = 0; j < el.src_count; ++j)
        inside = inside && s_.in_s[rm_.steps[el.src_begin + j].edge];
      if (!inside)
        continue;
      const Step& f = rm_.steps[el.src_begin];
      const Step& l = rm_.steps[el.src_begin + el.src_count - 1];
      ends.push_back (c_.g.edges[f.edge].ends[f.end].node);
      ends.push_back (c_.g.edges[l.edge].ends[1 - l.end].node);
    }
    std::sort (ends.begin (), ends.end ());
    auto& pairs = s_.node_pairs;
    pairs.clear ();
    for (int i = m.node_begin; i < m.node_begin + m.node_count; ++i)
      if (std::binary_search (ends.begin (), ends.end (), rm_.nodes[i].first))
        pairs.push_back (rm_.nodes[i]);
    return (nodeMapCost (c_.g, pairs, c_.p.rotation_preference));
  }

  void
  evaluateImpl (int seed, RoundSolution& sol)
  {
    const auto& g = c_.g;
    const auto& p = c_.p;
    rm_.clear ();
    const auto& cands = c_.candidatesOf (seed);
    for (std::size_t i = 0; i < cands.size (); ++i)
      if (c_.available[cands[i].edge])
        grower_.grow (seed, cands[i], static_cast<int> (i), rm_);
    auto& infos = rm_.infos;
    if (infos.empty ())
      return;
    // The largest match defines the source subgraph.
    std::size_t best = 0;
    for (std::size_t i = 1; i < infos.size (); ++i)
      if (larger (infos[i], infos[best]))
        best = i;
    const MatchInfo& largest = infos[best];
    sol.source_edges.assign (rm_.source_edges.begin () + largest.src_begin,
                             rm_.source_edges.begin () + largest.src_begin + largest.src_count);
    sol.source_weight = largest.weight;
    const int n_s = static_cast<int> (sol.source_edges.size ());
    for (const int e : sol.source_edges)
      s_.in_s[e] = 1;
    {
      std::vector<int> nodes;
      for (const int e : sol.source_edges) {
        nodes.push_back (g.edges[e].source);
        nodes.push_back (g.edges[e].target);
      }
      std::sort (nodes.begin (), nodes.end ());
      nodes.erase (std::unique (nodes.begin (), nodes.end ()), nodes.end ());
      sol.source_nodes = std::move (nodes);
    }

    // Filter by overlap and self-overlap on the flat records.
    struct Kept
    {
      int info;
      double coverage;
      int covered_edges;
      bool complete;
      double deviation;
      double cost;
      int tgt_begin, tgt_count; // in tgt_edges
    };
    std::vector<Kept> kept;
    std::vector<int>& tgt_edges = s_.tgt_edges;
    tgt_edges.clear ();
    for (std::size_t mi = 0; mi < infos.size (); ++mi) {
      const MatchInfo& m = infos[mi];
      Kept k{static_cast<int> (mi), 0.0, 0, false, 0.0, 0.0, static_cast<int> (tgt_edges.size ()), 0};
      bool overlaps_source = false;
      for (int i = m.el_begin; i < m.el_begin + m.el_count && !overlaps_source; ++i) {
        const ElementRecord& el = rm_.elements[i];
        bool inside = true;
        double w = 0.0;
        for (int j = 0; j < el.src_count; ++j) {
          const int e = rm_.steps[el.src_begin + j].edge;
          inside = inside && s_.in_s[e];
          w += c_.weight[e];
        }
        if (!inside)
          continue;
        k.coverage += w;
        k.covered_edges += el.src_count;
        k.deviation += el.deviation;
        for (int j = 0; j < el.tgt_count; ++j) {
          const int e = rm_.steps[el.tgt_begin + j].edge;
          overlaps_source = overlaps_source || s_.in_s[e];
          tgt_edges.push_back (e);
        }
      }
      k.coverage /= sol.source_weight;
      if (overlaps_source || k.covered_edges == 0 || k.coverage + 1e-9 < p.min_overlap) {
        tgt_edges.resize (k.tgt_begin);
        continue;
      }
      k.tgt_count = static_cast<int> (tgt_edges.size ()) - k.tgt_begin;
      k.complete = k.covered_edges == n_s;
      kept.push_back (k);
    }

    // Only records that share target edges compete; they need the tie-break cost.
    std::vector<int>& count = s_.edge_count;
    for (const auto& k : kept)
      for (int j = k.tgt_begin; j < k.tgt_begin + k.tgt_count; ++j)
        ++count[tgt_edges[j]];
    for (auto& k : kept) {
      bool shared = false;
      for (int j = k.tgt_begin; j < k.tgt_begin + k.tgt_count; ++j)
        shared = shared || count[tgt_edges[j]] > 1;
      k.cost = shared ? restrictedCost (infos[k.info]) : 0.0;
    }
    for (const auto& k : kept)
      for (int j = k.tgt_begin; j < k.tgt_begin + k.tgt_count; ++j)
        count[tgt_edges[j]] = 0;

    // Greedy acceptance of target-disjoint records (order of instanceBefore).
    std::vector<std::size_t> order (kept.size ());
    std::iota (order.begin (), order.end (), 0);
    auto before = [&kept, &infos] (std::size_t i, std::size_t j) {
      const Kept& a = kept[i];
      const Kept& b = kept[j];
      if (const int q = compareMatchQuality (a, b))
        return (q < 0);
      const MatchInfo& x = infos[a.info];
      const MatchInfo& y = infos[b.info];
      if (x.seed_target != y.seed_target)
        return (x.seed_target < y.seed_target);
      if (x.seed_reversed != y.seed_reversed)
        return (x.seed_reversed < y.seed_reversed);
      return (i < j);
    };
    std::sort (order.begin (), order.end (), before);
    int complete = 0;
    for (const std::size_t i : order) {
      const Kept& k = kept[i];
      bool conflict = false;
      for (int j = k.tgt_begin; j < k.tgt_begin + k.tgt_count; ++j)
        conflict = conflict || s_.taken[tgt_edges[j]];
      if (conflict)
        continue;
      for (int j = k.tgt_begin; j < k.tgt_begin + k.tgt_count; ++j)
        s_.taken[tgt_edges[j]] = 1;
      complete += k.complete ? 1 : 0;
      GraphInstance inst = restrictMatch (rm_, infos[k.info], s_.in_s, c_.weight);
      inst.coverage = k.coverage;
      finishInstance (g, rm_, infos[k.info], n_s, inst);
      inst.cost = k.cost;
      sol.instances.push_back (std::move (inst));
    }
    for (const auto& inst : sol.instances)
      for (const int e : inst.edges)
        s_.taken[e] = 0;
    for (const int e : sol.source_edges)
      s_.in_s[e] = 0;
    sol.num_complete = 1 + complete;
    const int n_elements = n_s + static_cast<int> (sol.source_nodes.size ());
    sol.valid = sol.num_complete >= p.min_complete_instances && n_elements >= p.min_elements;
    sol.score = sol.valid ? static_cast<double> (sol.num_complete) * sol.source_weight : 0.0;
  }

  const Context& c_;
  Scratch& s_;
  Grower grower_;
  RoundMatches rm_;
};

/** \brief Passes with fewer pending seeds run on one thread (small graphs: the
  * parallel region would cost more than it saves). */
constexpr int kParallelMinSeeds = 128;

/** \brief The edges a solution explains: its source edges and its complete instances. */
std::vector<int>
explainedEdges (const RoundSolution& sol)
{
  std::vector<int> edges = sol.source_edges;
  for (const auto& inst : sol.instances)
    if (inst.complete)
      edges.insert (edges.end (), inst.edges.begin (), inst.edges.end ());
  return (edges);
}

void
markExplained (const RoundSolution& sol, std::atomic<char>* flags, char value)
{
  for (const int e : explainedEdges (sol))
    flags[e].store (value, std::memory_order_relaxed);
}

/** \brief Strictly better solution: higher score, then more instances. */
bool
betterSolution (const RoundSolution& a, const RoundSolution& b)
{
  if (std::abs (a.score - b.score) > 1e-9)
    return (a.score > b.score);
  return (a.instances.size () > b.instances.size ());
}

} // namespace

////////////////////////////////////////////////////////////////////////////////////////
GraphMatching::GraphMatching () : name_ ("GraphMatching") {}

////////////////////////////////////////////////////////////////////////////////////////
bool
GraphMatching::initCompute ()
{
  if (!graph_) {
    PCL_ERROR ("[pcl_subsym::%s::compute] No input graph given!\n", name_.c_str ());
    return (false);
  }
  const auto& p = params_;
  const char* bad = nullptr;
  if (!(p.max_length_ratio >= 1.0) || !std::isfinite (p.max_length_ratio))
    bad = "max_length_ratio must be finite and >= 1";
  else if (!(p.max_curvature_factor >= 1.0) || !std::isfinite (p.max_curvature_factor))
    bad = "max_curvature_factor must be finite and >= 1";
  else if (!(p.zero_curvature >= 0.0f))
    bad = "zero_curvature must be >= 0";
  else if (p.max_degree_difference < 0)
    bad = "max_degree_difference must be >= 0";
  else if (!(p.max_angle_difference_deg >= 0.0))
    bad = "max_angle_difference_deg must be >= 0";
  else if (p.max_skipped_nodes < 0)
    bad = "max_skipped_nodes must be >= 0";
  else if (!(p.max_skip_turn_angle >= 0.0f))
    bad = "max_skip_turn_angle must be >= 0";
  else if (p.min_elements < 1)
    bad = "min_elements must be >= 1";
  else if (p.rounds < 1 || p.outer_iterations < 1)
    bad = "rounds and outer_iterations must be >= 1";
  else if (!(p.min_overlap >= 0.0 && p.min_overlap <= 1.0))
    bad = "min_overlap must be in [0, 1]";
  else if (p.min_complete_instances < 2)
    bad = "min_complete_instances must be >= 2";
  else if (p.max_groups < 0)
    bad = "max_groups must be >= 0";
  else if (!(p.max_work >= 0.0) || !(p.max_total_work >= 0.0))
    bad = "max_work and max_total_work must be >= 0";
  else if (!(p.lookahead_penalty >= 0.0f))
    bad = "lookahead_penalty must be >= 0";
  else if (!(p.rotation_preference >= 0.0f))
    bad = "rotation_preference must be >= 0";
  else if (p.threads < 0)
    bad = "threads must be >= 0";
  if (bad) {
    PCL_ERROR ("[pcl_subsym::%s::compute] Invalid parameter: %s!\n", name_.c_str (), bad);
    return (false);
  }
  const FeatureGraph& g = *graph_;
  const int n = static_cast<int> (g.nodes.size ());
  const int m = static_cast<int> (g.edges.size ());
  for (int v = 0; v < n; ++v) {
    const auto& node = g.nodes[v];
    if (node.degree != static_cast<int> (node.edges.size ())) {
      PCL_ERROR ("[pcl_subsym::%s::compute] Node %d: degree %d but %zu edge ends (call "
                 "FeatureGraph::updateAttributes)!\n",
                 name_.c_str (), v, node.degree, node.edges.size ());
      return (false);
    }
    for (const int e : node.edges)
      if (e < 0 || e >= m || (g.edges[e].source != v && g.edges[e].target != v)) {
        PCL_ERROR ("[pcl_subsym::%s::compute] Node %d lists edge %d which is not incident!\n", name_.c_str (), v, e);
        return (false);
      }
  }
  for (int e = 0; e < m; ++e) {
    const auto& edge = g.edges[e];
    if (edge.source < 0 || edge.source >= n || edge.target < 0 || edge.target >= n) {
      PCL_ERROR ("[pcl_subsym::%s::compute] Edge %d: node id out of range!\n", name_.c_str (), e);
      return (false);
    }
    for (int k = 0; k < 2; ++k) {
      const auto& end = edge.ends[k];
      const int node = k == 0 ? edge.source : edge.target;
      if (end.node != node || end.adjacent.size () + 1 != g.nodes[node].edges.size ()) {
        PCL_ERROR ("[pcl_subsym::%s::compute] Edge %d: end attributes missing or stale "
                   "(call FeatureGraph::updateAttributes)!\n",
                   name_.c_str (), e);
        return (false);
      }
      for (const auto& a : end.adjacent)
        if (a.edge < 0 || a.edge >= m || a.end < 0 || a.end > 1) {
          PCL_ERROR ("[pcl_subsym::%s::compute] Edge %d: adjacency out of range!\n", name_.c_str (), e);
          return (false);
        }
    }
  }
  return (true);
}

////////////////////////////////////////////////////////////////////////////////////////
bool
GraphMatching::compute (GraphMatchingResult& result)
{
  result.clear ();
  if (!initCompute ())
    return (false);
  const FeatureGraph& g = *graph_;
  const GraphMatchingParameters& p = params_;
  const int threads = threadCount (p.threads);

  Context ctx (g, p);
  ctx.prepare (edge_indices_);
  const int m = static_cast<int> (g.edges.size ());
  const int total_rounds = p.rounds * p.outer_iterations;

  double total_work = 0.0;
  const CreasePoints creases (g);
  for (int group = 0; p.max_groups == 0 || group < p.max_groups; ++group) {
    // This search's budget: max_work, capped by what is left of max_total_work.
    double budget = p.max_work;
    if (p.max_total_work > 0.0) {
      const double left = p.max_total_work - total_work;
      if (left <= 0.0) {
        result.statistics.budget_exhausted = true;
        break;
      }
      budget = budget > 0.0 ? std::min (budget, left) : left;
    }
    std::vector<int> avail;
    for (int e = 0; e < m; ++e)
      if (ctx.available[e])
        avail.push_back (e);
    if (avail.empty ())
      break;
    ++result.statistics.searches;

    // Draw the seed edges of every round; outer iteration o has its own engine.
    std::vector<int> round_seed (total_rounds);
    std::vector<int> first (m, -1);
    std::vector<int> order; // distinct seed edges in first-draw order
    for (int o = 0; o < p.outer_iterations; ++o) {
      std::mt19937_64 engine (splitmix64 (splitmix64 (splitmix64 (p.seed) ^ static_cast<std::uint64_t> (group)) ^
                                          static_cast<std::uint64_t> (o)));
      for (int r = 0; r < p.rounds; ++r) {
        const int e = avail[drawIndex (engine (), avail.size ())];
        round_seed[o * p.rounds + r] = e;
        if (first[e] < 0) {
          first[e] = static_cast<int> (order.size ());
          order.push_back (e);
        }
      }
    }
    result.statistics.rounds += total_rounds;

    // Evaluate distinct seeds in draw order. A seed edge inside the reference or a
    // complete instance of the best solution so far is skipped (it would rebuild that
    // group from another reference), and the seeds stop when the work budget is spent.
    // The rule is sequential; it is applied exactly in a sequential replay (phase 2)
    // after a parallel phase (1) that evaluates the seeds speculatively with the rule
    // applied to whatever best solution the threads know so far; phase 2 evaluates any
    // seed it needs that phase 1 skipped. Seeds skipped because of a best solution that
    // was superseded later are reconsidered in a further pass, until every seed not
    // explained by the final best has been evaluated. The result is a pure function of
    // the draws: it does not depend on the thread count or on timing.
    const int n_seeds = static_cast<int> (order.size ());
    std::vector<RoundSolution> solutions (n_seeds);
    std::vector<char> done (n_seeds, 0), evaluated (n_seeds, 0), explained (m, 0);
    std::vector<int> pending (n_seeds);
    std::iota (pending.begin (), pending.end (), 0);
    std::unique_ptr<std::atomic<char>[]> spec_explained (new std::atomic<char>[m]);
    std::atomic<char>* explained_ptr = spec_explained.get ();
    Scratch replay_scratch (ctx);
    RoundEvaluator replay (ctx, replay_scratch);
    const bool skip = p.skip_explained_seeds;
    int best_seed = -1, evaluated_count = 0;
    double work = 0.0;
    bool exhausted = false;
    auto precedes = [&solutions] (int i, int j) {
      return (betterSolution (solutions[i], solutions[j]) || (!betterSolution (solutions[j], solutions[i]) && i < j));
    };
    while (!pending.empty () && !exhausted) {
      // Phase 1.
      for (int e = 0; e < m; ++e)
        explained_ptr[e].store (explained[e], std::memory_order_relaxed);
      std::atomic<bool> stop (false);
      double spec_work = work;
      int spec_best = best_seed;
      const double spec_budget = 1.25 * budget;
      const int n_pending = static_cast<int> (pending.size ());
      const int pass_threads = n_pending >= kParallelMinSeeds ? threads : 1;
#pragma omp parallel num_threads(pass_threads) default(none)                                                           \
    shared(ctx, order, solutions, done, stop, spec_work, spec_best, n_pending, pending, skip, spec_budget,             \
           explained_ptr, budget, precedes)
      {
        Scratch scratch (ctx);
        RoundEvaluator evaluator (ctx, scratch);
#pragma omp for schedule(dynamic, 1)
        for (int k = 0; k < n_pending; ++k) {
          const int i = pending[k];
          if (stop.load (std::memory_order_relaxed) || done[i])
            continue;
          if (skip && explained_ptr[order[i]].load (std::memory_order_relaxed))
            continue;
          RoundSolution sol = evaluator.evaluate (order[i]);
#pragma omp critical(pcl_subsym_graph_matching_spec)
          {
            spec_work += sol.work;
            if (budget > 0.0 && spec_work >= spec_budget)
              stop.store (true, std::memory_order_relaxed);
            solutions[i] = std::move (sol);
            done[i] = 1;
            if (skip && solutions[i].valid && (spec_best < 0 || precedes (i, spec_best))) {
              if (spec_best >= 0)
                markExplained (solutions[spec_best], explained_ptr, 0);
              markExplained (solutions[i], explained_ptr, 1);
              spec_best = i;
            }
          }
        }
      }
      // Phase 2.
      std::vector<int> skipped;
      for (const int i : pending) {
        if (exhausted)
          break;
        if (skip && explained[order[i]]) {
          skipped.push_back (i);
          continue;
        }
        if (!done[i]) {
          solutions[i] = replay.evaluate (order[i]);
          done[i] = 1;
        }
        evaluated[i] = 1;
        ++evaluated_count;
        result.statistics.candidate_pairs += static_cast<long long> (ctx.candidatesOf (order[i]).size ());
        work += solutions[i].work;
        result.statistics.growths += solutions[i].growths;
        if (solutions[i].valid && (best_seed < 0 || precedes (i, best_seed))) {
          if (best_seed >= 0)
            for (const int e : explainedEdges (solutions[best_seed]))
              explained[e] = 0;
          best_seed = i;
          for (const int e : explainedEdges (solutions[best_seed]))
            explained[e] = 1;
        }
        if (budget > 0.0 && work >= budget)
          exhausted = true;
      }
      pending.clear ();
      for (const int i : skipped)
        if (!explained[order[i]])
          pending.push_back (i);
    }
    // Free the speculative solutions that were not used.
    for (int i = 0; i < n_seeds; ++i)
      if (!evaluated[i])
        solutions[i] = RoundSolution ();
    result.statistics.seeds_evaluated += evaluated_count;

    result.statistics.work += work;
    total_work += work;
    result.statistics.budget_exhausted = result.statistics.budget_exhausted || exhausted;

    // Best round: highest score, then more instances, then the earliest round.
    int best_round = -1;
    for (int k = 0; k < total_rounds; ++k) {
      const int i = first[round_seed[k]];
      if (!evaluated[i] || !solutions[i].valid)
        continue;
      if (best_round < 0 || betterSolution (solutions[i], solutions[first[round_seed[best_round]]]))
        best_round = k;
    }
    if (best_round < 0)
      break;

    RoundSolution& sol = solutions[first[round_seed[best_round]]];
    if (isExtrusionSlice (g, sol.source_edges, creases)) {
      // Not a group; its edges take no part in the later searches.
      ++result.statistics.rejected_slices;
      --group;
      for (const int e : sol.source_edges)
        ctx.available[e] = 0;
      for (const auto& inst : sol.instances)
        for (const int e : inst.edges)
          ctx.available[e] = 0;
      continue;
    }
    GraphMatchGroup out;
    out.source_edges = sol.source_edges;
    out.source_nodes = sol.source_nodes;
    for (const int e : out.source_edges) {
      GraphEdgeCorrespondence el;
      el.source.push_back (OrientedEdge{e, false});
      el.target.push_back (OrientedEdge{e, false});
      out.reference.elements.push_back (el);
    }
    for (const int v : out.source_nodes)
      out.reference.nodes.emplace_back (v, v);
    out.reference.edges = out.source_edges;
    out.reference.covered_edges = static_cast<int> (out.source_edges.size ());
    out.reference.complete = true;
    out.reference.coverage = 1.0;
    out.instances = std::move (sol.instances);
    for (auto& inst : out.instances)
      inst.cost = nodeMapCost (g, inst.nodes, p.rotation_preference);
    std::stable_sort (out.instances.begin (), out.instances.end (), instanceBefore);
    out.score = sol.score;
    out.num_complete = sol.num_complete;
    out.seed_edge = round_seed[best_round];
    out.outer_iteration = best_round / p.rounds;
    out.round = best_round % p.rounds;
    out.seeds_evaluated = evaluated_count;
    out.work = work;
    for (const int e : out.source_edges)
      ctx.available[e] = 0;
    for (const auto& inst : out.instances)
      for (const int e : inst.edges)
        ctx.available[e] = 0;
    result.groups.push_back (std::move (out));
  }
  return (true);
}

////////////////////////////////////////////////////////////////////////////////////////
bool
GraphMatching::growMatch (int seed_edge, int target_edge, bool reversed, GraphInstance& match,
                          std::vector<int>* source_edges)
{
  match = GraphInstance ();
  if (source_edges)
    source_edges->clear ();
  if (!initCompute ())
    return (false);
  const FeatureGraph& g = *graph_;
  const int m = static_cast<int> (g.edges.size ());
  if (seed_edge < 0 || seed_edge >= m || target_edge < 0 || target_edge >= m) {
    PCL_ERROR ("[pcl_subsym::%s::growMatch] Edge id out of range!\n", name_.c_str ());
    return (false);
  }
  GraphMatchingParameters local = params_;
  local.min_elements = 1;
  Context ctx (g, local);
  ctx.prepare (edge_indices_);
  if (!ctx.valid[seed_edge] || !ctx.valid[target_edge])
    return (false);
  Scratch scratch (ctx);
  Grower grower (ctx, scratch);
  RoundMatches rm;
  if (!grower.grow (seed_edge, Candidate{target_edge, reversed ? 1 : 0}, 0, rm))
    return (false);
  const MatchInfo& x = rm.infos.front ();
  const std::vector<char> all (m, 1);
  match = restrictMatch (rm, x, all, ctx.weight);
  match.coverage = 1.0;
  finishInstance (g, rm, x, match.covered_edges, match);
  match.cost = nodeMapCost (g, match.nodes, local.rotation_preference);
  if (source_edges)
    source_edges->assign (rm.source_edges.begin () + x.src_begin, rm.source_edges.begin () + x.src_begin + x.src_count);
  return (true);
}

////////////////////////////////////////////////////////////////////////////////////////
std::vector<GraphEdgePair>
edgePairs (const FeatureGraph& g, const GraphInstance& instance)
{
  std::vector<GraphEdgePair> pairs;
  const int n_edges = static_cast<int> (g.edges.size ());
  auto ranges = [&g, n_edges] (const std::vector<OrientedEdge>& chain) {
    std::vector<std::pair<double, double>> r;
    double total = 0.0;
    std::vector<double> l;
    for (const auto& x : chain) {
      const double len = x.edge >= 0 && x.edge < n_edges ? g.edges[x.edge].length : 0.0;
      l.push_back (len);
      total += len;
    }
    double acc = 0.0;
    for (std::size_t k = 0; k < chain.size (); ++k) {
      const double a = total > 0.0 ? acc / total : static_cast<double> (k) / chain.size ();
      acc += l[k];
      const double b = total > 0.0 ? acc / total : static_cast<double> (k + 1) / chain.size ();
      r.emplace_back (a, b);
    }
    return (r);
  };
  for (const auto& el : instance.elements) {
    const auto rs = ranges (el.source);
    const auto rt = ranges (el.target);
    for (std::size_t i = 0; i < el.source.size (); ++i)
      for (std::size_t j = 0; j < el.target.size (); ++j) {
        const double lo = std::max (rs[i].first, rt[j].first);
        const double hi = std::min (rs[i].second, rt[j].second);
        if (hi - lo > 1e-9 || (el.source.size () == 1 && el.target.size () == 1))
          pairs.push_back (
              GraphEdgePair{el.source[i].edge, el.target[j].edge, el.source[i].reversed != el.target[j].reversed});
      }
  }
  return (pairs);
}

////////////////////////////////////////////////////////////////////////////////////////
void
nodeCorrespondences (const FeatureGraph& g, const GraphInstance& instance, pcl::Correspondences& correspondences)
{
  correspondences.clear ();
  const int n = static_cast<int> (g.nodes.size ());
  for (const auto& nm : instance.nodes) {
    if (nm.first < 0 || nm.first >= n || nm.second < 0 || nm.second >= n)
      continue;
    const auto& a = g.nodes[nm.first];
    const auto& b = g.nodes[nm.second];
    if (a.point_index < 0 || b.point_index < 0)
      continue;
    correspondences.emplace_back (a.point_index, b.point_index, (a.position - b.position).norm ());
  }
}

} // namespace pcl_subsym
