/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * SeededFeatureGraph (see seeded_graph.h): descriptors, the clicked types' models,
 * candidates with non-maximum suppression, and the geodesic Voronoi dual.
 */
#include <pcl_subsym/features/intrinsic_descriptor.h>
#include <pcl_subsym/features/impl/intrinsic_descriptor.hpp>
#include <pcl_subsym/features/seeded_graph.h>

#include <pcl/common/point_tests.h>
#include <pcl/console/print.h>
#include <pcl/search/kdtree.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numeric>
#include <queue>
#include <unordered_map>

namespace pcl_subsym
{

struct SeededFeatureGraph::Working
{
  /** Cloud index of every working point. */
  std::vector<int> index;
  /** The working cloud and its symmetrised kNN graph. */
  Cloud::Ptr cloud;
  std::shared_ptr<const std::vector<std::vector<std::pair<int, float>>>> adjacency;
  /** Working point of every node of the returned graph. */
  std::vector<int> node_point;
  /** Search over the working points. */
  pcl::search::KdTree<pcl::PointNormal>::Ptr tree;
};

namespace
{

using Adjacency = std::vector<std::vector<std::pair<int, float>>>;
constexpr int kDims = IntrinsicDescriptor::kSize;

/** Voxel cells of size h keep the point nearest to their centre (in index order on
  * ties), so the subsample is deterministic and every kept point is an input point. */
std::vector<int>
subsample (const pcl::PointCloud<pcl::PointNormal>& cloud, double h)
{
  std::vector<int> kept;
  if (!(h > 0.0)) {
    for (std::size_t i = 0; i < cloud.size (); ++i)
      if (pcl::isFinite (cloud[i]))
        kept.push_back (static_cast<int> (i));
    return kept;
  }
  struct Cell
  {
    int index;
    double d2;
  };
  std::unordered_map<std::int64_t, Cell> cells;
  auto key = [] (std::int64_t x, std::int64_t y, std::int64_t z) {
    return (x & 0x1FFFFF) | ((y & 0x1FFFFF) << 21) | ((z & 0x1FFFFF) << 42);
  };
  for (std::size_t i = 0; i < cloud.size (); ++i) {
    if (!pcl::isFinite (cloud[i]))
      continue;
    const Eigen::Vector3d p = cloud[i].getVector3fMap ().cast<double> () / h;
    const Eigen::Vector3d c = p.array ().floor ();
    const double d2 = (p - c - Eigen::Vector3d::Constant (0.5)).squaredNorm ();
    const auto k = key (static_cast<std::int64_t> (c.x ()), static_cast<std::int64_t> (c.y ()),
                        static_cast<std::int64_t> (c.z ()));
    auto it = cells.find (k);
    if (it == cells.end ())
      cells.emplace (k, Cell{static_cast<int> (i), d2});
    else if (d2 < it->second.d2)
      it->second = Cell{static_cast<int> (i), d2};
  }
  kept.reserve (cells.size ());
  for (const auto& c : cells)
    kept.push_back (c.second.index);
  std::sort (kept.begin (), kept.end ());
  return kept;
}

/** Multi-source Dijkstra: distance, owner (source slot) and parent of every point. */
void
dijkstra (const Adjacency& adj, const std::vector<int>& sources, double max_distance, std::vector<double>& dist,
          std::vector<int>& owner, std::vector<int>& parent)
{
  const std::size_t n = adj.size ();
  dist.assign (n, std::numeric_limits<double>::infinity ());
  owner.assign (n, -1);
  parent.assign (n, -1);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;
  for (std::size_t s = 0; s < sources.size (); ++s) {
    dist[sources[s]] = 0.0;
    owner[sources[s]] = static_cast<int> (s);
    heap.emplace (0.0, sources[s]);
  }
  while (!heap.empty ()) {
    const auto [d, v] = heap.top ();
    heap.pop ();
    if (d > dist[v])
      continue;
    for (const auto& [w, len] : adj[v]) {
      const double nd = d + len;
      if (nd < dist[w] && nd <= max_distance) {
        dist[w] = nd;
        owner[w] = owner[v];
        parent[w] = v;
        heap.emplace (nd, w);
      }
    }
  }
}

/** The working points from a point back to its Dijkstra source. */
std::vector<int>
traceBack (const std::vector<int>& parent, int v)
{
  std::vector<int> path;
  for (; v >= 0; v = parent[v])
    path.push_back (v);
  return path;
}

/** Descriptor model of one clicked type: mean and (C + σ² I)⁻¹ through C's eigenbasis. */
struct TypeModel
{
  Eigen::VectorXd mean;
  Eigen::MatrixXd basis;
  Eigen::VectorXd inverse_variance;
  double sigma = 0.0;

