/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * SeededMatching (see seeded_matching.h).
 */
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/matching/seeded_matching.h>

#include "region_image.h"

#include <pcl/console/print.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>

namespace pcl_subsym
{

namespace
{

/** Signed angle from a to b around n, both projected onto the plane orthogonal to n. */
double
signedAngle (const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& n)
{
  const Eigen::Vector3d pa = a - a.dot (n) * n, pb = b - b.dot (n) * n;
  return std::atan2 (n.dot (pa.cross (pb)), pa.dot (pb));
}

double
wrapAngle (double a)
{
  while (a > M_PI)
    a -= 2.0 * M_PI;
  while (a < -M_PI)
    a += 2.0 * M_PI;
  return a;
}

/** The pattern's geometry: edges between types, their mean chord lengths, and the mean
  * signed angle (with its tolerance) between every two pattern edges at a type. */
struct Pattern
{
  std::vector<std::pair<int, int>> edges;
  std::vector<double> length;
  /** incident[k]: (other type, pattern edge) pairs. */
  std::vector<std::vector<std::pair<int, int>>> incident;
  /** (type k, edge p, edge q), p < q, at (k × P + p) × P + q → (mean angle from p's
    * chord to q's, tolerance). */
  std::vector<std::pair<double, double>> angles;
  /** Breadth-first tree from type 0: (parent, child) in visiting order. */
  std::vector<std::pair<int, int>> tree;
};

/** Union-find root. */
int
root (std::vector<int>& parent, int a)
{
  while (parent[a] != a)
    a = parent[a] = parent[parent[a]];
  return a;
}

/** One match of the pattern: the graph node of each clicked type (-1 = missing). */
struct Tuple
{
  std::vector<int> nodes;
  int mapped = 0;
  double deviation = 0.0;
  double cost = 0.0;
  /** 1 − the correlation of its region image with the examples' mean (0 unverified). */
  double region = 0.0;
  /** Rotation angle of its rigid fit onto the first example (radians). */
  double rotation = 0.0;
  /** The corners by type after the region refinement (NaN where missing; empty = the
    * nodes' positions). */
  std::vector<Eigen::Vector3d> corners;
};

/** Indices of the 2D convex hull of points, counter-clockwise (monotone chain). */
std::vector<int>
convexHullOrder (const std::vector<Eigen::Vector2d>& p)
{
  std::vector<int> order (p.size ());
  std::iota (order.begin (), order.end (), 0);
  std::sort (order.begin (), order.end (),
             [&] (int a, int b) { return p[a].x () != p[b].x () ? p[a].x () < p[b].x () : p[a].y () < p[b].y (); });
  auto turn = [&] (int o, int a, int b) {
    return (p[a].x () - p[o].x ()) * (p[b].y () - p[o].y ()) - (p[a].y () - p[o].y ()) * (p[b].x () - p[o].x ());
  };
  const int n = static_cast<int> (p.size ());
  std::vector<int> hull (2 * n + 1);
  int h = 0;
  for (int i = 0; i < n; ++i) {
    while (h >= 2 && turn (hull[h - 2], hull[h - 1], order[i]) <= 0.0)
      --h;
    hull[h++] = order[i];
  }
  for (int i = n - 1, t = h + 1; i > 0; --i) {
    while (h >= t && turn (hull[h - 2], hull[h - 1], order[i - 1]) <= 0.0)
      --h;
    hull[h++] = order[i - 1];
  }
  hull.resize (std::max (h - 1, 0));
  return hull;
}

/** A match's corners as a convex polygon in their own plane, for the overlap test. */
struct Outline
{
  Eigen::Vector3d centroid, normal, u, v;
  std::vector<Eigen::Vector2d> hull;

  explicit Outline (const std::vector<Eigen::Vector3d>& pts)
  {
    const detail::PointsPlane plane = detail::fitPlane (pts);
    centroid = plane.centroid;
    normal = plane.normal;
    u = plane.major;
    v = normal.cross (u);
    std::vector<Eigen::Vector2d> q;
    for (const auto& x : pts)
      q.emplace_back ((x - centroid).dot (u), (x - centroid).dot (v));
    for (const int i : convexHullOrder (q))
      hull.push_back (q[i]);
  }

  bool
  contains (const Eigen::Vector3d& x) const
  {
    const Eigen::Vector3d d = x - centroid;
    const Eigen::Vector2d q (d.dot (u), d.dot (v));
    if (hull.size () < 3)
      return false;
    for (std::size_t i = 0; i < hull.size (); ++i) {
      const Eigen::Vector2d& a = hull[i];
      const Eigen::Vector2d& b = hull[(i + 1) % hull.size ()];
      if ((b.x () - a.x ()) * (q.y () - a.y ()) - (b.y () - a.y ()) * (q.x () - a.x ()) < 0.0)
        return false;
    }
    return true;
  }
};

/** The closest-point objective of points moved onto a cloud: per point p, move (p, y, J)
  * gives its moved position y and the 3 × D Jacobian of y in the D unknowns; its nearest
  * cloud point (within sqrt (reach2), else it is left out) contributes the squared
  * point-to-plane distance plus point_weight × the squared distance. With H and g it
  * also adds the Gauss–Newton normal equations of the increment (H δ = g).
  * \return the RMS of the contributions and their count. */
template <int D, typename Move>
std::pair<double, std::size_t>
closestPointObjective (const std::vector<Eigen::Vector3d>& points, const Move& move,
                       const pcl::PointCloud<pcl::PointNormal>& cloud, const pcl::search::Search<pcl::PointNormal>& tree,
                       double reach2, double point_weight, Eigen::Matrix<double, D, D>* H,
                       Eigen::Matrix<double, D, 1>* g)
{
  double sum = 0.0;
  std::size_t n = 0;
  pcl::Indices idx (1);
  std::vector<float> d2 (1);
  Eigen::Vector3d y0;
  Eigen::Matrix<double, 3, D> J;
  for (const auto& p : points) {
    move (p, y0, J);
    pcl::PointNormal q;
    q.getVector3fMap () = y0.cast<float> ();
    if (tree.nearestKSearch (q, 1, idx, d2) < 1 || d2[0] > reach2)
      continue;
    const Eigen::Vector3d y = cloud[idx[0]].getVector3fMap ().cast<double> ();
    const Eigen::Vector3d nrm = cloud[idx[0]].getNormalVector3fMap ().cast<double> ();
    const Eigen::Vector3d d = y0 - y;
    const double plane = nrm.allFinite () ? nrm.dot (d) : 0.0;
    sum += plane * plane + point_weight * d.squaredNorm ();
    ++n;
    if (H) {
      if (nrm.allFinite ()) {
        const Eigen::Matrix<double, 1, D> jn = nrm.transpose () * J;
        *H += jn.transpose () * jn;
        *g -= jn.transpose () * plane;
      }
      *H += point_weight * J.transpose () * J;
      *g -= point_weight * J.transpose () * d;
    }
  }
  return {n ? std::sqrt (sum / static_cast<double> (n)) : std::numeric_limits<double>::infinity (), n};
}

/** The search of SeededMatching::compute, in its named steps (see seeded_matching.h):
  * orient the normals, build the pattern, the neighbourhoods, grow the matches, verify
  * their regions, select, and emit the group. */
class SeededSearch
{
public:
  SeededSearch (SeededGraphResult& graph, const SeededFeatureGraph& builder, const SeededMatchingParameters& params,
                const std::string& name, SeededMatchingResult& result)
    : g_ (graph.graph)
    , seeded_ (graph)
    , builder_ (builder)
    , params_ (params)
    , name_ (name)
    , result_ (result)
    , examples_ (graph.example_nodes)
    , E_ (static_cast<int> (examples_.size ()))
    , K_ (static_cast<int> (examples_[0].size ()))
    , N_ (static_cast<int> (g_.nodes.size ()))
  {}

