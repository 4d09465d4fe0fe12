#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/error.h>
#include <pcl_subsym/surface/poisson_resampling.h>
#include <pcl_subsym/threads.h>
#include <pcl_subsym/order_statistics.h>

#include <pcl/common/common.h>
#include <pcl/conversions.h>
#include <pcl/common/point_tests.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/surface/poisson.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

#include <omp.h>

namespace pcl_subsym
{

PoissonResampling::PoissonResampling () = default;

int
PoissonResampling::depthForSpacing (double longest_side, double spacing, double factor, int min_depth, int max_depth)
{
  if (!(longest_side > 0.0) || !(spacing > 0.0) || !(factor > 0.0) || !std::isfinite (longest_side / spacing))
    return min_depth;
  const double cells = 1.1 * longest_side / (factor * spacing);
  // Smallest d with 2^d >= cells; the tiny slack keeps exact powers of two exact.
  const int d = cells <= 1.0 ? 0 : static_cast<int> (std::ceil (std::log2 (cells) - 1e-9));
  return std::clamp (d, min_depth, max_depth);
}

void
PoissonResampling::reconstruct (pcl::PolygonMesh& mesh)
{
  PointCloud vertices;
  mesh.polygons.clear ();
  compute (vertices, mesh.polygons, nearest_vertex_);
  pcl::toPCLPointCloud2 (vertices, mesh.cloud);
  mesh.header = input_ ? input_->header : pcl::PCLHeader ();
}

void
PoissonResampling::compute (PointCloud& vertices, std::vector<pcl::Vertices>& polygons,
                            std::vector<int>& nearest_vertex)
{
  vertices.clear ();
  polygons.clear ();
  nearest_vertex.clear ();
  used_depth_ = 0;
  used_spacing_ = used_trim_ = 0.0;
  poisson_vertices_ = trimmed_vertices_ = 0;
  const auto fail = [&] () {
    vertices.clear ();
    polygons.clear ();
    nearest_vertex.clear ();
    deinitCompute ();
  };

  if (!initCompute ())
    return;
  if (input_->empty () || indices_->empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The input cloud is empty!\n", getClassName ().c_str ());
    return fail ();
  }
  if (options_.depth < 0 || options_.depth > 16 || options_.min_depth < 1 || options_.max_depth > 16 ||
      options_.min_depth > options_.max_depth || !(options_.cell_spacing > 0.0) ||
      !(options_.samples_per_node > 0.0f) || !(options_.point_weight >= 0.0f) ||
      !std::isfinite (options_.trim_spacing) || !(spacing_ >= 0.0) || options_.threads < 0 ||
      options_.poisson_threads < 0) {
    PCL_ERROR (
        "[pcl_subsym::%s::compute] Invalid parameters (depth %d in [%d, %d], cell factor %g, samples per node %g, "
        "point weight %g, trim %g, spacing %g)!\n",
        getClassName ().c_str (), options_.depth, options_.min_depth, options_.max_depth, options_.cell_spacing,
        options_.samples_per_node, options_.point_weight, options_.trim_spacing, spacing_);
    return fail ();
  }

  // 1. The points Poisson gets: finite, with a usable normal (normalised).
  PointCloud::Ptr used (new PointCloud);
  used->reserve (indices_->size ());
  std::size_t finite = 0;
  for (const auto i : *indices_) {
    PointT p = (*input_)[i];
    if (!p.getVector3fMap ().allFinite ())
      continue;
    ++finite;
    const Eigen::Vector3f n = p.getNormalVector3fMap ();
    const float len = n.norm ();
    if (!std::isfinite (len) || len < 1e-6f)
      continue;
    p.getNormalVector3fMap () = n / len;
    used->push_back (p);
  }
  if (finite == 0) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The input cloud has no finite points!\n", getClassName ().c_str ());
    return fail ();
  }
  if (2 * used->size () < finite || used->size () < 10) {
    PCL_ERROR (
        "[pcl_subsym::%s::compute] Only %zu of %zu finite points have a normal: the input needs oriented normals!\n",
        getClassName ().c_str (), used->size (), finite);
    return fail ();
  }
  used->width = static_cast<std::uint32_t> (used->size ());
  used->height = 1;
  used->is_dense = true;