  double
  mahalanobis (const float* d) const
  {
    Eigen::VectorXd x (kDims);
    for (int c = 0; c < kDims; ++c)
      x[c] = d[c] - mean[c];
    const Eigen::VectorXd y = basis.transpose () * x;
    return std::sqrt (y.cwiseAbs2 ().dot (inverse_variance));
  }
};

/** Every descriptor value in units of its spread over the cloud (the values mix
  * histogram fractions, ratios and angles; a difference matters by how much it stands
  * out from the cloud's own variation), then averaged over the working points within
  * radius: single points of a random sampling scatter the histogram bins and the empty
  * sectors by where exactly their neighbours fell; a click is no more precise than that
  * radius anyway. */
void
whitenAndSmooth (const pcl::PointCloud<pcl::PointNormal>& cloud, pcl::search::KdTree<pcl::PointNormal>& tree,
                 double radius, pcl::PointCloud<IntrinsicDescriptor>& d)
{
  Eigen::VectorXd mean = Eigen::VectorXd::Zero (kDims), sq = Eigen::VectorXd::Zero (kDims);
  double count = 0.0;
  for (const auto& x : d)
    if (std::isfinite (x.descriptor[0])) {
      count += 1.0;
      for (int c = 0; c < kDims; ++c) {
        mean[c] += x.descriptor[c];
        sq[c] += static_cast<double> (x.descriptor[c]) * x.descriptor[c];
      }
    }
  if (count < 2.0)
    return;
  mean /= count;
  Eigen::VectorXd scale (kDims);
  for (int c = 0; c < kDims; ++c) {
    const double var = std::max (sq[c] / count - mean[c] * mean[c], 0.0);
    scale[c] = 1.0 / std::max (std::sqrt (var), 1e-3);
  }
  const pcl::PointCloud<IntrinsicDescriptor> raw = d;
  pcl::Indices nn;
  std::vector<float> d2;
  for (std::size_t i = 0; i < raw.size (); ++i) {
    if (!std::isfinite (raw[i].descriptor[0]))
      continue;
    if (!(radius > 0.0) || tree.radiusSearch (cloud[i], radius, nn, d2) == 0)
      nn.assign (1, static_cast<int> (i));
    double acc[kDims] = {0};
    int n = 0;
    for (const auto j : nn)
      if (std::isfinite (raw[j].descriptor[0])) {
        ++n;
        for (int c = 0; c < kDims; ++c)
          acc[c] += raw[j].descriptor[c];
      }
    for (int c = 0; c < kDims; ++c)
      d[i].descriptor[c] = static_cast<float> ((acc[c] / n - mean[c]) * scale[c]);
  }
}

/** The surface normal at a point at the scale of the pattern: the least-variance
  * direction of the points within radius, oriented like their mean normal. A feature
  * point sits where the surface bends (a window's corner is where reveal and wall meet),
  * so its own normal says little about the plane the pattern's angles lie in. */
Eigen::Vector3f
scaleNormal (const pcl::PointCloud<pcl::PointNormal>& cloud, pcl::search::KdTree<pcl::PointNormal>& tree, int s,
             double radius)
{
  pcl::Indices nn;
  std::vector<float> d2;
  const auto& q = cloud[s];
  const Eigen::Vector3f own (q.normal_x, q.normal_y, q.normal_z);
  if (tree.radiusSearch (q, radius, nn, d2) < 3)
    return own.normalized ();
  Eigen::Vector3d c = Eigen::Vector3d::Zero (), mean_normal = Eigen::Vector3d::Zero ();
  for (const auto j : nn) {
    c += cloud[j].getVector3fMap ().cast<double> ();
    const Eigen::Vector3d nj (cloud[j].normal_x, cloud[j].normal_y, cloud[j].normal_z);
    if (nj.allFinite ())
      mean_normal += nj;
  }
  c /= static_cast<double> (nn.size ());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
  for (const auto j : nn) {
    const Eigen::Vector3d x = cloud[j].getVector3fMap ().cast<double> () - c;
    cov += x * x.transpose ();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (cov);
  Eigen::Vector3d n = eig.eigenvectors ().col (0);
  if (n.dot (mean_normal) < 0.0)
    n = -n;
  return n.cast<float> ();
}

TypeModel
buildTypeModel (const std::vector<const float*>& samples, double sigma_scale, double sigma_floor)
{
  TypeModel m;
  const double n = static_cast<double> (samples.size ());
  m.mean = Eigen::VectorXd::Zero (kDims);
  for (const float* s : samples)
    for (int c = 0; c < kDims; ++c)
      m.mean[c] += s[c] / n;
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero (kDims, kDims);
  for (const float* s : samples) {
    Eigen::VectorXd x (kDims);
    for (int c = 0; c < kDims; ++c)
      x[c] = s[c] - m.mean[c];
    cov += x * x.transpose () / n;
  }
  m.sigma = std::max (sigma_scale * std::sqrt (std::max (cov.trace (), 0.0) / kDims), sigma_floor);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig (cov);
  m.basis = eig.eigenvectors ();
  m.inverse_variance = (eig.eigenvalues ().cwiseMax (0.0).array () + m.sigma * m.sigma).inverse ();
  return m;
}

} // namespace

SeededFeatureGraph::SeededFeatureGraph () : name_ ("SeededFeatureGraph") {}

bool
SeededFeatureGraph::compute (SeededGraphResult& result)
{
  result = SeededGraphResult ();
  work_.reset ();
  auto fail = [&] (const char* why) {
    PCL_ERROR ("[pcl_subsym::%s::compute] %s\n", name_.c_str (), why);
    result = SeededGraphResult ();
    return false;
  };
  if (!cloud_ || cloud_->empty ())
    return fail ("no input cloud");
  if (seeds_.size () < 2 || seeds_[0].size () < 3)
    return fail ("needs at least 2 examples of at least 3 clicks");
  for (const auto& ex : seeds_) {
    if (ex.size () != seeds_[0].size ())
      return fail ("the examples have different click counts");
    for (const int i : ex)
      if (i < 0 || i >= static_cast<int> (cloud_->size ()) || !pcl::isFinite ((*cloud_)[i]))
        return fail ("a click is not a finite point of the cloud");
  }
  if (!(params_.descriptor_radius > 0.0))
    return fail ("the descriptor radius must be positive");
  const SeededGraphParameters& p = params_;
  const std::size_t E = seeds_.size (), K = seeds_[0].size ();

  // 1. The working subsample, with every click in it.
  auto work = std::make_shared<Working> ();
  work->index = subsample (*cloud_, p.sample_spacing);
  for (const auto& ex : seeds_)
    work->index.insert (work->index.end (), ex.begin (), ex.end ());
  std::sort (work->index.begin (), work->index.end ());
  work->index.erase (std::unique (work->index.begin (), work->index.end ()), work->index.end ());
  work->cloud.reset (new Cloud);
  for (const int i : work->index)
    work->cloud->push_back ((*cloud_)[i]);
  const int n = static_cast<int> (work->cloud->size ());
  std::unordered_map<int, int> slot_of;
  for (int s = 0; s < n; ++s)
    slot_of[work->index[s]] = s;
  result.samples = static_cast<std::size_t> (n);

  // 2. Descriptors.
  pcl::search::KdTree<pcl::PointNormal>::Ptr tree (new pcl::search::KdTree<pcl::PointNormal>);
  tree->setInputCloud (work->cloud);
  // One geodesic graph for the descriptors, the Voronoi cells and the paths.
  {
    auto graph = std::make_shared<std::vector<std::vector<std::pair<int, float>>>> ();
    detail::intrinsicKnnGraph (*work->cloud, *tree, std::max (p.graph_neighbours, 2), *graph);
    work->adjacency = graph;
  }
  IntrinsicDescriptorEstimation<pcl::PointNormal, pcl::PointNormal> estimation;
  estimation.setGeodesicGraph (work->adjacency);
  estimation.setInputCloud (work->cloud);
  estimation.setInputNormals (work->cloud);
  estimation.setSearchMethod (tree);
  estimation.setRadiusSearch (p.descriptor_radius);
  estimation.setGraphNeighbours (p.graph_neighbours);
  estimation.setNumberOfThreads (static_cast<unsigned> (std::max (p.threads, 0)));
  pcl::PointCloud<IntrinsicDescriptor> descriptors;
  estimation.compute (descriptors);
  if (descriptors.size () != work->cloud->size ())
    return fail ("the descriptor estimation failed");
  whitenAndSmooth (*work->cloud, *tree, p.click_radius, descriptors);

  // 3. A model per clicked type.
  std::vector<TypeModel> models (K);
  pcl::Indices nn;
  std::vector<float> d2;
  // Pooled: one model of all clicks, used for every type (see pool_types).
  for (std::size_t k = 0; k < K; ++k) {
    std::vector<const float*> samples;
    for (std::size_t e = 0; e < E; ++e)
      for (std::size_t kk = 0; kk < K; ++kk) {
        if (kk != k && !p.pool_types)
          continue;
        const int s = slot_of.at (seeds_[e][kk]);
        tree->radiusSearch ((*work->cloud)[s], std::max (p.click_radius, 0.0), nn, d2);
        nn.push_back (s);
        for (const auto j : nn)
          if (std::isfinite (descriptors[j].descriptor[0]))
            samples.push_back (descriptors[j].descriptor);
      }
    if (samples.empty ())
      return fail ("no valid descriptor near a clicked type (too few points in the descriptor ball)");
    models[k] = buildTypeModel (samples, p.sigma_scale, p.sigma_floor);
    result.sigma.push_back (models[k].sigma);
  }

  // 4. Candidates and non-maximum suppression (clicks first).
  std::vector<float> best (n, std::numeric_limits<float>::infinity ());
  std::vector<std::vector<int>> types (n);
  for (int s = 0; s < n; ++s) {
    if (!std::isfinite (descriptors[s].descriptor[0]))
      continue;
    for (std::size_t k = 0; k < K; ++k) {
      const float m = static_cast<float> (models[k].mahalanobis (descriptors[s].descriptor));
      if (m <= p.max_mahalanobis)
        types[s].push_back (static_cast<int> (k));
      best[s] = std::min (best[s], m);
    }
  }
  std::vector<int> order;
  for (int s = 0; s < n; ++s)
    if (!types[s].empty ())
      order.push_back (s);
  result.candidates = order.size ();
  std::stable_sort (order.begin (), order.end (), [&] (int a, int b) { return best[a] < best[b]; });
  std::vector<int> nodes;
  result.example_nodes.assign (E, std::vector<int> (K, -1));
  std::vector<char> suppressed (n, 0);
  auto accept = [&] (int s) {
    nodes.push_back (s);
    if (p.suppression_radius > 0.0 && tree->radiusSearch ((*work->cloud)[s], p.suppression_radius, nn, d2) > 0)
      for (const auto j : nn)
        suppressed[j] = 1;
    suppressed[s] = 1;
  };
  std::vector<int> click_node (n, -1);
  for (std::size_t e = 0; e < E; ++e)
    for (std::size_t k = 0; k < K; ++k) {
      const int s = slot_of.at (seeds_[e][k]);
      if (click_node[s] < 0) {
        click_node[s] = static_cast<int> (nodes.size ());
        accept (s);
      }
      result.example_nodes[e][k] = click_node[s];
    }
  for (const int s : order)
    if (!suppressed[s])
      accept (s);

  // 5. Geodesic Voronoi cells and their dual.
  std::vector<double> dist;
  std::vector<int> owner, parent;
  dijkstra (*work->adjacency, nodes, std::numeric_limits<double>::infinity (), dist, owner, parent);
  std::map<std::pair<int, int>, std::pair<double, std::pair<int, int>>> crossing;
  for (int a = 0; a < n; ++a)
    for (const auto& [b, w] : (*work->adjacency)[a]) {
      if (owner[a] < 0 || owner[b] < 0 || owner[a] >= owner[b])
        continue;
      const double c = dist[a] + w + dist[b];
      const auto key = std::make_pair (owner[a], owner[b]);
      auto it = crossing.find (key);
      if (it == crossing.end () || c < it->second.first)
        crossing[key] = {c, {a, b}};
    }

  FeatureGraph& g = result.graph;
  for (const int s : nodes) {
    FeatureGraph::Node node;
    node.position = (*work->cloud)[s].getVector3fMap ();
    node.point_index = work->index[s];
    g.nodes.push_back (node);
    result.node_normals.push_back (scaleNormal (*work->cloud, *tree, s, 2.0 * p.descriptor_radius));
    result.node_types.push_back (types[s]);
    result.node_mahalanobis.push_back (best[s]);
  }
  // Clicked nodes fit their own types whatever their descriptors say.
  for (std::size_t e = 0; e < E; ++e)
    for (std::size_t k = 0; k < K; ++k) {
      auto& t = result.node_types[result.example_nodes[e][k]];
      if (std::find (t.begin (), t.end (), static_cast<int> (k)) == t.end ())
        t.push_back (static_cast<int> (k));
      std::sort (t.begin (), t.end ());
    }
  for (const auto& [key, value] : crossing) {
    std::vector<int> path = traceBack (parent, value.second.first);
    std::reverse (path.begin (), path.end ());
    const std::vector<int> rest = traceBack (parent, value.second.second);
    path.insert (path.end (), rest.begin (), rest.end ());
    FeatureGraph::Edge edge;
    edge.source = key.first;
    edge.target = key.second;
    edge.kind = 0;
    edge.curvature = 0.0f;
    for (const int s : path) {
      edge.indices.push_back (work->index[s]);
      edge.polyline.push_back ((*work->cloud)[s].getVector3fMap ());
    }
    g.edges.push_back (std::move (edge));
  }
  g.updateAttributes (static_cast<float> (p.descriptor_radius));
  work->node_point = nodes;
  work->tree = tree;
  work_ = work;
  return true;
}

int
SeededFeatureGraph::addNode (FeatureGraph& graph, const Eigen::Vector3f& position) const
{
  if (!work_ || !work_->tree || work_->cloud->empty ())
    return -1;
  pcl::PointNormal q;
  q.getVector3fMap () = position;
  pcl::Indices nn;
  std::vector<float> d2;
  if (work_->tree->nearestKSearch (q, 1, nn, d2) < 1)
    return -1;
  FeatureGraph::Node node;
  node.position = (*work_->cloud)[nn[0]].getVector3fMap ();
  node.point_index = work_->index[nn[0]];
  graph.nodes.push_back (node);
  work_->node_point.push_back (nn[0]);
  return static_cast<int> (graph.nodes.size ()) - 1;
}

int
SeededFeatureGraph::addPolylineEdge (FeatureGraph& graph, int node_a, int node_b,
                                     const std::vector<Eigen::Vector3f>& polyline, double max_offset) const
{
  if (!work_ || !work_->tree || node_a < 0 || node_b < 0 || node_a >= static_cast<int> (graph.nodes.size ()) ||
      node_b >= static_cast<int> (graph.nodes.size ()) || node_a == node_b || polyline.size () < 2)
    return -1;
  FeatureGraph::Edge edge;
  edge.source = node_a;
  edge.target = node_b;
  pcl::Indices nn;
  std::vector<float> d2;
  double offset = 0.0;
  for (std::size_t j = 0; j < polyline.size (); ++j) {
    const bool end = j == 0 || j + 1 == polyline.size ();
    const Eigen::Vector3f x = j == 0 ? graph.nodes[node_a].position
                              : j + 1 == polyline.size () ? graph.nodes[node_b].position
                                                          : polyline[j];
    pcl::PointNormal q;
    q.getVector3fMap () = x;
    if (work_->tree->nearestKSearch (q, 1, nn, d2) < 1)
      return -1;
    if (!end)
      offset += std::sqrt (d2[0]);
    edge.indices.push_back (end ? graph.nodes[j == 0 ? node_a : node_b].point_index : work_->index[nn[0]]);
    edge.polyline.push_back (x);
  }
  if (polyline.size () > 2 && offset / static_cast<double> (polyline.size () - 2) > max_offset)
    return -1;
  graph.edges.push_back (std::move (edge));
  return static_cast<int> (graph.edges.size ()) - 1;
}

pcl::search::KdTree<pcl::PointNormal>::ConstPtr
SeededFeatureGraph::getWorkingSearch () const
{
  return work_ ? work_->tree : pcl::search::KdTree<pcl::PointNormal>::ConstPtr ();
}

SeededFeatureGraph::Cloud::ConstPtr
SeededFeatureGraph::getWorkingCloud () const
{
  return work_ ? work_->cloud : Cloud::ConstPtr ();
}

int
SeededFeatureGraph::addGeodesicEdge (FeatureGraph& graph, int node_a, int node_b, double max_length, bool update) const
{
  if (!work_ || node_a < 0 || node_b < 0 || node_a >= static_cast<int> (work_->node_point.size ()) ||
      node_b >= static_cast<int> (work_->node_point.size ()) || node_a == node_b)
    return -1;
  std::vector<double> dist;
  std::vector<int> owner, parent;
  dijkstra (*work_->adjacency, {work_->node_point[node_a]}, max_length, dist, owner, parent);
  const int target = work_->node_point[node_b];
  if (!std::isfinite (dist[target]))
    return -1;
  std::vector<int> path = traceBack (parent, target);
  std::reverse (path.begin (), path.end ());
  FeatureGraph::Edge edge;
  edge.source = node_a;
  edge.target = node_b;
  for (const int s : path) {
    edge.indices.push_back (work_->index[s]);
    edge.polyline.push_back ((*work_->cloud)[s].getVector3fMap ());
  }
  graph.edges.push_back (std::move (edge));
  if (update)
    graph.updateAttributes (static_cast<float> (params_.descriptor_radius));
  return static_cast<int> (graph.edges.size ()) - 1;
}

} // namespace pcl_subsym
