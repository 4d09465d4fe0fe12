/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * SeededMatching (see seeded_matching.h).
 */
#include <pcl_subsym/matching/seeded_matching.h>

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

/** Region image: cells per side, and the margin around the corners' box (a fraction
  * of its extent: the surroundings tell a whole instance from one shifted by half). */
constexpr int kRegionGrid = 8;
constexpr double kRegionMargin = 0.25;

/** The region image of a match (see SeededMatching): a kRegionGrid² grid over the box
  * of its corners in the frame of their plane and the first axis, grown by
  * kRegionMargin of the box on every side; per cell the working points' occupancy
  * (count over the image's mean count, at most 3) and their mean height over the corners' plane
  * (over unit; 0 where empty). corners: the placed corners (missing ones skipped);
  * e1_from/e1_to: the corners whose direction is the frame's first axis. */
bool
regionImage (const std::vector<Eigen::Vector3d>& corners, const Eigen::Vector3d& e1_from, const Eigen::Vector3d& e1_to,
             const Eigen::Vector3d& reference_normal, double unit, const pcl::PointCloud<pcl::PointNormal>& cloud,
             pcl::KdTreeFLANN<pcl::PointNormal>& tree, Eigen::VectorXd& image)
{
  if (corners.size () < 3 || !(unit > 0.0))
    return false;
  Eigen::Vector3d c = Eigen::Vector3d::Zero ();
  for (const auto& x : corners)
    c += x / static_cast<double> (corners.size ());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
  for (const auto& x : corners)
    cov += (x - c) * (x - c).transpose ();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (cov);
  Eigen::Vector3d n = eig.eigenvectors ().col (0);
  if (n.dot (reference_normal) < 0.0)
    n = -n;
  Eigen::Vector3d e1 = (e1_to - e1_from) - (e1_to - e1_from).dot (n) * n;
  if (e1.norm () < 1e-12)
    return false;
  e1.normalize ();
  const Eigen::Vector3d e2 = n.cross (e1);
  Eigen::Vector2d lo = Eigen::Vector2d::Constant (std::numeric_limits<double>::infinity ()), hi = -lo;
  for (const auto& x : corners) {
    const Eigen::Vector2d uv ((x - c).dot (e1), (x - c).dot (e2));
    lo = lo.cwiseMin (uv);
    hi = hi.cwiseMax (uv);
  }
  const Eigen::Vector2d extent = hi - lo;
  if (extent.minCoeff () <= 0.0)
    return false;
  lo -= kRegionMargin * extent;
  hi += kRegionMargin * extent;
  const Eigen::Vector2d cell = (hi - lo) / kRegionGrid;
  const int cells = kRegionGrid * kRegionGrid;
  std::vector<double> count (cells, 0.0), height (cells, 0.0);
  pcl::PointNormal q;
  q.x = static_cast<float> (c.x ());
  q.y = static_cast<float> (c.y ());
  q.z = static_cast<float> (c.z ());
  pcl::Indices nn;
  std::vector<float> d2;
  // The ball around c that holds the box (in the plane) and the height range (±unit).
  const double reach_u = std::max (-lo.x (), hi.x ()), reach_v = std::max (-lo.y (), hi.y ());
  tree.radiusSearch (q, static_cast<float> (std::sqrt (reach_u * reach_u + reach_v * reach_v + unit * unit)), nn, d2);
  for (const auto i : nn) {
    const Eigen::Vector3d x = cloud[i].getVector3fMap ().cast<double> () - c;
    const Eigen::Vector2d uv (x.dot (e1), x.dot (e2));
    const double h = x.dot (n);
    if ((uv.array () < lo.array ()).any () || (uv.array () >= hi.array ()).any () || std::abs (h) > unit)
      continue;
    const int cu = std::clamp (static_cast<int> ((uv.x () - lo.x ()) / cell.x ()), 0, kRegionGrid - 1);
    const int cv = std::clamp (static_cast<int> ((uv.y () - lo.y ()) / cell.y ()), 0, kRegionGrid - 1);
    count[cv * kRegionGrid + cu] += 1.0;
    height[cv * kRegionGrid + cu] += h;
  }
  image.resize (2 * cells);
  // Occupancy relative to the image's mean count: the correlation does not care for
  // the scale, and a density estimate does (a noisy surface is thick); capped at 3 so
  // that a doubly sampled crease does not outweigh the rest.
  const double mean_count = std::accumulate (count.begin (), count.end (), 0.0) / cells;
  if (!(mean_count > 0.0))
    return false;
  for (int j = 0; j < cells; ++j) {
    image[j] = std::min (count[j] / mean_count, 3.0);
    image[cells + j] = count[j] > 0.0 ? height[j] / count[j] / unit : 0.0;
  }
  return true;
}

/** Normalised cross-correlation of two region images, each channel (occupancy, height)
  * standardised on its own so both count alike; a constant channel contributes 0. */