  // 2. Depth from the spacing.
  const ScaleInfo scale = computeScale (*used);
  used_spacing_ = spacing_ > 0.0 ? spacing_ : scale.spacing;
  if (!(used_spacing_ > 0.0) || !(scale.longest_side > 0.0)) {
    PCL_ERROR ("[pcl_subsym::%s::compute] The input points all coincide (spacing 0)!\n", getClassName ().c_str ());
    return fail ();
  }
  const double cell = std::max (options_.cell_spacing * used_spacing_, options_.noise_cells * options_.noise);
  used_depth_ = options_.depth > 0
                    ? options_.depth
                    : depthForSpacing (scale.longest_side, cell, 1.0, options_.min_depth, options_.max_depth);
  const int threads = threadCount (options_.threads);

  PointCloud mesh_points;
  std::vector<pcl::Vertices> mesh_faces;
  {
    pcl::Poisson<PointT> poisson;
    poisson.setInputCloud (used);
    poisson.setDepth (used_depth_);
    poisson.setMinDepth (std::min (5, used_depth_));
    // Block solver / iso extraction below depth 8 as PCL's tool does; never above the depth.
    poisson.setSolverDivide (std::min (8, used_depth_));
    poisson.setIsoDivide (std::min (8, used_depth_));
    poisson.setSamplesPerNode (options_.samples_per_node);
    poisson.setPointWeight (options_.point_weight);
    poisson.setThreads (threadCount (options_.poisson_threads));
    poisson.setManifold (true);
    poisson.setOutputPolygons (false);
    // performReconstruction directly: reconstruct () would also build a kd-tree that
    // Poisson never uses.
    poisson.performReconstruction (mesh_points, mesh_faces);
  }
  poisson_vertices_ = mesh_points.size ();
  if (mesh_points.empty () || mesh_faces.empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::compute] pcl::Poisson produced no surface (depth %d)!\n", getClassName ().c_str (),
               used_depth_);
    return fail ();
  }

  // 3. Trim: distance of every Poisson vertex to the nearest used input point.
  pcl::KdTreeFLANN<PointT> input_tree;
  input_tree.setInputCloud (used);
  const std::ptrdiff_t nv = static_cast<std::ptrdiff_t> (mesh_points.size ());
  std::vector<int> nearest_input (nv, -1);
  std::vector<float> nearest_d2 (nv, 0.0f);