  void
  run ()
  {
    orientNormals ();
    buildPattern ();
    buildNeighbourhoods ();
    std::vector<Tuple> found = growMatches ();
    if (params_.verify_regions)
      verifyRegions (found);
    // Region first; the rotation tie-break decides between the turned copies of one
    // symmetric part (a rectangle matched from each of its corners looks the same).
    const double turn = params_.rotation_preference / M_PI;
    std::stable_sort (found.begin (), found.end (), [turn] (const Tuple& a, const Tuple& b) {
      const double ka = a.region + turn * a.rotation, kb = b.region + turn * b.rotation;
      return a.mapped != b.mapped ? a.mapped > b.mapped : ka != kb ? ka < kb : a.cost < b.cost;
    });
    std::vector<std::vector<int>> chosen = select (found);
    emitGroup (chosen);
  }

private:
  Eigen::Vector3d
  pos (int v) const
  {
    return g_.nodes[v].position.cast<double> ();
  }

  /** Mean chord between two clicked types over the examples. */
  double
  lengthOf (int k, int l) const
  {
    double mean = 0.0;
    for (int e = 0; e < E_; ++e)
      mean += (pos (examples_[e][k]) - pos (examples_[e][l])).norm () / E_;
    return mean;
  }

  /** Normals oriented like the first example's. */
  void
  orientNormals ()
  {
    reference_normal_ = Eigen::Vector3d::Zero ();
    for (const int v : examples_[0]) {
      Eigen::Vector3d n = seeded_.node_normals[v].cast<double> ();
      if (reference_normal_.dot (n) < 0.0)
        n = -n;
      reference_normal_ += n;
    }
    reference_normal_.normalize ();
    normal_.resize (N_);
    for (int v = 0; v < N_; ++v) {
      normal_[v] = seeded_.node_normals[v].cast<double> ();
      if (!normal_[v].allFinite ())
        normal_[v] = reference_normal_;
      if (normal_[v].dot (reference_normal_) < 0.0)
        normal_[v] = -normal_[v];
    }
  }

  /** The realised edges (the instance's graph edges, its samples and the dense stage's
    * boundary): the outline of the clicked points, their convex hull in the first
    * example's plane in order, where the part's boundary runs; points inside the outline
    * join it by their shortest link. (The dual's own edges between the clicks include
    * an arbitrary diagonal wherever four clicks are co-circular.) */
  void
  buildOutline ()
  {
    const Eigen::Vector3d u = reference_normal_.unitOrthogonal (), v = reference_normal_.cross (u);
    std::vector<Eigen::Vector2d> uv;
    for (int k = 0; k < K_; ++k)
      uv.emplace_back (pos (examples_[0][k]).dot (u), pos (examples_[0][k]).dot (v));
    const std::vector<int> hull = convexHullOrder (uv);
    std::vector<int> uf (K_);
    std::iota (uf.begin (), uf.end (), 0);
    for (std::size_t i = 0; i < hull.size () && hull.size () >= 3; ++i) {
      const int a = hull[i], b = hull[(i + 1) % hull.size ()];
      realised_.emplace_back (std::min (a, b), std::max (a, b));
      uf[root (uf, a)] = root (uf, b);
    }
    std::vector<std::tuple<double, int, int>> pairs;
    for (int k = 0; k < K_; ++k)
      for (int l = k + 1; l < K_; ++l)
        pairs.emplace_back (lengthOf (k, l), k, l);
    std::sort (pairs.begin (), pairs.end ());
    for (const auto& [d, k, l] : pairs)
      if (root (uf, k) != root (uf, l)) {
        realised_.emplace_back (k, l);
        uf[root (uf, k)] = root (uf, l);
      }
    std::sort (realised_.begin (), realised_.end ());
  }

  /** Every pair of clicks constrains a match (a few points fix a shape only together):
    * lengths, the signed angles between pairs at each type, and the breadth-first tree. */
  void
  buildPattern ()
  {
    for (std::size_t e = 0; e < g_.edges.size (); ++e) {
      const int a = g_.edges[e].source, b = g_.edges[e].target;
      dual_edge_.emplace (std::make_pair (std::min (a, b), std::max (a, b)), static_cast<int> (e));
    }
    buildOutline ();
    for (int k = 0; k < K_; ++k)
      for (int l = k + 1; l < K_; ++l)
        pat_.edges.emplace_back (k, l);
    P_ = static_cast<int> (pat_.edges.size ());
    pat_.incident.assign (K_, {});
    for (int p = 0; p < P_; ++p) {
      const auto [k, l] = pat_.edges[p];
      pat_.incident[k].emplace_back (l, p);
      pat_.incident[l].emplace_back (k, p);
      pat_.length.push_back (lengthOf (k, l));
    }
    pat_.angles.assign (static_cast<std::size_t> (K_) * P_ * P_, {0.0, 0.0});
    for (int k = 0; k < K_; ++k)
      for (const auto& [a, p] : pat_.incident[k])
        for (const auto& [b, q] : pat_.incident[k]) {
          if (p >= q)
            continue;
          std::vector<double> theta (E_);
          double sx = 0.0, sy = 0.0;
          for (int e = 0; e < E_; ++e) {
            const Eigen::Vector3d x = pos (examples_[e][k]);
            theta[e] = signedAngle (pos (examples_[e][a]) - x, pos (examples_[e][b]) - x, normal_[examples_[e][k]]);
            sx += std::cos (theta[e]);
            sy += std::sin (theta[e]);
          }
          const double mean = std::atan2 (sy, sx);
          double spread = 0.0;
          for (const double t : theta)
            spread = std::max (spread, std::abs (wrapAngle (t - mean)));
          const double shorter = std::min (lengthOf (k, a), lengthOf (k, b));
          const double positional = shorter > 0.0 ? 2.0 * std::atan (params_.position_tolerance / shorter) : 0.0;
          pat_.angles[angleSlot (k, p, q)] = {
              mean, std::max ({static_cast<double> (params_.max_angle_difference), 2.0 * spread, positional})};
        }
    std::vector<char> seen (K_, 0);
    std::vector<int> queue{0};
    seen[0] = 1;
    for (std::size_t i = 0; i < queue.size (); ++i)
      for (const auto& [l, p] : pat_.incident[queue[i]])
        if (!seen[l]) {
          seen[l] = 1;
          pat_.tree.emplace_back (queue[i], l);
          queue.push_back (l);
        }
    result_.pattern = realised_;
  }

