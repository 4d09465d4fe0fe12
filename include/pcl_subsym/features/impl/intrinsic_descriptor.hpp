/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Implementation of IntrinsicDescriptorEstimation (see intrinsic_descriptor.h).
 */
#pragma once

#include <pcl_subsym/features/intrinsic_descriptor.h>

#include <pcl/common/eigen.h>
#include <pcl/common/point_tests.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <utility>
#include <vector>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace pcl_subsym
{

namespace detail
{

/** The symmetrised k-nearest-neighbour graph of a cloud (the geodesic distances of the
  * intrinsic descriptor run on it): adjacency lists with edge lengths. */
template <typename PointT, typename SearchT>
void
intrinsicKnnGraph (const pcl::PointCloud<PointT>& cloud, SearchT& search, int k,
                   std::vector<std::vector<std::pair<int, float>>>& adjacency)
{
  const int n = static_cast<int> (cloud.size ());
  std::vector<std::vector<int>> knn (n);
  pcl::Indices nn;
  std::vector<float> d2;
  for (int i = 0; i < n; ++i) {
    if (!pcl::isFinite (cloud[i]))
      continue;
    search.nearestKSearch (cloud[i], k + 1, nn, d2);
    for (const auto j : nn)
      if (j != i)
        knn[i].push_back (j);
  }
  adjacency.assign (n, {});
  for (int i = 0; i < n; ++i)
    for (const int j : knn[i]) {
      const float w = (cloud[i].getVector3fMap () - cloud[j].getVector3fMap ()).norm ();
      adjacency[i].emplace_back (j, w);
      adjacency[j].emplace_back (i, w);
    }
  for (auto& a : adjacency) {
    std::sort (a.begin (), a.end ());
    a.erase (std::unique (a.begin (), a.end (), [] (const auto& x, const auto& y) { return x.first == y.first; }),
             a.end ());
  }
}

template <typename PointOutT>
void
setIntrinsicDescriptorNaN (PointOutT& out)
{
  for (auto& v : out.descriptor)
    v = std::numeric_limits<float>::quiet_NaN ();
}

} // namespace detail

template <typename PointInT, typename PointNT, typename PointOutT>
void
IntrinsicDescriptorEstimation<PointInT, PointNT, PointOutT>::computeFeature (PointCloudOut& output)
{
  const PointCloudIn& surface = *surface_;
  const PointCloudIn& input = *input_;
  const auto& normals = *normals_;
  const pcl::Indices& indices = *indices_;
  const std::ptrdiff_t nr_points = static_cast<std::ptrdiff_t> (indices.size ());
  const double R = search_radius_;
  if (!(R > 0.0)) {
    PCL_ERROR ("[pcl_subsym::%s::computeFeature] the descriptor needs a radius search (setRadiusSearch)\n",
               getClassName ().c_str ());
    output.width = output.height = 0;
    output.clear ();
    return;
  }
  std::shared_ptr<const GeodesicGraph> graph = geodesic_graph_;
  if (!graph || graph->size () != surface.size ()) {
    auto built = std::make_shared<GeodesicGraph> ();
    detail::intrinsicKnnGraph (surface, *tree_, std::max (graph_neighbours_, 2), *built);
    graph = built;
  }
  const GeodesicGraph& adjacency = *graph;

  int threads = static_cast<int> (threads_);
#ifdef _OPENMP
  if (threads <= 0)
    threads = omp_get_max_threads ();
#else
  threads = 1;
#endif
  bool dense = true;
  const int n_surface = static_cast<int> (surface.size ());
  (void)threads;

#pragma omp parallel num_threads(threads) reduction(&& : dense)
  {
    pcl::Indices nn;
    std::vector<float> d2;
    std::vector<int> local (n_surface, -1);
    std::vector<double> g;
    std::vector<float> angles;
    using Item = std::pair<double, int>;
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> heap;

#pragma omp for schedule(dynamic, 256)
    for (std::ptrdiff_t idx = 0; idx < nr_points; ++idx) {
      PointOutT& out = output[idx];
      const PointInT& p = input[indices[idx]];
      if (!pcl::isFinite (p) || tree_->radiusSearch (p, R, nn, d2) < 5) {
        detail::setIntrinsicDescriptorNaN (out);
        dense = false;
        continue;
      }
      const std::size_t m = nn.size ();
      std::size_t nearest = 0;
      for (std::size_t j = 1; j < m; ++j)
        if (d2[j] < d2[nearest])
          nearest = j;
      const Eigen::Vector3f pos = p.getVector3fMap ();
      Eigen::Vector3f normal (normals[nn[nearest]].normal_x, normals[nn[nearest]].normal_y,
                              normals[nn[nearest]].normal_z);
      if (!normal.allFinite () || normal.squaredNorm () < 1e-12f) {
        detail::setIntrinsicDescriptorNaN (out);
        dense = false;
        continue;
      }
      normal.normalize ();

      // Dijkstra inside the ball, from the points nearest to p.
      for (std::size_t j = 0; j < m; ++j)
        local[nn[j]] = static_cast<int> (j);
      g.assign (m, std::numeric_limits<double>::infinity ());
      const double start = 1.01 * std::sqrt (static_cast<double> (d2[nearest])) + 1e-12 * R;
      for (std::size_t j = 0; j < m; ++j) {
        const double e = std::sqrt (static_cast<double> (d2[j]));
        if (e <= start) {
          g[j] = e;
          heap.emplace (e, static_cast<int> (j));
        }
      }
      while (!heap.empty ()) {
        const auto [d, j] = heap.top ();
        heap.pop ();
        if (d > g[j])
          continue;
        for (const auto& [s, w] : adjacency[nn[j]]) {
          const int l = local[s];
          if (l < 0)
            continue;
          const double nd = d + w;
          if (nd < g[l]) {
            g[l] = nd;
            heap.emplace (nd, l);
          }
        }
      }
      for (std::size_t j = 0; j < m; ++j)
        local[nn[j]] = -1;

      float values[kSize] = {0};
      double excess[4] = {0, 0, 0, 0};
      int shell_count[4] = {0, 0, 0, 0};
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero ();
      for (std::size_t j = 0; j < m; ++j)
        centroid += surface[nn[j]].getVector3fMap ().template cast<double> ();
      centroid /= static_cast<double> (m);
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero ();
      // Tangent frame for the angles.
      const Eigen::Vector3f u = normal.unitOrthogonal (), v = normal.cross (u);
      angles.clear ();
      for (std::size_t j = 0; j < m; ++j) {
        const Eigen::Vector3f q = surface[nn[j]].getVector3fMap ();
        const double e = std::sqrt (static_cast<double> (d2[j]));
        const double gr = g[j] / R;
        const int bin = std::isfinite (gr) ? std::min (7, static_cast<int> (gr * 4.0)) : 7;
        values[bin] += 1.0f;
        const int shell = std::min (3, static_cast<int> (e / R * 4.0));
        if (e > 0.0 && std::isfinite (g[j])) {
          excess[shell] += std::min (g[j] / e - 1.0, 1.0);
          ++shell_count[shell];
        }
        const Eigen::Vector3d c = q.template cast<double> () - centroid;
        cov += c * c.transpose ();
        if (e > 0.5 * R) {
          const Eigen::Vector3f t = q - pos;
          angles.push_back (std::atan2 (t.dot (v), t.dot (u)));
        }
      }
      for (int b = 0; b < 8; ++b)
        values[b] /= static_cast<float> (m);
      for (int s = 0; s < 4; ++s)
        values[8 + s] = shell_count[s] ? static_cast<float> (excess[s] / shell_count[s]) : 0.0f;
      const Eigen::Vector3d offset = centroid - pos.template cast<double> ();
      const Eigen::Vector3d nd = normal.template cast<double> ();
      const double along = offset.dot (nd);
      values[12] = static_cast<float> ((offset - along * nd).norm () / R);
      values[13] = static_cast<float> (along / R);
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig (cov, Eigen::EigenvaluesOnly);
      const Eigen::Vector3d lambda = eig.eigenvalues ().cwiseMax (0.0);
      const double sum = lambda.sum ();
      for (int k = 0; k < 3; ++k)
        values[14 + k] = sum > 0.0 ? static_cast<float> (lambda[k] / sum) : 0.0f;
      if (angles.empty ()) {
        values[17] = 1.0f;
        values[18] = 1.0f;
      }
      else {
        bool occupied[12] = {false};
        for (const float a : angles)
          occupied[std::min (11, static_cast<int> ((a + M_PI) / (2.0 * M_PI) * 12.0))] = true;
        values[17] = static_cast<float> (std::count (occupied, occupied + 12, false)) / 12.0f;
        std::sort (angles.begin (), angles.end ());
        float gap = angles.front () + 2.0f * static_cast<float> (M_PI) - angles.back ();
        for (std::size_t j = 1; j < angles.size (); ++j)
          gap = std::max (gap, angles[j] - angles[j - 1]);
        values[18] = gap / (2.0f * static_cast<float> (M_PI));
      }
      std::copy (values, values + kSize, out.descriptor);
    }
  }
  output.is_dense = dense;
}

} // namespace pcl_subsym

#define PCL_SUBSYM_INSTANTIATE_IntrinsicDescriptorEstimation(T, NT, OutT)                                              \
  template class pcl_subsym::IntrinsicDescriptorEstimation<T, NT, OutT>;