#pragma omp parallel for default(none) shared(mesh_points, input_tree, nearest_input, nearest_d2, nv)                  \
    num_threads(threads) schedule(static, 1024)
  for (std::ptrdiff_t v = 0; v < nv; ++v) {
    std::vector<int> idx (1);
    std::vector<float> d2 (1);
    if (mesh_points[v].getVector3fMap ().allFinite () && input_tree.nearestKSearch (mesh_points[v], 1, idx, d2) == 1) {
      nearest_input[v] = idx[0];
      nearest_d2[v] = d2[0];
    }
  }
  used_trim_ = options_.trim_spacing > 0.0 ? options_.trim_spacing * used_spacing_ : 0.0;
  const float trim2 = static_cast<float> (used_trim_ * used_trim_);
  std::vector<char> keep (nv, 0);
  for (std::ptrdiff_t v = 0; v < nv; ++v)
    keep[v] = nearest_input[v] >= 0 && (used_trim_ <= 0.0 || nearest_d2[v] <= trim2);
  std::vector<char> referenced (nv, 0);
  std::vector<pcl::Vertices> kept_faces;
  kept_faces.reserve (mesh_faces.size ());
  for (const auto& f : mesh_faces) {
    if (f.vertices.size () < 3)
      continue;
    bool ok = true;
    for (const auto v : f.vertices)
      if (v < 0 || v >= nv || !keep[v]) {
        ok = false;
        break;
      }
    if (!ok)
      continue;
    for (const auto v : f.vertices)
      referenced[v] = 1;
    kept_faces.push_back (f);
  }
  std::vector<int> new_index (nv, -1);
  for (std::ptrdiff_t v = 0; v < nv; ++v)
    if (referenced[v]) {
      new_index[v] = static_cast<int> (vertices.size ());
      PointT p;
      p.getVector3fMap () = mesh_points[v].getVector3fMap ();
      p.getNormalVector3fMap () = Eigen::Vector3f::Zero ();
      p.curvature = 0.0f;
      vertices.push_back (p);
    }
  trimmed_vertices_ = poisson_vertices_ - vertices.size ();
  if (vertices.empty ()) {
    PCL_ERROR ("[pcl_subsym::%s::compute] Nothing is left after trimming at %g (%g spacings)!\n",
               getClassName ().c_str (), used_trim_, options_.trim_spacing);
    return fail ();
  }
  for (auto& f : kept_faces)
    for (auto& v : f.vertices)
      v = new_index[v];

  // 4. Vertex normals: area-weighted face normals (the cross product's length is twice
  // the area), then one global turn to agree with the input normals.
  std::vector<Eigen::Vector3d> acc (vertices.size (), Eigen::Vector3d::Zero ());
  for (const auto& f : kept_faces) {
    const Eigen::Vector3d a = vertices[f.vertices[0]].getVector3fMap ().cast<double> ();
    // Fan triangulation, in case a polygon has more than three corners.
    for (std::size_t k = 1; k + 1 < f.vertices.size (); ++k) {
      const Eigen::Vector3d b = vertices[f.vertices[k]].getVector3fMap ().cast<double> ();
      const Eigen::Vector3d c = vertices[f.vertices[k + 1]].getVector3fMap ().cast<double> ();
      const Eigen::Vector3d n = (b - a).cross (c - a);
      acc[f.vertices[0]] += n;
      acc[f.vertices[k]] += n;
      acc[f.vertices[k + 1]] += n;
    }
  }
  long vote = 0;
  for (std::ptrdiff_t v = 0; v < nv; ++v) {
    if (new_index[v] < 0)
      continue;
    const double s = acc[new_index[v]].dot ((*used)[nearest_input[v]].getNormalVector3fMap ().cast<double> ());
    vote += s > 0 ? 1 : (s < 0 ? -1 : 0);
  }
  const double sign = vote < 0 ? -1.0 : 1.0;
  if (vote < 0)
    for (auto& f : kept_faces)
      std::reverse (f.vertices.begin (), f.vertices.end ());
  for (std::ptrdiff_t v = 0; v < nv; ++v) {
    if (new_index[v] < 0)
      continue;
    auto& p = vertices[new_index[v]];
    const double len = acc[new_index[v]].norm ();
    if (len > 0.0 && std::isfinite (len))
      p.getNormalVector3fMap () = (sign * acc[new_index[v]] / len).cast<float> ();
    else // degenerate faces only: the nearest input point's normal
      p.getNormalVector3fMap () = (*used)[nearest_input[v]].getNormalVector3fMap ();
  }
  vertices.width = static_cast<std::uint32_t> (vertices.size ());
  vertices.height = 1;
  vertices.is_dense = true;
  polygons.swap (kept_faces);

  // 5. Every input point → its nearest kept vertex.
  pcl::KdTreeFLANN<PointT> vertex_tree;
  vertex_tree.setInputCloud (vertices.makeShared ());
  const std::ptrdiff_t ni = static_cast<std::ptrdiff_t> (input_->size ());
  nearest_vertex.assign (ni, -1);
  const PointCloud& input = *input_;
#pragma omp parallel for default(none) shared(input, vertex_tree, nearest_vertex, ni) num_threads(threads)             \
    schedule(static, 1024)
  for (std::ptrdiff_t i = 0; i < ni; ++i) {
    std::vector<int> idx (1);
    std::vector<float> d2 (1);
    if (input[i].getVector3fMap ().allFinite () && vertex_tree.nearestKSearch (input[i], 1, idx, d2) == 1)
      nearest_vertex[i] = idx[0];
  }
  deinitCompute ();
}