  std::size_t
  angleSlot (int k, int p, int q) const
  {
    return (static_cast<std::size_t> (k) * P_ + std::min (p, q)) * P_ + std::max (p, q);
  }

  /** Which node may stand for which type, the nodes within reach of each node (sorted by
    * distance), the clicked nodes. With pooled types a feature point may stand for any
    * clicked type it does not fit itself: the clicks of one example often share their
    * local shape (a window's four corners are mirror images, and the descriptor is
    * mirror-invariant), so the pattern's geometry decides. */
  void
  buildNeighbourhoods ()
  {
    fits_.assign (N_, std::vector<char> (K_, 0));
    for (int v = 0; v < N_; ++v)
      for (const int k : seeded_.node_types[v])
        if (k >= 0 && k < K_) {
          if (params_.pool_types)
            std::fill (fits_[v].begin (), fits_[v].end (), 1);
          else
            fits_[v][k] = 1;
        }
    max_log_ratio_ = std::log (static_cast<double> (params_.max_length_ratio));
    double reach = 0.0;
    for (const double l : pat_.length)
      reach = std::max (reach, l * params_.max_length_ratio);
    near_.assign (N_, {});
    near_d2_.assign (N_, {});
    pcl::PointCloud<pcl::PointXYZ>::Ptr nodes (new pcl::PointCloud<pcl::PointXYZ>);
    for (int v = 0; v < N_; ++v)
      nodes->push_back (
          pcl::PointXYZ (g_.nodes[v].position.x (), g_.nodes[v].position.y (), g_.nodes[v].position.z ()));
    pcl_subsym::KdTree<pcl::PointXYZ> tree;
    tree.setInputCloud (nodes);
    pcl::Indices nn;
    std::vector<float> d2;
    for (int v = 0; v < N_; ++v) {
      // Sorted by distance (radiusSearch sorts), so a pattern edge scans only its reach.
      tree.radiusSearch ((*nodes)[v], static_cast<float> (reach), nn, d2);
      near_[v].assign (nn.begin (), nn.end ());
      near_d2_[v].assign (d2.begin (), d2.end ());
    }
    in_example_.assign (N_, 0);
    for (const auto& ex : examples_)
      for (const int v : ex)
        in_example_[v] = 1;
    for (const auto& [a, b] : pat_.tree) {
      const double r = params_.max_length_ratio * lengthOf (a, b);
      tree_reach2_.push_back (static_cast<float> (r * r));
    }
    min_mapped_ = std::max (3, K_ - static_cast<int> (std::floor (params_.max_missing_fraction * K_ + 1e-9)));
  }

  /** The deviation of an angle at a node from the pattern's, infinite beyond its
    * tolerance. */
  double
  angleAt (int k, int at_node, int p, int q, const Eigen::Vector3d& to_p, const Eigen::Vector3d& to_q) const
  {
    const auto& [mean, tol] = pat_.angles[angleSlot (k, p, q)];
    const Eigen::Vector3d x = pos (at_node);
    const double theta = signedAngle ((p < q ? to_p : to_q) - x, (p < q ? to_q : to_p) - x, normal_[at_node]);
    const double d = std::abs (wrapAngle (theta - mean));
    return d <= tol ? d : std::numeric_limits<double>::infinity ();
  }

  /** Deviation of putting type b at node y given the placed types (infinite: rejected):
    * the lengths to the placed neighbours, the angles at b between its placed pattern
    * edges, and at each placed neighbour c between the new edge and c's others. */
  double
  placeCost (const std::vector<int>& map, int b, int y) const
  {
    double dev = 0.0;
    const Eigen::Vector3d py = pos (y);
    for (const auto& [c, p] : pat_.incident[b]) {
      if (map[c] < 0)
        continue;
      const double l = (pos (map[c]) - py).norm ();
      const double r = std::abs (std::log (std::max (l, 1e-300) / pat_.length[p]));
      if (!(r <= max_log_ratio_))
        return std::numeric_limits<double>::infinity ();
      dev += r;
    }
    for (const auto& [c, p] : pat_.incident[b]) {
      if (map[c] < 0)
        continue;
      for (const auto& [c2, q] : pat_.incident[b])
        if (q > p && map[c2] >= 0 && std::isfinite (dev))
          dev += angleAt (b, y, p, q, pos (map[c]), pos (map[c2]));
      for (const auto& [c3, q] : pat_.incident[c])
        if (q != p && c3 != b && map[c3] >= 0 && std::isfinite (dev))
          dev += angleAt (c, map[c], p, q, py, pos (map[c3]));
      if (!std::isfinite (dev))
        return dev;
    }
    return dev;
  }

  /** Rigid fit rotation angle of a tuple onto the first example (tie-break). */
  double
  rotationAngle (const std::vector<int>& nodes) const
  {
    std::vector<int> ks;
    for (int k = 0; k < K_; ++k)
      if (nodes[k] >= 0)
        ks.push_back (k);
    Eigen::Matrix3Xd a (3, ks.size ()), b (3, ks.size ());
    for (std::size_t j = 0; j < ks.size (); ++j) {
      a.col (j) = pos (examples_[0][ks[j]]);
      b.col (j) = pos (nodes[ks[j]]);
    }
    const Eigen::Matrix4d t = Eigen::umeyama (a, b, false);
    const Eigen::AngleAxisd aa (Eigen::Matrix3d (t.topLeftCorner<3, 3> ()));
    return std::abs (aa.angle ());
  }

  /** Greedy completion of a tuple along the tree from tree edge `from` on. */
  void
  complete (Tuple& t, std::size_t from) const
  {
    for (std::size_t i = from; i < pat_.tree.size (); ++i) {
      const auto [a, b] = pat_.tree[i];
      if (t.nodes[a] < 0)
        continue;
      int best = -1;
      double best_dev = std::numeric_limits<double>::infinity ();
      const auto& around = near_[t.nodes[a]];
      const auto& around_d2 = near_d2_[t.nodes[a]];
      for (std::size_t j = 0; j < around.size () && around_d2[j] <= tree_reach2_[i]; ++j) {
        const int y = around[j];
        if (!fits_[y][b] || in_example_[y] || std::find (t.nodes.begin (), t.nodes.end (), y) != t.nodes.end ())
          continue;
        const double dev = placeCost (t.nodes, b, y);
        if (dev < best_dev) {
          best_dev = dev;
          best = y;
        }
      }
      if (best >= 0) {
        t.nodes[b] = best;
        t.deviation += best_dev;
        ++t.mapped;
      }
    }
  }