double
imageCorrelation (const Eigen::VectorXd& a, const Eigen::VectorXd& b)
{
  const Eigen::Index half = a.size () / 2;
  double sum = 0.0;
  for (int ch = 0; ch < 2; ++ch) {
    Eigen::VectorXd x = a.segment (ch * half, half), y = b.segment (ch * half, half);
    x.array () -= x.mean ();
    y.array () -= y.mean ();
    const double nx = x.norm (), ny = y.norm ();
    if (nx > 1e-12 && ny > 1e-12)
      sum += x.dot (y) / (nx * ny);
  }
  return sum / 2.0;
}

/** Pattern search for the placement of a match's corners whose region image correlates
  * best with the examples': a shift in the corners' plane and a stretch along its two
  * axes (about the corners' centroid), coarse to fine. The features a match starts from
  * are only as precise as their non-maximum suppression; the region says where the part
  * is. Returns the best correlation; corners are moved in place. */
template <typename Correlation>
double
refineCorners (std::vector<Eigen::Vector3d>& corners, const Eigen::Vector3d& reference_normal,
               const Correlation& correlation, double start)
{
  std::vector<int> placed;
  Eigen::Vector3d c = Eigen::Vector3d::Zero ();
  for (std::size_t k = 0; k < corners.size (); ++k)
    if (corners[k].allFinite ()) {
      placed.push_back (static_cast<int> (k));
      c += corners[k];
    }
  if (placed.size () < 3)
    return start;
  c /= static_cast<double> (placed.size ());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
  for (const int k : placed)
    cov += (corners[k] - c) * (corners[k] - c).transpose ();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (cov);
  Eigen::Vector3d n = eig.eigenvectors ().col (0);
  if (n.dot (reference_normal) < 0.0)
    n = -n;
  const Eigen::Vector3d e1 = eig.eigenvectors ().col (2), e2 = n.cross (e1);
  double ext1 = 0.0, ext2 = 0.0;
  for (const int k : placed) {
    ext1 = std::max (ext1, std::abs ((corners[k] - c).dot (e1)));
    ext2 = std::max (ext2, std::abs ((corners[k] - c).dot (e2)));
  }
  const std::vector<Eigen::Vector3d> original = corners;
  auto place = [&] (const double q[4]) {
    std::vector<Eigen::Vector3d> out = original;
    for (const int k : placed) {
      const Eigen::Vector3d x = original[k] - c;
      out[k] = c + (q[0] * ext1 + std::exp (q[2]) * x.dot (e1)) * e1 +
               (q[1] * ext2 + std::exp (q[3]) * x.dot (e2)) * e2 + x.dot (n) * n;
    }
    return out;
  };
  double q[4] = {0.0, 0.0, 0.0, 0.0};
  double best = start;
  double step[4] = {0.1, 0.1, 0.1, 0.1};
  for (int level = 0; level < 4; ++level) {
    for (int round = 0; round < 6; ++round) {
      bool moved = false;
      for (int d = 0; d < 4; ++d)
        for (const double sign : {1.0, -1.0}) {
          double trial[4] = {q[0], q[1], q[2], q[3]};
          trial[d] += sign * step[d];
          // A correction, not a search: at most a quarter of the extent and ±20 % stretch.
          if (std::abs (trial[d]) > (d < 2 ? 0.25 : 0.2))
            continue;
          const double value = correlation (place (trial));
          if (value > best + 1e-9) {
            best = value;
            std::copy (trial, trial + 4, q);
            moved = true;
          }
        }
      if (!moved)
        break;
    }
    for (double& s : step)
      s *= 0.5;
  }
  corners = place (q);
  return best;
}

/** Otsu's threshold of values in [-1, 1] (64 bins): the split maximising the
  * between-class variance; -1 without values. */
double
otsuThreshold (const std::vector<double>& values)
{
  constexpr int kBins = 64;
  std::vector<double> hist (kBins, 0.0);
  double total = 0.0;
  for (const double v : values)
    if (std::isfinite (v)) {
      hist[std::clamp (static_cast<int> ((v + 1.0) / 2.0 * kBins), 0, kBins - 1)] += 1.0;
      total += 1.0;
    }
  if (total < 2.0)
    return -1.0;
  double sum = 0.0;
  for (int b = 0; b < kBins; ++b)
    sum += b * hist[b];
  double w0 = 0.0, sum0 = 0.0, best = -1.0;
  int split = 0;
  for (int b = 0; b < kBins - 1; ++b) {
    w0 += hist[b];
    sum0 += b * hist[b];
    const double w1 = total - w0;
    if (w0 <= 0.0 || w1 <= 0.0)
      continue;
    const double m0 = sum0 / w0, m1 = (sum - sum0) / w1;
    const double between = w0 * w1 * (m0 - m1) * (m0 - m1);
    if (between > best) {
      best = between;
      split = b;
    }
  }
  return (split + 1.0) / kBins * 2.0 - 1.0;
}