LoadedCloud
poissonResample (const LoadedCloud& in, const PoissonOptions& opts, std::vector<int>& row_to_analysis)
{
  row_to_analysis.clear ();
  if (!in.cloud || in.cloud->empty ())
    throw StageError ("Poisson resampling: the input cloud is empty");
  PoissonResampling poisson;
  poisson.setOptions (opts);
  poisson.setPointSpacing (in.scale.spacing);
  poisson.setInputCloud (in.cloud);
  LoadedCloud out;
  out.cloud.reset (new pcl::PointCloud<pcl::PointNormal>);
  std::vector<int> nearest;
  poisson.compute (*out.cloud, out.polygons, nearest);
  if (out.cloud->empty ())
    throw StageError ("Poisson resampling failed (see the PCL error above)");

  // For each vertex, the file row of its nearest input point.
  pcl_subsym::KdTree<pcl::PointNormal> input_tree;
  input_tree.setInputCloud (in.cloud);
  out.input_index.resize (out.cloud->size ());
  {
    std::vector<int> idx (1);
    std::vector<float> d2 (1);
    for (std::size_t v = 0; v < out.cloud->size (); ++v) {
      input_tree.nearestKSearch ((*out.cloud)[v], 1, idx, d2);
      out.input_index[v] = in.input_index.empty () ? static_cast<std::size_t> (idx[0]) : in.input_index[idx[0]];
    }
  }

  // For each file row, the vertex of its analysis point.
  row_to_analysis.assign (in.num_input_points, -1);
  if (!in.row_to_analysis.empty ()) {
    for (std::size_t r = 0; r < in.row_to_analysis.size () && r < row_to_analysis.size (); ++r) {
      const int a = in.row_to_analysis[r];
      if (a >= 0 && static_cast<std::size_t> (a) < nearest.size ())
        row_to_analysis[r] = nearest[a];
    }
  }
  else {
    for (std::size_t a = 0; a < in.cloud->size (); ++a) {
      const std::size_t r = in.input_index.empty () ? a : in.input_index[a];
      if (r < row_to_analysis.size ())
        row_to_analysis[r] = nearest[a];
    }
  }
  out.row_to_analysis = row_to_analysis;
  out.num_input_points = in.num_input_points;
  out.num_dropped = in.num_dropped;
  out.offset = in.offset;
  out.normals_from_file = false;
  out.scale = computeScale (*out.cloud);
  out.resampled_from = std::make_shared<const LoadedCloud> (in);
  return out;
}

double
estimateNoise (const pcl::PointCloud<pcl::PointNormal>& cloud, int k, std::size_t max_samples, int threads)
{
  pcl::PointCloud<pcl::PointNormal>::Ptr finite (new pcl::PointCloud<pcl::PointNormal>);
  for (const auto& p : cloud)
    if (pcl::isFinite (p))
      finite->push_back (p);
  if (k < 3 || finite->size () < static_cast<std::size_t> (k) + 1)
    return 0.0;
  pcl_subsym::KdTree<pcl::PointNormal> tree;
  tree.setInputCloud (finite);
  const std::size_t stride = std::max<std::size_t> (1, finite->size () / std::max<std::size_t> (1, max_samples));
  const int samples = static_cast<int> ((finite->size () + stride - 1) / stride);
  std::vector<double> rms (static_cast<std::size_t> (samples), 0.0);
#ifdef _OPENMP
  const int nthreads = threads > 0 ? threads : omp_get_max_threads ();
#else
  const int nthreads = 1;
  (void)threads;
#endif
#pragma omp parallel for default(none) shared(finite, tree, rms, stride, samples, k) schedule(static)                  \
    num_threads(nthreads)
  for (int s = 0; s < samples; ++s) {
    pcl::Indices nn;
    std::vector<float> d2;
    if (tree.nearestKSearch ((*finite)[static_cast<std::size_t> (s) * stride], k, nn, d2) < k)
      continue;
    Eigen::Vector3d c = Eigen::Vector3d::Zero ();
    for (const auto j : nn)
      c += (*finite)[j].getVector3fMap ().cast<double> ();
    c /= k;
    Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
    for (const auto j : nn) {
      const Eigen::Vector3d r = (*finite)[j].getVector3fMap ().cast<double> () - c;
      cov += r * r.transpose ();
    }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (cov, Eigen::EigenvaluesOnly);
    rms[s] = std::sqrt (std::max (eig.eigenvalues ()[0], 0.0) / (k - 3));
  }
  // The lower quartile: noise is everywhere, creases and curved parts are not, so this
  // ignores up to three quarters of the points lying near features; for pure noise the
  // per-point figures (45 degrees of freedom at k = 48) have a spread of ~10 %, and
  // their lower quartile is 0.93 σ.
  return nthSmallest (rms, rms.size () / 4) / 0.93;
}

} // namespace pcl_subsym