  /** The best few matches of one anchor (by completeness and cost, distinct point sets). */
  std::vector<Tuple>
  growFrom (int x0) const
  {
    std::vector<Tuple> best;
    const int b0 = pat_.tree.front ().second;
    // The first edge's candidates, nearest to the pattern's length first; only the few
    // best are grown (each growth scans the anchor's neighbourhood again).
    std::vector<std::pair<double, int>> first;
    for (std::size_t j = 0; j < near_[x0].size () && near_d2_[x0][j] <= tree_reach2_.front (); ++j) {
      const int y = near_[x0][j];
      if (y == x0 || !fits_[y][b0] || in_example_[y])
        continue;
      std::vector<int> probe (K_, -1);
      probe[0] = x0;
      const double dev = placeCost (probe, b0, y);
      if (std::isfinite (dev))
        first.emplace_back (dev, y);
    }
    std::sort (first.begin (), first.end ());
    if (static_cast<int> (first.size ()) > params_.first_edge_candidates)
      first.resize (params_.first_edge_candidates);
    for (const auto& [dev, y] : first) {
      Tuple t;
      t.nodes.assign (K_, -1);
      t.nodes[0] = x0;
      t.nodes[b0] = y;
      t.mapped = 2;
      t.deviation = dev;
      complete (t, 1);
      if (t.mapped < min_mapped_)
        continue;
      t.rotation = rotationAngle (t.nodes);
      t.cost = t.deviation / std::max (1, t.mapped - 1) + params_.rotation_preference * t.rotation / M_PI;
      std::vector<int> key = t.nodes;
      std::sort (key.begin (), key.end ());
      bool duplicate = false;
      for (const auto& b : best) {
        std::vector<int> other = b.nodes;
        std::sort (other.begin (), other.end ());
        duplicate = duplicate || other == key;
      }
      if (duplicate)
        continue;
      best.push_back (std::move (t));
      std::stable_sort (best.begin (), best.end (), [] (const Tuple& a, const Tuple& b) {
        return a.mapped != b.mapped ? a.mapped > b.mapped : a.cost < b.cost;
      });
      if (static_cast<int> (best.size ()) > params_.matches_per_anchor)
        best.pop_back ();
    }
    return best;
  }

  /** Matches from every anchor (a node fitting the first type), one per point set (a
    * part is found from each of its corners, turned: the cheapest, whose cost includes
    * the turn). */
  std::vector<Tuple>
  growMatches ()
  {
    std::vector<int> anchors;
    for (int v = 0; v < N_; ++v)
      if (fits_[v][0] && !in_example_[v])
        anchors.push_back (v);
    result_.anchors = static_cast<int> (anchors.size ());
    std::vector<std::vector<Tuple>> per_anchor (anchors.size ());
#pragma omp parallel for schedule(dynamic, 16)
    for (std::ptrdiff_t ai = 0; ai < static_cast<std::ptrdiff_t> (anchors.size ()); ++ai)
      per_anchor[ai] = growFrom (anchors[ai]);
    std::vector<Tuple> found;
    std::map<std::vector<int>, std::size_t> of_set;
    for (auto& list : per_anchor)
      for (auto& t : list) {
        std::vector<int> key = t.nodes;
        std::sort (key.begin (), key.end ());
        const auto it = of_set.find (key);
        if (it == of_set.end ()) {
          of_set.emplace (std::move (key), found.size ());
          found.push_back (std::move (t));
        }
        else if (t.cost < found[it->second].cost)
          found[it->second] = std::move (t);
      }
    result_.matches_found = static_cast<int> (found.size ());
    return found;
  }

  std::vector<Eigen::Vector3d>
  cornersOf (const std::vector<int>& nodes) const
  {
    std::vector<Eigen::Vector3d> corners (K_, Eigen::Vector3d::Constant (std::numeric_limits<double>::quiet_NaN ()));
    for (int k = 0; k < K_; ++k)
      if (nodes[k] >= 0)
        corners[k] = pos (nodes[k]);
    return corners;
  }

  /** The region image of corners by type (the frame's axis from the first tree edge, or
    * the first two placed corners). */
  bool
  describe (const std::vector<Eigen::Vector3d>& by_type, double unit, const pcl::PointCloud<pcl::PointNormal>& cloud,
            const pcl::search::Search<pcl::PointNormal>& tree, Eigen::VectorXd& image) const
  {
    std::vector<Eigen::Vector3d> corners;
    for (const auto& x : by_type)
      if (x.allFinite ())
        corners.push_back (x);
    int a = pat_.tree.front ().first, b = pat_.tree.front ().second;
    if (!by_type[a].allFinite () || !by_type[b].allFinite ()) {
      a = b = -1;
      for (int k = 0; k < K_; ++k) {
        if (!by_type[k].allFinite ())
          continue;
        if (a < 0)
          a = k;
        else if (b < 0)
          b = k;
      }
    }
    if (a < 0 || b < 0)
      return false;
    return detail::regionImage (corners, by_type[a], by_type[b], reference_normal_, unit, cloud, tree, image);
  }

  /** Keep the matches whose region image correlates well enough with the examples'. */
  void
  verifyRegions (std::vector<Tuple>& found)
  {
    const auto cloud = builder_.getWorkingCloud ();
    if (!cloud || cloud->empty ())
      return;
    double unit = std::numeric_limits<double>::infinity ();
    for (const double l : pat_.length)
      unit = std::min (unit, l);
    const auto search = builder_.getWorkingSearch ();
    if (!search)
      return;
    const pcl::search::Search<pcl::PointNormal>& tree = *search;
    std::vector<Eigen::VectorXd> described;
    for (const auto& ex : examples_) {
      Eigen::VectorXd image;
      if (describe (cornersOf (ex), unit, *cloud, tree, image))
        described.push_back (image);
    }
    if (described.size () < 2)
      return;
    Eigen::VectorXd mean = Eigen::VectorXd::Zero (described.front ().size ());
    for (const auto& r : described)
      mean += r / static_cast<double> (described.size ());
    // The examples' own agreement: each against the mean of the others.
    double mutual = 1.0;
    for (std::size_t e = 0; e < described.size (); ++e) {
      Eigen::VectorXd others = Eigen::VectorXd::Zero (mean.size ());
      for (std::size_t f = 0; f < described.size (); ++f)
        if (f != e)
          others += described[f] / static_cast<double> (described.size () - 1);
      mutual = std::min (mutual, detail::imageCorrelation (described[e], others));
    }
    result_.example_correlation = mutual;
    auto correlation = [&] (const std::vector<Eigen::Vector3d>& corners) {
      Eigen::VectorXd image;
      return describe (corners, unit, *cloud, tree, image) ? detail::imageCorrelation (image, mean) : -1.0;
    };
    std::vector<double> ncc (found.size (), -1.0);
#pragma omp parallel for schedule(dynamic, 8)
    for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t> (found.size ()); ++i) {
      Tuple& t = found[i];
      t.corners = cornersOf (t.nodes);
      ncc[i] = correlation (t.corners);
      if (params_.refine_regions && ncc[i] >= 0.5 * params_.min_region_correlation * mutual)
        ncc[i] = detail::refineCorners (t.corners, reference_normal_, correlation, ncc[i]);
    }
    // The threshold: at least min_region_correlation × the examples' agreement (never
    // below the floor: examples that disagree vouch for nothing), and at least Otsu's
    // split of the matches' correlations (most matches are chance placements on the
    // host surface; the parts stand out as a second mode).
    double threshold = std::max (params_.min_region_correlation * mutual, params_.min_region_correlation_floor);
    if (params_.adaptive_threshold)
      threshold = std::max (threshold, detail::otsuThreshold (ncc));
    result_.region_threshold = threshold;
    std::vector<Tuple> kept;
    for (std::size_t i = 0; i < found.size (); ++i) {
      if (!(ncc[i] >= threshold)) {
        ++result_.regions_rejected;
        continue;
      }
      found[i].region = 1.0 - ncc[i];
      kept.push_back (std::move (found[i]));
    }
    found.swap (kept);
  }