/** Union-find root. */
int
root (std::vector<int>& parent, int a)
{
  while (parent[a] != a)
    a = parent[a] = parent[parent[a]];
  return a;
}

} // namespace

bool
SeededMatching::compute (SeededMatchingResult& result)
{
  result = SeededMatchingResult ();
  if (!graph_ || !builder_) {
    PCL_ERROR ("[pcl_subsym::%s::compute] no seeded graph set\n", name_.c_str ());
    return false;
  }
  FeatureGraph& g = graph_->graph;
  const auto& examples = graph_->example_nodes;
  if (examples.size () < 2 || examples[0].size () < 3 || graph_->node_types.size () != g.nodes.size () ||
      graph_->node_normals.size () != g.nodes.size ()) {
    PCL_ERROR ("[pcl_subsym::%s::compute] inconsistent seeded graph\n", name_.c_str ());
    return false;
  }
  const int E = static_cast<int> (examples.size ()), K = static_cast<int> (examples[0].size ());
  const int N = static_cast<int> (g.nodes.size ());
  auto pos = [&] (int v) { return g.nodes[v].position.cast<double> (); };

  // Normals oriented like the first example's.
  Eigen::Vector3d reference_normal = Eigen::Vector3d::Zero ();
  for (const int v : examples[0]) {
    Eigen::Vector3d n = graph_->node_normals[v].cast<double> ();
    if (reference_normal.dot (n) < 0.0)
      n = -n;
    reference_normal += n;
  }
  reference_normal.normalize ();
  std::vector<Eigen::Vector3d> normal (N);
  for (int v = 0; v < N; ++v) {
    normal[v] = graph_->node_normals[v].cast<double> ();
    if (!normal[v].allFinite ())
      normal[v] = reference_normal;
    if (normal[v].dot (reference_normal) < 0.0)
      normal[v] = -normal[v];
  }

  // ------------------------------------------------------------ the pattern
  Pattern pat;
  std::map<std::pair<int, int>, int> dual_edge;
  for (std::size_t e = 0; e < g.edges.size (); ++e) {
    const int a = g.edges[e].source, b = g.edges[e].target;
    dual_edge.emplace (std::make_pair (std::min (a, b), std::max (a, b)), static_cast<int> (e));
  }
  // The realised edges (the instance's graph edges, its samples and the dense stage's
  // boundary): the outline of the clicked points, their convex hull in the first
  // example's plane in order, where the part's boundary runs; points inside the outline
  // join it by their shortest link. (The dual's own edges between the clicks include an
  // arbitrary diagonal wherever four clicks are co-circular.)
  std::vector<std::pair<int, int>> realised;
  {
    const Eigen::Vector3d u = reference_normal.unitOrthogonal (), v = reference_normal.cross (u);
    std::vector<int> order (K);
    std::iota (order.begin (), order.end (), 0);
    auto uv = [&] (int k) {
      const Eigen::Vector3d x = pos (examples[0][k]);
      return Eigen::Vector2d (x.dot (u), x.dot (v));
    };
    std::sort (order.begin (), order.end (), [&] (int a, int b) {
      const Eigen::Vector2d pa = uv (a), pb = uv (b);
      return pa.x () != pb.x () ? pa.x () < pb.x () : pa.y () < pb.y ();
    });
    auto turn = [&] (int o, int a, int b) {
      const Eigen::Vector2d po = uv (o), pa = uv (a), pb = uv (b);
      return (pa.x () - po.x ()) * (pb.y () - po.y ()) - (pa.y () - po.y ()) * (pb.x () - po.x ());
    };
    std::vector<int> hull (2 * K);
    int h = 0;
    for (int i = 0; i < K; ++i) {
      while (h >= 2 && turn (hull[h - 2], hull[h - 1], order[i]) <= 0.0)
        --h;
      hull[h++] = order[i];
    }
    for (int i = K - 1, t = h + 1; i > 0; --i) {
      while (h >= t && turn (hull[h - 2], hull[h - 1], order[i - 1]) <= 0.0)
        --h;
      hull[h++] = order[i - 1];
    }
    hull.resize (std::max (h - 1, 0));
    std::vector<int> uf (K);
    std::iota (uf.begin (), uf.end (), 0);
    for (std::size_t i = 0; i < hull.size () && hull.size () >= 3; ++i) {
      const int a = hull[i], b = hull[(i + 1) % hull.size ()];
      realised.emplace_back (std::min (a, b), std::max (a, b));
      uf[root (uf, a)] = root (uf, b);
    }
    std::vector<std::tuple<double, int, int>> pairs;
    for (int k = 0; k < K; ++k)
      for (int l = k + 1; l < K; ++l) {
        double mean = 0.0;
        for (int e = 0; e < E; ++e)
          mean += (pos (examples[e][k]) - pos (examples[e][l])).norm () / E;
        pairs.emplace_back (mean, k, l);
        // Every pair constrains the match: the clicks are one instance, and a few
        // points fix its shape only together.
        pat.edges.emplace_back (k, l);
      }
    std::sort (pairs.begin (), pairs.end ());
    for (const auto& [d, k, l] : pairs)
      if (root (uf, k) != root (uf, l)) {
        realised.emplace_back (k, l);
        uf[root (uf, k)] = root (uf, l);
      }
  }
  std::sort (realised.begin (), realised.end ());
  std::sort (pat.edges.begin (), pat.edges.end ());
  const int P = static_cast<int> (pat.edges.size ());
  pat.incident.assign (K, {});
  for (int p = 0; p < P; ++p) {
    const auto [k, l] = pat.edges[p];
    pat.incident[k].emplace_back (l, p);
    pat.incident[l].emplace_back (k, p);
    double mean = 0.0;
    for (int e = 0; e < E; ++e)
      mean += (pos (examples[e][k]) - pos (examples[e][l])).norm () / E;
    pat.length.push_back (mean);
  }
  auto pat_length_of = [&] (int k, int l) {
    double mean = 0.0;
    for (int e = 0; e < E; ++e)
      mean += (pos (examples[e][k]) - pos (examples[e][l])).norm () / E;
    return mean;
  };
  pat.angles.assign (static_cast<std::size_t> (K) * P * P, {0.0, 0.0});
  for (int k = 0; k < K; ++k)
    for (const auto& [a, p] : pat.incident[k])
      for (const auto& [b, q] : pat.incident[k]) {
        if (p >= q)
          continue;
        std::vector<double> theta (E);
        double sx = 0.0, sy = 0.0;
        for (int e = 0; e < E; ++e) {
          const Eigen::Vector3d x = pos (examples[e][k]);
          theta[e] = signedAngle (pos (examples[e][a]) - x, pos (examples[e][b]) - x, normal[examples[e][k]]);
          sx += std::cos (theta[e]);
          sy += std::sin (theta[e]);
        }
        const double mean = std::atan2 (sy, sx);
        double spread = 0.0;
        for (const double t : theta)
          spread = std::max (spread, std::abs (wrapAngle (t - mean)));
        const double shorter = std::min (pat_length_of (k, a), pat_length_of (k, b));
        const double positional =
            shorter > 0.0 ? 2.0 * std::atan (params_.position_tolerance / shorter) : 0.0;
        pat.angles[(static_cast<std::size_t> (k) * P + p) * P + q] = {mean, std::max ({static_cast<double> (params_.max_angle_difference),
                                                  2.0 * spread, positional})};
      }
  {
    std::vector<char> seen (K, 0);
    std::vector<int> queue{0};
    seen[0] = 1;
    for (std::size_t i = 0; i < queue.size (); ++i)
      for (const auto& [l, p] : pat.incident[queue[i]])
        if (!seen[l]) {
          seen[l] = 1;
          pat.tree.emplace_back (queue[i], l);
          queue.push_back (l);
        }
  }
  result.pattern = realised;

  // ------------------------------------------------------------ placing one type
  // With pooled types a feature point may stand for any clicked type it does not fit
  // itself: the clicks of one example often share their local shape (the four corners
  // of a window are mirror images of each other, and the descriptor is mirror-invariant),
  // so which one a point resembles most is noise; the pattern's geometry decides.
  std::vector<std::vector<char>> fits (N, std::vector<char> (K, 0));
  for (int v = 0; v < N; ++v)
    for (const int k : graph_->node_types[v])
      if (k >= 0 && k < K) {
        if (params_.pool_types)
          std::fill (fits[v].begin (), fits[v].end (), 1);
        else
          fits[v][k] = 1;
      }
  const double max_log_ratio = std::log (static_cast<double> (params_.max_length_ratio));
  double reach = 0.0;
  for (const double l : pat.length)
    reach = std::max (reach, l * params_.max_length_ratio);

  // Deviation of putting type b at node y given the placed types (infinite: rejected).
  auto placeCost = [&] (const std::vector<int>& map, int b, int y) {
    double dev = 0.0;
    const Eigen::Vector3d py = pos (y);
    for (const auto& [c, p] : pat.incident[b]) {
      if (map[c] < 0)
        continue;
      const double l = (pos (map[c]) - py).norm ();
      const double r = std::abs (std::log (std::max (l, 1e-300) / pat.length[p]));
      if (!(r <= max_log_ratio))
        return std::numeric_limits<double>::infinity ();
      dev += r;
    }
    // Angles at b (between its placed pattern edges) and at each placed neighbour c
    // (between the new edge and c's other placed pattern edges).
    auto angleAt = [&] (int k, int at_node, int p, int q, const Eigen::Vector3d& to_p, const Eigen::Vector3d& to_q) {
      const int lo = std::min (p, q), hi = std::max (p, q);
      const auto& [mean, tol] = pat.angles[(static_cast<std::size_t> (k) * P + lo) * P + hi];
      const Eigen::Vector3d x = pos (at_node);
      double theta = signedAngle ((p < q ? to_p : to_q) - x, (p < q ? to_q : to_p) - x, normal[at_node]);
      return std::abs (wrapAngle (theta - mean)) <= tol ? std::abs (wrapAngle (theta - mean))
                                                          : std::numeric_limits<double>::infinity ();
    };
    for (const auto& [c, p] : pat.incident[b]) {
      if (map[c] < 0)
        continue;
      for (const auto& [c2, q] : pat.incident[b])
        if (q > p && map[c2] >= 0 && std::isfinite (dev))
          dev += angleAt (b, y, p, q, pos (map[c]), pos (map[c2]));
      for (const auto& [c3, q] : pat.incident[c])
        if (q != p && c3 != b && map[c3] >= 0 && std::isfinite (dev))
          dev += angleAt (c, map[c], p, q, py, pos (map[c3]));
      if (!std::isfinite (dev))
        return dev;
    }
    return dev;
  };

  std::vector<std::vector<int>> of_type (K);
  for (int v = 0; v < N; ++v)
    for (int k = 0; k < K; ++k)
      if (fits[v][k])
        of_type[k].push_back (v);

  // Nodes within reach of each node (the only ones a pattern edge can go to).
  std::vector<std::vector<int>> near (N);
  std::vector<std::vector<float>> near_d2 (N);
  {
    pcl::PointCloud<pcl::PointXYZ>::Ptr nodes (new pcl::PointCloud<pcl::PointXYZ>);
    for (int v = 0; v < N; ++v)
      nodes->push_back (pcl::PointXYZ (g.nodes[v].position.x (), g.nodes[v].position.y (), g.nodes[v].position.z ()));
    pcl::KdTreeFLANN<pcl::PointXYZ> tree;
    tree.setInputCloud (nodes);
    pcl::Indices nn;
    std::vector<float> d2;
    for (int v = 0; v < N; ++v) {
      // Sorted by distance (radiusSearch sorts), so a pattern edge scans only its reach.
      tree.radiusSearch ((*nodes)[v], static_cast<float> (reach), nn, d2);
      near[v].assign (nn.begin (), nn.end ());
      near_d2[v].assign (d2.begin (), d2.end ());
    }
  }
  // The reach of the pattern edge between two types: the length ratio bound.
  auto edgeReach2 = [&] (int a, int b) {
    const double r = params_.max_length_ratio * pat_length_of (a, b);
    return static_cast<float> (r * r);
  };

  std::vector<char> in_example (N, 0);
  for (const auto& ex : examples)
    for (const int v : ex)
      in_example[v] = 1;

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
    /** The corners by type after the region refinement (NaN where missing; empty =
      * the nodes' positions). */
    std::vector<Eigen::Vector3d> corners;
  };
  // Rigid fit rotation angle of a tuple onto the first example (tie-break).
  auto rotationAngle = [&] (const std::vector<int>& nodes) {
    std::vector<int> ks;
    for (int k = 0; k < K; ++k)
      if (nodes[k] >= 0)
        ks.push_back (k);
    Eigen::Matrix3Xd a (3, ks.size ()), b (3, ks.size ());
    for (std::size_t j = 0; j < ks.size (); ++j) {
      a.col (j) = pos (examples[0][ks[j]]);
      b.col (j) = pos (nodes[ks[j]]);
    }
    const Eigen::Matrix4d t = Eigen::umeyama (a, b, false);
    const Eigen::AngleAxisd aa (Eigen::Matrix3d (t.topLeftCorner<3, 3> ()));
    return std::abs (aa.angle ());
  };
  const int min_mapped = std::max (3, K - static_cast<int> (std::floor (params_.max_missing_fraction * K + 1e-9)));

  std::vector<float> tree_reach2;
  for (const auto& [a, b] : pat.tree)
    tree_reach2.push_back (edgeReach2 (a, b));
  // Greedy completion of a tuple along the tree (first tree edge already placed).
  auto complete = [&] (Tuple& t, std::size_t from) {
    for (std::size_t i = from; i < pat.tree.size (); ++i) {
      const auto [a, b] = pat.tree[i];
      if (t.nodes[a] < 0)
        continue;
      int best = -1;
      double best_dev = std::numeric_limits<double>::infinity ();
      const auto& around = near[t.nodes[a]];
      const auto& around_d2 = near_d2[t.nodes[a]];
      const float limit = tree_reach2[i];
      for (std::size_t j = 0; j < around.size () && around_d2[j] <= limit; ++j) {
        const int y = around[j];
        if (!fits[y][b] || in_example[y] || std::find (t.nodes.begin (), t.nodes.end (), y) != t.nodes.end ())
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
  };

  std::vector<int> anchors;
  for (const int x0 : of_type[0])
    if (!in_example[x0])
      anchors.push_back (x0);
  result.anchors = static_cast<int> (anchors.size ());
  // Per anchor, the best few matches (by completeness and cost) go on to the region
  // test: the one with the smallest deviation is not always the right part.
  std::vector<std::vector<Tuple>> per_anchor (anchors.size ());
#pragma omp parallel for schedule(dynamic, 16)
  for (std::ptrdiff_t ai = 0; ai < static_cast<std::ptrdiff_t> (anchors.size ()); ++ai) {
    const int x0 = anchors[ai];
    std::vector<Tuple>& best = per_anchor[ai];
    const int b0 = pat.tree.front ().second;
    // The first edge's candidates, nearest to the pattern's length first; only the few
    // best are grown (each growth scans the anchor's neighbourhood again).
    std::vector<std::pair<double, int>> first;
    for (std::size_t j = 0; j < near[x0].size () && near_d2[x0][j] <= tree_reach2.front (); ++j) {
      const int y = near[x0][j];
      if (y == x0 || !fits[y][b0] || in_example[y])
        continue;
      std::vector<int> probe (K, -1);
      probe[0] = x0;
      const double dev = placeCost (probe, b0, y);
      if (std::isfinite (dev))
        first.emplace_back (dev, y);
    }
    std::sort (first.begin (), first.end ());
    if (static_cast<int> (first.size ()) > params_.first_edge_candidates)
      first.resize (params_.first_edge_candidates);
    for (const auto& [dev0, y] : first) {
      Tuple t;
      t.nodes.assign (K, -1);
      t.nodes[0] = x0;
      const double dev = placeCost (t.nodes, b0, y);
      if (!std::isfinite (dev))
        continue;
      t.nodes[b0] = y;
      t.mapped = 2;
      t.deviation = dev;
      complete (t, 1);
      if (t.mapped < min_mapped)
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
  }
  // One match per point set (a part is found from each of its corners, turned): the
  // cheapest, whose cost includes the turn.
  std::vector<Tuple> found;
  {
    std::map<std::vector<int>, std::size_t> of_set;
    for (auto& list : per_anchor)
      for (auto& t : list) {
        std::vector<int> key = t.nodes;
        std::sort (key.begin (), key.end ());
        const auto it = of_set.find (key);
        if (it == of_set.end ()) {
          of_set.emplace (std::move (key), found.size ());
          found.push_back (std::move (t));
        } else if (t.cost < found[it->second].cost)
          found[it->second] = std::move (t);
      }
  }
  result.matches_found = static_cast<int> (found.size ());

  // ------------------------------------------------------------ region verification
  if (params_.verify_regions) {
    const auto cloud = builder_->getWorkingCloud ();
    double unit = std::numeric_limits<double>::infinity ();
    for (const double l : pat.length)
      unit = std::min (unit, l);
    const int k0 = pat.tree.front ().first, k1 = pat.tree.front ().second;
    pcl::KdTreeFLANN<pcl::PointNormal> tree;
    if (cloud && !cloud->empty ())
      tree.setInputCloud (cloud);
    auto cornersOf = [&] (const std::vector<int>& nodes) {
      std::vector<Eigen::Vector3d> corners (K, Eigen::Vector3d::Constant (std::numeric_limits<double>::quiet_NaN ()));
      for (int k = 0; k < K; ++k)
        if (nodes[k] >= 0)
          corners[k] = pos (nodes[k]);
      return corners;
    };
    auto describe = [&] (const std::vector<Eigen::Vector3d>& by_type, Eigen::VectorXd& image) {
      std::vector<Eigen::Vector3d> corners;
      for (const auto& x : by_type)
        if (x.allFinite ())
          corners.push_back (x);
      // The frame's axis from the first tree edge, or the first two placed corners.
      int a = k0, b = k1;
      if (!by_type[a].allFinite () || !by_type[b].allFinite ()) {
        a = b = -1;
        for (int k = 0; k < K; ++k) {
          if (!by_type[k].allFinite ())
            continue;
          if (a < 0)
            a = k;
          else if (b < 0)
            b = k;
        }
      }
      if (a < 0 || b < 0 || !cloud)
        return false;
      return regionImage (corners, by_type[a], by_type[b], reference_normal, unit, *cloud, tree, image);
    };
    std::vector<Eigen::VectorXd> described;
    for (const auto& ex : examples) {
      Eigen::VectorXd image;
      if (describe (cornersOf (ex), image))
        described.push_back (image);
    }
    if (described.size () >= 2) {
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
        mutual = std::min (mutual, imageCorrelation (described[e], others));
      }
      result.example_correlation = mutual;
      auto correlation = [&] (const std::vector<Eigen::Vector3d>& corners) {
        Eigen::VectorXd image;
        return describe (corners, image) ? imageCorrelation (image, mean) : -1.0;
      };
      std::vector<double> ncc (found.size (), -1.0);
#pragma omp parallel for schedule(dynamic, 8)
      for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t> (found.size ()); ++i) {
        Tuple& t = found[i];
        t.corners = cornersOf (t.nodes);
        ncc[i] = correlation (t.corners);
        if (params_.refine_regions && ncc[i] >= 0.5 * params_.min_region_correlation * mutual)
          ncc[i] = refineCorners (t.corners, reference_normal, correlation, ncc[i]);
      }
      // The threshold: at least min_region_correlation × the examples' agreement (never
      // below the floor: examples that disagree vouch for nothing), and at least Otsu's split of the matches' correlations (most matches are chance
      // placements on the host surface; the parts stand out as a second mode).
      double threshold = std::max (params_.min_region_correlation * mutual, params_.min_region_correlation_floor);
      if (params_.adaptive_threshold)
        threshold = std::max (threshold, otsuThreshold (ncc));
      result.region_threshold = threshold;
      std::vector<Tuple> kept;
      for (std::size_t i = 0; i < found.size (); ++i) {
        if (!(ncc[i] >= threshold)) {
          ++result.regions_rejected;
          continue;
        }
        found[i].region = 1.0 - ncc[i];
        kept.push_back (std::move (found[i]));
      }
      found.swap (kept);
    }
  }
  // Region first; the rotation tie-break decides between the turned copies of one
  // symmetric part (a rectangle matched from each of its corners looks the same).
  const double turn = params_.rotation_preference / M_PI;
  std::stable_sort (found.begin (), found.end (), [turn] (const Tuple& a, const Tuple& b) {
    const double ka = a.region + turn * a.rotation, kb = b.region + turn * b.rotation;
    return a.mapped != b.mapped ? a.mapped > b.mapped : ka != kb ? ka < kb : a.cost < b.cost;
  });

  // ------------------------------------------------------------ selection
  std::vector<char> used (N, 0);
  std::vector<std::vector<int>> chosen;
  std::vector<std::vector<Eigen::Vector3d>> refined;
  for (const auto& ex : examples) {
    chosen.push_back (ex);
    refined.emplace_back ();
    for (const int v : ex)
      used[v] = 1;
  }
  // A match also overlaps one already taken when the centroid of either's corners lies
  // inside the other's corner polygon (in that one's plane), or the centroids are
  // closer than the shortest pattern edge: two such matches share a good part of their
  // area (refined or neighbouring feature points converge on one part, and on a regular
  // arrangement a match half a part off still correlates somewhat).
  double shortest = std::numeric_limits<double>::infinity ();
  for (const double l : pat.length)
    shortest = std::min (shortest, l);
  struct Outline
  {
    Eigen::Vector3d centroid, normal, u, v;
    std::vector<Eigen::Vector2d> hull;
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
  auto outlineOf = [&] (const std::vector<int>& nodes, const std::vector<Eigen::Vector3d>& corners) {
    std::vector<Eigen::Vector3d> pts;
    for (int k = 0; k < K; ++k) {
      const bool refined_k = corners.size () == static_cast<std::size_t> (K) && corners[k].allFinite ();
      if (refined_k || nodes[k] >= 0)
        pts.push_back (refined_k ? corners[k] : pos (nodes[k]));
    }
    Outline o;
    o.centroid = Eigen::Vector3d::Zero ();
    for (const auto& x : pts)
      o.centroid += x / static_cast<double> (pts.size ());
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
    for (const auto& x : pts)
      cov += (x - o.centroid) * (x - o.centroid).transpose ();
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (cov);
    o.normal = eig.eigenvectors ().col (0);
    o.u = eig.eigenvectors ().col (2);
    o.v = o.normal.cross (o.u);
    // Convex hull (counter-clockwise) of the corners in the plane.
    std::vector<Eigen::Vector2d> q;
    for (const auto& x : pts)
      q.emplace_back ((x - o.centroid).dot (o.u), (x - o.centroid).dot (o.v));
    std::sort (q.begin (), q.end (), [] (const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      return a.x () != b.x () ? a.x () < b.x () : a.y () < b.y ();
    });
    auto cross2 = [] (const Eigen::Vector2d& o2, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
      return (a.x () - o2.x ()) * (b.y () - o2.y ()) - (a.y () - o2.y ()) * (b.x () - o2.x ());
    };
    std::vector<Eigen::Vector2d> h (2 * q.size () + 1);
    std::size_t k = 0;
    for (std::size_t i = 0; i < q.size (); ++i) {
      while (k >= 2 && cross2 (h[k - 2], h[k - 1], q[i]) <= 0.0)
        --k;
      h[k++] = q[i];
    }
    for (std::size_t i = q.size () - 1, t = k + 1; i > 0; --i) {
      while (k >= t && cross2 (h[k - 2], h[k - 1], q[i - 1]) <= 0.0)
        --k;
      h[k++] = q[i - 1];
    }
    h.resize (k > 0 ? k - 1 : 0);
    o.hull = h;
    return o;
  };
  std::vector<Outline> taken;
  for (const auto& ex : examples)
    taken.push_back (outlineOf (ex, {}));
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
  // Refined corners become nodes of their own (at the nearest working points).
  for (std::size_t i = examples.size (); i < chosen.size (); ++i)
    for (int k = 0; k < K; ++k)
      if (chosen[i][k] >= 0 && refined[i].size () == static_cast<std::size_t> (K) && refined[i][k].allFinite () &&
          (refined[i][k] - pos (chosen[i][k])).norm () > 0.0) {
        const int v = builder_->addNode (g, refined[i][k].cast<float> ());
        if (v >= 0)
          chosen[i][k] = v;
      }

  // ------------------------------------------------------------ graph edges and the group
  // Realise the pattern's realised edges of every chosen instance as graph edges.
  const int PR = static_cast<int> (realised.size ());
  auto length_of = [&] (const std::pair<int, int>& kl) { return pat_length_of (kl.first, kl.second); };
  std::vector<std::vector<int>> edge_of (chosen.size (), std::vector<int> (PR, -1));
  for (std::size_t i = 0; i < chosen.size (); ++i)
    for (int p = 0; p < PR; ++p) {
      const int a = chosen[i][realised[p].first], b = chosen[i][realised[p].second];
      if (a < 0 || b < 0)
        continue;
      const auto it = dual_edge.find ({std::min (a, b), std::max (a, b)});
      if (it != dual_edge.end ())
        edge_of[i][p] = it->second;
      else {
        // A geodesic between two corners of one part is at most about twice their chord.
        const int e = builder_->addGeodesicEdge (g, a, b, 2.0 * (pos (a) - pos (b)).norm () + 0.5 * length_of (realised[p]),
                                                 false);
        if (e >= 0) {
          edge_of[i][p] = e;
          dual_edge.emplace (std::make_pair (std::min (a, b), std::max (a, b)), e);
        }
      }
    }
  g.updateAttributes (builder_->getTangentLength ());
  // The reference needs every pattern edge.
  for (int p = 0; p < PR; ++p)
    if (edge_of[0][p] < 0) {
      PCL_WARN ("[pcl_subsym::%s::compute] the first example's clicks %d and %d are not connected on the surface\n",
                name_.c_str (), realised[p].first, realised[p].second);
      return true;
    }

  GraphMatchGroup group;
  for (int p = 0; p < PR; ++p)
    group.source_edges.push_back (edge_of[0][p]);
  for (const int v : chosen[0])
    group.source_nodes.push_back (v);
  std::sort (group.source_edges.begin (), group.source_edges.end ());
  std::sort (group.source_nodes.begin (), group.source_nodes.end ());
  auto makeInstance = [&] (std::size_t i) {
    GraphInstance inst;
    for (int p = 0; p < PR; ++p) {
      const int se = edge_of[0][p], te = edge_of[i][p];
      if (te < 0)
        continue;
      // The source edge walked forwards: from its source node, of type ks.
      const int ks = g.edges[se].source == chosen[0][realised[p].first] ? realised[p].first : realised[p].second;
      GraphEdgeCorrespondence c;
      c.source.push_back (OrientedEdge{se, false});
      c.target.push_back (OrientedEdge{te, g.edges[te].source != chosen[i][ks]});
      inst.elements.push_back (c);
      inst.edges.push_back (te);
      ++inst.covered_edges;
    }
    std::sort (inst.elements.begin (), inst.elements.end (),
               [] (const GraphEdgeCorrespondence& a, const GraphEdgeCorrespondence& b) {
                 return a.source.front ().edge < b.source.front ().edge;
               });
    for (int k = 0; k < K; ++k)
      if (chosen[i][k] >= 0)
        inst.nodes.emplace_back (chosen[0][k], chosen[i][k]);
    std::sort (inst.nodes.begin (), inst.nodes.end ());
    std::sort (inst.edges.begin (), inst.edges.end ());
    inst.coverage = static_cast<double> (inst.covered_edges) / PR;
    inst.complete = inst.covered_edges == PR &&
                    std::count (chosen[i].begin (), chosen[i].end (), -1) == 0;
    return inst;
  };
  group.reference = makeInstance (0);
  std::vector<std::pair<GraphInstance, std::size_t>> others;
  for (std::size_t i = 1; i < chosen.size (); ++i) {
    GraphInstance inst = makeInstance (i);
    if (inst.covered_edges == 0)
      continue;
    if (i < static_cast<std::size_t> (E))
      inst.complete = inst.covered_edges == PR; // a clicked example is whole by definition
    others.emplace_back (std::move (inst), i);
  }
  std::stable_sort (others.begin (), others.end (), [] (const auto& a, const auto& b) {
    return a.first.complete != b.first.complete ? a.first.complete : a.first.coverage > b.first.coverage;
  });
  result.instance_nodes.push_back (chosen[0]);
  for (auto& o : others) {
    group.instances.push_back (std::move (o.first));
    result.instance_nodes.push_back (chosen[o.second]);
  }
  group.num_complete = 1;
  for (const auto& inst : group.instances)
    group.num_complete += inst.complete;
  group.score = static_cast<double> (group.num_complete) * PR;
  result.matches.groups.push_back (std::move (group));
  return true;
}

} // namespace pcl_subsym