  /** The outline of a match (refined corners where there are, else its nodes). */
  Outline
  outlineOf (const std::vector<int>& nodes, const std::vector<Eigen::Vector3d>& corners) const
  {
    std::vector<Eigen::Vector3d> pts;
    for (int k = 0; k < K_; ++k) {
      const bool refined_k = corners.size () == static_cast<std::size_t> (K_) && corners[k].allFinite ();
      if (refined_k || nodes[k] >= 0)
        pts.push_back (refined_k ? corners[k] : pos (nodes[k]));
    }
    return Outline (pts);
  }

  /** Corner k of every instance but the reference moved to where the reference's
    * neighbourhood of corner k fits the surface: a rigid point-to-plane ICP (with a
    * small point-to-point term, so that a hole's border, which point-to-plane lets slide,
    * still holds) of the working points within R of the reference's corner, started
    * from the instance's rotation (its corners' rigid fit onto the reference's) at its
    * corner. A feature point only lies within the suppression radius of the corner it
    * stands for, and the dense stages inherit that offset as their boundary
    * constraints; the neighbourhood's geometry (a reveal's walls, a hole's border) pins
    * the corner to a fraction of a spacing. A corner is moved only when the fit lowers
    * the patch's residual and stays within R. */
  void
  registerCorners (const std::vector<std::vector<int>>& chosen, std::vector<std::vector<Eigen::Vector3d>>& refined)
  {
    const auto cloud = builder_.getWorkingCloud ();
    if (!cloud || cloud->size () < 10 || !(params_.register_corners || params_.register_parts))
      return;
    const double radius = builder_.getTangentLength ();
    if (!(radius > 0.0))
      return;
    // Points per corner patch and per part: the kd-tree queries of 30 ICP iterations on
    // every instance are this stage's cost (a 12-unknown affine fit wants far fewer).
    constexpr std::size_t kMaxPatch = 200, kMaxPart = 600;
    constexpr int kIterations = 30;
    // The builder's kd-tree over the working points (built once, when it subsampled them).
    const auto search = builder_.getWorkingSearch ();
    if (!search)
      return;
    const pcl::search::Search<pcl::PointNormal>& tree = *search;
    const std::vector<Eigen::Vector3d> ref = cornersOf (chosen[0]);
    // The reference's patches, relative to their corners.
    std::vector<std::vector<Eigen::Vector3d>> patch (K_);
    for (int k = 0; k < K_; ++k) {
      if (!ref[k].allFinite ())
        continue;
      pcl::PointNormal q;
      q.getVector3fMap () = ref[k].cast<float> ();
      pcl::Indices idx;
      std::vector<float> d2;
      tree.radiusSearch (q, radius, idx, d2);
      // At most kMaxPatch points, evenly strided: a rigid fit needs far fewer.
      const std::size_t stride = std::max<std::size_t> (1, (idx.size () + kMaxPatch - 1) / kMaxPatch);
      for (std::size_t j = 0; j < idx.size (); j += stride)
        patch[k].push_back ((*cloud)[idx[j]].getVector3fMap ().cast<double> () - ref[k]);
    }
    const double reach2 = 0.25 * radius * radius; // correspondences within R/2
    constexpr double point_weight = 0.3;
    // Residual of a patch placed by (R, x): RMS over its points with a correspondence,
    // and the count of those.
    // A corner patch placed by (R, x); linearised in a small rotation w about the corner
    // and a shift t: y' = y + w × (R p) + t.
    auto residual = [&] (const std::vector<Eigen::Vector3d>& P, const Eigen::Matrix3d& R, const Eigen::Vector3d& x,
                         Eigen::Matrix<double, 6, 6>* A, Eigen::Matrix<double, 6, 1>* b) {
      auto move = [&R, &x] (const Eigen::Vector3d& p, Eigen::Vector3d& y, Eigen::Matrix<double, 3, 6>& J) {
        const Eigen::Vector3d rp = R * p;
        y = rp + x;
        J.leftCols<3> () = -skew (rp);
        J.rightCols<3> () = Eigen::Matrix3d::Identity ();
      };
      return closestPointObjective<6> (P, move, *cloud, tree, reach2, point_weight, A, b);
    };
    // The reference's part: its working points within the corners' reach (plus half of
    // R) of their centroid.
    Eigen::Vector3d centre = Eigen::Vector3d::Zero ();
    int placed_refs = 0;
    for (int k = 0; k < K_; ++k)
      if (ref[k].allFinite ()) {
        centre += ref[k];
        ++placed_refs;
      }
    std::vector<Eigen::Vector3d> part;
    if (placed_refs > 0) {
      centre /= placed_refs;
      double reach = 0.0;
      for (int k = 0; k < K_; ++k)
        if (ref[k].allFinite ())
          reach = std::max (reach, (ref[k] - centre).norm ());
      pcl::PointNormal q;
      q.getVector3fMap () = centre.cast<float> ();
      pcl::Indices idx;
      std::vector<float> d2;
      tree.radiusSearch (q, reach + 0.5 * radius, idx, d2);
      const std::size_t stride = std::max<std::size_t> (1, (idx.size () + kMaxPart - 1) / kMaxPart);
      for (std::size_t j = 0; j < idx.size (); j += stride)
        part.push_back ((*cloud)[idx[j]].getVector3fMap ().cast<double> ());
    }
    // Affine point-to-plane ICP of the part (same objective as the corners', linear in
    // the 12 unknowns; a weak pull towards the start keeps stretches along a flat wall
    // in check). Kept when the residual falls and the map stretches within the
    // matching's length ratio.
    auto registerPart = [&] (Eigen::Matrix3d& A, Eigen::Vector3d& b) {
      const double r2 = [&] {
        double m = 0.0;
        for (const auto& p : part)
          m += (p - centre).squaredNorm () / static_cast<double> (part.size ());
        return m;
      }();
      // The part placed by y = M (p - centre) + t: linear in the 12 unknowns (M's rows, t).
      auto evaluate = [&] (const Eigen::Matrix3d& M, const Eigen::Vector3d& t, Eigen::Matrix<double, 12, 12>* H,
                           Eigen::Matrix<double, 12, 1>* g) {
        auto move = [&] (const Eigen::Vector3d& p0, Eigen::Vector3d& y, Eigen::Matrix<double, 3, 12>& J) {
          const Eigen::Vector3d p = p0 - centre;
          y = M * p + t;
          J.setZero ();
          for (int r = 0; r < 3; ++r) {
            J.block<1, 3> (r, 3 * r) = p.transpose ();
            J (r, 9 + r) = 1.0;
          }
        };
        return closestPointObjective<12> (part, move, *cloud, tree, reach2, point_weight, H, g);
      };
      // In centred coordinates: y = M (p - centre) + t, t = A centre + b.
      Eigen::Matrix3d M = A;
      Eigen::Vector3d t = A * centre + b;
      const Eigen::Matrix3d M0 = M;
      const auto start = evaluate (M, t, nullptr, nullptr);
      for (int it = 0; it < kIterations; ++it) {
        Eigen::Matrix<double, 12, 12> H = Eigen::Matrix<double, 12, 12>::Zero ();
        Eigen::Matrix<double, 12, 1> g = Eigen::Matrix<double, 12, 1>::Zero ();
        const auto now = evaluate (M, t, &H, &g);
        if (now.second < 20)
          return false;
        const double lambda = 0.01 * static_cast<double> (now.second) * r2;
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c) {
            H (3 * r + c, 3 * r + c) += lambda;
            g (3 * r + c) -= lambda * (M (r, c) - M0 (r, c));
          }
        const Eigen::Matrix<double, 12, 1> x = H.ldlt ().solve (g);
        if (!x.allFinite ())
          return false;
        Eigen::Matrix3d dM;
        for (int r = 0; r < 3; ++r)
          dM.row (r) = x.segment<3> (3 * r).transpose ();
        const double change = dM.norm () * std::sqrt (r2) + x.tail<3> ().norm ();
        M += dM;
        t += x.tail<3> ();
        if (change < 1e-3 * radius)
          break;
      }
      const auto end = evaluate (M, t, nullptr, nullptr);
      const Eigen::Vector3d sv = Eigen::JacobiSVD<Eigen::Matrix3d> (M).singularValues ();
      const double ratio = std::max<double> (params_.max_length_ratio, 1.0);
      if (!(end.first <= start.first) || end.second < part.size () / 2 || !(sv (2) >= sv (0) / ratio) ||
          !(sv (0) <= ratio) || !(sv (2) >= 1.0 / ratio) || M.determinant () <= 0.0)
        return false;
      A = M;
      b = t - M * centre;
      return true;
    };
    maps_.assign (chosen.size (), {Eigen::Matrix3d::Constant (std::numeric_limits<double>::quiet_NaN ()),
                                   Eigen::Vector3d::Zero ()});
    int corners_registered = 0, parts_registered = 0;
    // Instances are independent (each writes its own refined[i] and maps_[i]).
#pragma omp parallel for schedule(dynamic, 1) reduction(+ : corners_registered, parts_registered)
    for (std::ptrdiff_t ii = 1; ii < static_cast<std::ptrdiff_t> (chosen.size ()); ++ii) {
      const std::size_t i = static_cast<std::size_t> (ii);
      std::vector<Eigen::Vector3d> cur =
          refined[i].size () == static_cast<std::size_t> (K_) ? refined[i] : cornersOf (chosen[i]);
      for (int k = 0; k < K_; ++k)
        if (!cur[k].allFinite () && chosen[i][k] >= 0)
          cur[k] = pos (chosen[i][k]);
      // The instance's rotation: its corners' rigid fit onto the reference's.
      std::vector<int> both;
      for (int k = 0; k < K_; ++k)
        if (cur[k].allFinite () && ref[k].allFinite ())
          both.push_back (k);
      if (both.size () < 3)
        continue;
      Eigen::Matrix3Xd a (3, both.size ()), c (3, both.size ());
      for (std::size_t j = 0; j < both.size (); ++j) {
        a.col (j) = ref[both[j]];
        c.col (j) = cur[both[j]];
      }
      const Eigen::Matrix3d R0 = Eigen::umeyama (a, c, false).topLeftCorner<3, 3> ();
      std::vector<Eigen::Vector3d> out (K_, Eigen::Vector3d::Constant (std::numeric_limits<double>::quiet_NaN ()));
      bool moved = false;
      for (const int k : both) {
        if (patch[k].size () < 10 || !params_.register_corners)
          continue;
        Eigen::Matrix3d R = R0;
        Eigen::Vector3d x = cur[k];
        const auto start = residual (patch[k], R, x, nullptr, nullptr);
        for (int it = 0; it < kIterations; ++it) {
          Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero ();
          Eigen::Matrix<double, 6, 1> b = Eigen::Matrix<double, 6, 1>::Zero ();
          if (residual (patch[k], R, x, &A, &b).second < 10)
            break;
          const Eigen::Matrix<double, 6, 1> step = A.ldlt ().solve (b);
          if (!step.allFinite ())
            break;
          const Eigen::Vector3d w = step.head<3> ();
          const double angle = w.norm ();
          if (angle > 0.0)
            R = Eigen::AngleAxisd (angle, w / angle).toRotationMatrix () * R;
          x += step.tail<3> ();
          if (step.tail<3> ().norm () < 1e-3 * radius && angle < 1e-4)
            break;
        }
        const auto end = residual (patch[k], R, x, nullptr, nullptr);
        if (end.second >= patch[k].size () / 2 && end.first <= start.first && (x - cur[k]).norm () <= radius) {
          out[k] = x;
          moved = true;
        }
        else
          out[k] = cur[k];
      }
      if (moved) {
        for (int k = 0; k < K_; ++k)
          if (!out[k].allFinite ())
            out[k] = cur[k];
        refined[i] = std::move (out);
        ++corners_registered;
      }
      // Then the whole part at once, started from its corners' map: the corners'
      // patches only see a corner each, the part's walls and borders pin them together.
      Eigen::Matrix3d A;
      Eigen::Vector3d b;
      if (params_.register_parts && part.size () >= 20 &&
          cornerMap (ref, moved ? refined[i] : cur, A, b) && registerPart (A, b)) {
        maps_[i] = {A, b};
        std::vector<Eigen::Vector3d> placed (K_, Eigen::Vector3d::Constant (std::numeric_limits<double>::quiet_NaN ()));
        for (int k = 0; k < K_; ++k)
          if (ref[k].allFinite () && chosen[i][k] >= 0)
            placed[k] = A * ref[k] + b;
        refined[i] = std::move (placed);
        ++parts_registered;
      }
    }
    result_.corners_registered = corners_registered;
    result_.parts_registered = parts_registered;
  }

  static Eigen::Matrix3d
  skew (const Eigen::Vector3d& v)
  {
    Eigen::Matrix3d m;
    m << 0, -v.z (), v.y (), v.z (), 0, -v.x (), -v.y (), v.x (), 0;
    return m;
  }

  /** The examples, then the sorted matches that overlap none taken before: sharing a
    * feature point, or the centroid of either's corners inside the other's polygon, or
    * the centroids closer than the shortest pattern edge (such matches share a good part
    * of their area: neighbouring feature points converge on one part, and on a regular
    * arrangement a match half a part off still correlates somewhat). Refined corners
    * become nodes of their own (at the nearest working points). */
  std::vector<std::vector<int>>
  select (const std::vector<Tuple>& found)
  {
    double shortest = std::numeric_limits<double>::infinity ();
    for (const double l : pat_.length)
      shortest = std::min (shortest, l);
    std::vector<char> used (N_, 0);
    std::vector<std::vector<int>> chosen;
    std::vector<std::vector<Eigen::Vector3d>> refined;
    std::vector<Outline> taken;
    for (const auto& ex : examples_) {
      chosen.push_back (ex);
      refined.emplace_back ();
      taken.push_back (outlineOf (ex, {}));
      for (const int v : ex)
        used[v] = 1;
    }
    for (const auto& t : found) {
      bool free = true;
      for (const int v : t.nodes)
        free = free && (v < 0 || !used[v]);
      if (!free)
        continue;
      const Outline o = outlineOf (t.nodes, t.corners);
      for (const auto& other : taken)
        free = free && (o.centroid - other.centroid).norm () >= shortest && !other.contains (o.centroid) &&
               !o.contains (other.centroid);
      if (!free)
        continue;
      taken.push_back (o);
      for (const int v : t.nodes)
        if (v >= 0)
          used[v] = 1;
      chosen.push_back (t.nodes);
      refined.push_back (t.corners);
    }
    registerCorners (chosen, refined);
    for (std::size_t i = 1; i < chosen.size (); ++i)
      for (int k = 0; k < K_; ++k)
        if (chosen[i][k] >= 0 && refined[i].size () == static_cast<std::size_t> (K_) && refined[i][k].allFinite () &&
            (refined[i][k] - pos (chosen[i][k])).norm () > 0.0) {
          const int v = builder_.addNode (g_, refined[i][k].cast<float> ());
          if (v >= 0)
            chosen[i][k] = v;
        }
    return chosen;
  }

  /** One instance of the group: its realised edges mapped from the reference's. */
  GraphInstance
  makeInstance (const std::vector<std::vector<int>>& chosen, const std::vector<std::vector<int>>& edge_of,
                std::size_t i) const
  {
    const int PR = static_cast<int> (realised_.size ());
    GraphInstance inst;
    for (int p = 0; p < PR; ++p) {
      const int se = edge_of[0][p], te = edge_of[i][p];
      if (te < 0)
        continue;
      // The source edge walked forwards: from its source node, of type ks.
      const int ks = g_.edges[se].source == chosen[0][realised_[p].first] ? realised_[p].first : realised_[p].second;
      GraphEdgeCorrespondence c;
      c.source.push_back (OrientedEdge{se, false});
      c.target.push_back (OrientedEdge{te, g_.edges[te].source != chosen[i][ks]});
      inst.elements.push_back (c);
      inst.edges.push_back (te);
      ++inst.covered_edges;
    }
    std::sort (inst.elements.begin (), inst.elements.end (),
               [] (const GraphEdgeCorrespondence& a, const GraphEdgeCorrespondence& b) {
                 return a.source.front ().edge < b.source.front ().edge;
               });
    for (int k = 0; k < K_; ++k)
      if (chosen[i][k] >= 0)
        inst.nodes.emplace_back (chosen[0][k], chosen[i][k]);
    std::sort (inst.nodes.begin (), inst.nodes.end ());
    std::sort (inst.edges.begin (), inst.edges.end ());
    inst.coverage = static_cast<double> (inst.covered_edges) / PR;
    inst.complete = inst.covered_edges == PR && std::count (chosen[i].begin (), chosen[i].end (), -1) == 0;
    return inst;
  }

  /** The map of the reference's corners onto instance i's: their rigid fit, then an
    * affine stretch in the plane of the reference's corners (a part varies in width and
    * height; along the normal only the mean offset). False with fewer than 3 corners in
    * common or corners on a line. */
  static bool
  cornerMap (const std::vector<Eigen::Vector3d>& from, const std::vector<Eigen::Vector3d>& to, Eigen::Matrix3d& A,
             Eigen::Vector3d& b)
  {
    std::vector<int> both;
    for (std::size_t k = 0; k < from.size () && k < to.size (); ++k)
      if (from[k].allFinite () && to[k].allFinite ())
        both.push_back (static_cast<int> (k));
    if (both.size () < 3)
      return false;
    std::vector<Eigen::Vector3d> ref;
    Eigen::Matrix3Xd a (3, both.size ()), c (3, both.size ());
    for (std::size_t j = 0; j < both.size (); ++j) {
      a.col (j) = from[both[j]];
      c.col (j) = to[both[j]];
      ref.push_back (a.col (j));
    }
    const Eigen::Matrix4d T = Eigen::umeyama (a, c, false);
    const Eigen::Matrix3d R = T.topLeftCorner<3, 3> ();
    const Eigen::Vector3d t = T.topRightCorner<3, 1> ();
    const detail::PointsPlane plane = detail::fitPlane (ref);
    Eigen::Matrix<double, 3, 2> U;
    U.col (0) = plane.major;
    U.col (1) = plane.normal.cross (plane.major);
    // 2D affine fit beta = M alpha + d over the common corners, in the reference's frame.
    Eigen::MatrixXd X (both.size (), 3), Y (both.size (), 2);
    double h = 0.0;
    for (std::size_t j = 0; j < both.size (); ++j) {
      const Eigen::Vector3d da = a.col (j) - plane.centroid;
      const Eigen::Vector3d db = R.transpose () * (c.col (j) - t) - plane.centroid;
      X.row (j) << (U.transpose () * da).transpose (), 1.0;
      Y.row (j) = (U.transpose () * db).transpose ();
      h += plane.normal.dot (db - da) / static_cast<double> (both.size ());
    }
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd (X, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Eigen::VectorXd sv = svd.singularValues ();
    if (!(sv (sv.size () - 1) > 1e-6 * sv (0)))
      return false;
    const Eigen::MatrixXd Md = svd.solve (Y); // 3 x 2: rows alpha_u, alpha_v, 1
    const Eigen::Matrix2d M = Md.topRows<2> ().transpose ();
    const Eigen::Vector2d d = Md.row (2).transpose ();
    // p -> R (centroid + U (M U^T (p - centroid) + d) + n (n^T (p - centroid) + h)) + t
    const Eigen::Vector3d n = plane.normal;
    const Eigen::Matrix3d L = U * M * U.transpose () + n * n.transpose ();
    A = R * L;
    b = R * (plane.centroid - L * plane.centroid + U * d + n * h) + t;
    return A.allFinite () && b.allFinite ();
  }

  /** Realise the chosen instances' outline edges as graph edges (the dual's where it has
    * one, else a geodesic path) and emit the group. */
  void
  emitGroup (const std::vector<std::vector<int>>& chosen)
  {
    const int PR = static_cast<int> (realised_.size ());
    std::vector<std::vector<int>> edge_of (chosen.size (), std::vector<int> (PR, -1));
    const double max_offset = 0.25 * builder_.getTangentLength ();
    for (std::size_t i = 0; i < chosen.size (); ++i) {
      // An instance's outline edges are the reference's mapped onto it by its corners
      // (params_.map_outlines): a geodesic path of its own runs through the working
      // points its own way (over the wall or down a reveal), and the dense stages take
      // the arc-length samples along the edges as corresponding.
      Eigen::Matrix3d A;
      Eigen::Vector3d t;
      bool mapped = false;
      if (i > 0 && params_.map_outlines) {
        if (i < maps_.size () && maps_[i].first.allFinite ()) {
          A = maps_[i].first;
          t = maps_[i].second;
          mapped = true;
        }
        else
          mapped = cornerMap (cornersOf (chosen[0]), cornersOf (chosen[i]), A, t);
      }
      for (int p = 0; p < PR; ++p) {
        const int a = chosen[i][realised_[p].first], b = chosen[i][realised_[p].second];
        if (a < 0 || b < 0)
          continue;
        if (mapped && edge_of[0][p] >= 0) {
          const auto& e0 = g_.edges[edge_of[0][p]];
          const bool forward = e0.source == chosen[0][realised_[p].first];
          std::vector<Eigen::Vector3f> line;
          for (const auto& x : e0.polyline)
            line.push_back ((A * x.cast<double> () + t).cast<float> ());
          const int e = builder_.addPolylineEdge (g_, forward ? a : b, forward ? b : a, line, max_offset);
          if (e >= 0) {
            edge_of[i][p] = e;
            ++result_.outlines_mapped;
            continue;
          }
        }
        const auto it = dual_edge_.find ({std::min (a, b), std::max (a, b)});
        if (it != dual_edge_.end ()) {
          edge_of[i][p] = it->second;
          continue;
        }
        // A geodesic between two corners of one part is at most about twice their chord.
        const double reach =
            2.0 * (pos (a) - pos (b)).norm () + 0.5 * lengthOf (realised_[p].first, realised_[p].second);
        const int e = builder_.addGeodesicEdge (g_, a, b, reach, false);
        if (e >= 0) {
          edge_of[i][p] = e;
          dual_edge_.emplace (std::make_pair (std::min (a, b), std::max (a, b)), e);
        }
      }
    }
    g_.updateAttributes (builder_.getTangentLength ());
    for (int p = 0; p < PR; ++p)
      if (edge_of[0][p] < 0) {
        PCL_WARN ("[pcl_subsym::%s::compute] the first example's clicks %d and %d are not connected on the surface\n",
                  name_.c_str (), realised_[p].first, realised_[p].second);
        return;
      }
    GraphMatchGroup group;
    for (int p = 0; p < PR; ++p)
      group.source_edges.push_back (edge_of[0][p]);
    group.source_nodes = chosen[0];
    std::sort (group.source_edges.begin (), group.source_edges.end ());
    std::sort (group.source_nodes.begin (), group.source_nodes.end ());
    group.reference = makeInstance (chosen, edge_of, 0);
    std::vector<std::pair<GraphInstance, std::size_t>> others;
    for (std::size_t i = 1; i < chosen.size (); ++i) {
      GraphInstance inst = makeInstance (chosen, edge_of, i);
      if (inst.covered_edges == 0)
        continue;
      if (i < static_cast<std::size_t> (E_))
        inst.complete = inst.covered_edges == PR; // a clicked example is whole by definition
      others.emplace_back (std::move (inst), i);
    }
    std::stable_sort (others.begin (), others.end (), [] (const auto& a, const auto& b) {
      return a.first.complete != b.first.complete ? a.first.complete : a.first.coverage > b.first.coverage;
    });
    result_.instance_nodes.push_back (chosen[0]);
    for (auto& o : others) {
      group.instances.push_back (std::move (o.first));
      result_.instance_nodes.push_back (chosen[o.second]);
    }
    group.num_complete = 1;
    for (const auto& inst : group.instances)
      group.num_complete += inst.complete;
    group.score = static_cast<double> (group.num_complete) * PR;
    result_.matches.groups.push_back (std::move (group));
  }

  FeatureGraph& g_;
  const SeededGraphResult& seeded_;
  const SeededFeatureGraph& builder_;
  const SeededMatchingParameters& params_;
  const std::string& name_;
  SeededMatchingResult& result_;
  const std::vector<std::vector<int>>& examples_;
  const int E_, K_, N_;
  int P_ = 0;
  Eigen::Vector3d reference_normal_;
  std::vector<Eigen::Vector3d> normal_;
  Pattern pat_;
  std::vector<std::pair<int, int>> realised_;
  std::map<std::pair<int, int>, int> dual_edge_;
  std::vector<std::vector<char>> fits_;
  std::vector<std::vector<int>> near_;
  std::vector<std::vector<float>> near_d2_;
  std::vector<char> in_example_;
  /** Per chosen instance, the affine map of the reference onto it that registerCorners
    * found (NaN where none). */
  std::vector<std::pair<Eigen::Matrix3d, Eigen::Vector3d>> maps_;
  std::vector<float> tree_reach2_;
  double max_log_ratio_ = 0.0;
  int min_mapped_ = 3;
};

} // namespace

bool
SeededMatching::compute (SeededMatchingResult& result)
{
  result = SeededMatchingResult ();
  if (!graph_ || !builder_) {
    PCL_ERROR ("[pcl_subsym::%s::compute] no seeded graph set\n", name_.c_str ());
    return false;
  }
  const FeatureGraph& g = graph_->graph;
  const auto& examples = graph_->example_nodes;
  if (examples.size () < 2 || examples[0].size () < 3 || graph_->node_types.size () != g.nodes.size () ||
      graph_->node_normals.size () != g.nodes.size ()) {
    PCL_ERROR ("[pcl_subsym::%s::compute] inconsistent seeded graph\n", name_.c_str ());
    return false;
  }
  SeededSearch search (*graph_, *builder_, params_, name_, result);
  search.run ();
  return true;
}

} // namespace pcl_subsym
