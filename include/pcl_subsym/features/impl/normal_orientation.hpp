/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Implementation of normal_orientation.h (include it for point types that are not
 * instantiated in the library).
 */
#pragma once

#include <pcl_subsym/features/normal_orientation.h>

#include <pcl/search/kdtree.h>

#include <Eigen/Core>

#include <cmath>
#include <functional>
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
template <typename PointT>
inline bool
hasUnitNormal (const PointT& p)
{
  const Eigen::Vector3f n = p.getNormalVector3fMap ();
  return (n.allFinite () && n.squaredNorm () > 0.5f);
}
} // namespace detail

template <typename PointT>
void
orientNormalsConsistently (pcl::PointCloud<PointT>& cloud, int k, int threads,
                           const typename pcl::search::Search<PointT>::Ptr& search)
{
  const std::size_t n = cloud.size ();
  if (n == 0 || k < 1)
    return;
  // The tree indexes a copy of the points: the normals of `cloud` change below.
  typename pcl::search::Search<PointT>::Ptr tree = search;
  if (!tree) {
    tree.reset (new pcl::search::KdTree<PointT>);
    tree->setInputCloud (cloud.makeShared ());
  }
  std::vector<char> valid (n, 0);
  for (std::size_t i = 0; i < n; ++i)
    valid[i] = detail::hasUnitNormal (cloud[i]);

  std::vector<std::vector<int>> nbrs (n);
  {
    std::vector<float> d2;
#ifdef _OPENMP
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads > 0 ? threads : omp_get_num_procs()) private(d2)
#endif
    for (std::ptrdiff_t i = 0; i < static_cast<std::ptrdiff_t> (n); ++i)
      tree->nearestKSearch (static_cast<int> (i), k, nbrs[i], d2);
  }
  (void)threads;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero ();
  for (const auto& p : cloud)
    centroid += p.getVector3fMap ().template cast<double> ();
  centroid /= static_cast<double> (n);

  std::vector<char> done (n, 0);
  using Item = std::pair<float, std::pair<int, int>>; // (weight, (node, parent))
  std::vector<int> component;
  for (std::size_t seed = 0; seed < n; ++seed) {
    if (done[seed] || !valid[seed])
      continue;
    component.clear ();
    std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
    queue.push ({0.0f, {static_cast<int> (seed), -1}});
    while (!queue.empty ()) {
      const auto np = queue.top ().second;
      queue.pop ();
      const int node = np.first, parent = np.second;
      if (done[node])
        continue;
      done[node] = 1;
      component.push_back (node);
      if (parent >= 0 && cloud[node].getNormalVector3fMap ().dot (cloud[parent].getNormalVector3fMap ()) < 0.0f)
        cloud[node].getNormalVector3fMap () *= -1.0f;
      const Eigen::Vector3f nn = cloud[node].getNormalVector3fMap ();
      for (const int j : nbrs[node])
        if (!done[j] && valid[j])
          queue.push ({1.0f - std::abs (nn.dot (cloud[j].getNormalVector3fMap ())), {j, node}});
    }
    long vote = 0;
    for (const int i : component) {
      const Eigen::Vector3d d = cloud[i].getVector3fMap ().template cast<double> () - centroid;
      const double s = d.dot (cloud[i].getNormalVector3fMap ().template cast<double> ());
      vote += s > 0 ? 1 : (s < 0 ? -1 : 0);
    }
    if (vote < 0)
      for (const int i : component)
        cloud[i].getNormalVector3fMap () *= -1.0f;
  }
}

template <typename PointT>
double
normalSignDisagreement (const pcl::PointCloud<PointT>& cloud, int k, std::size_t samples,
                        const typename pcl::search::Search<PointT>::Ptr& search)
{
  const std::size_t n = cloud.size ();
  if (n < 2 || k < 1 || samples == 0)
    return (0.0);
  typename pcl::search::Search<PointT>::Ptr tree = search;
  if (!tree) {
    tree.reset (new pcl::search::KdTree<PointT>);
    tree->setInputCloud (cloud.makeShared ());
  }
  const std::size_t step = std::max<std::size_t> (1, n / samples);
  std::size_t pairs = 0, disagree = 0;
  pcl::Indices idx;
  std::vector<float> d2;
  for (std::size_t i = 0; i < n; i += step) {
    if (!detail::hasUnitNormal (cloud[i]))
      continue;
    const Eigen::Vector3f ni = cloud[i].getNormalVector3fMap ();
    tree->nearestKSearch (static_cast<int> (i), k + 1, idx, d2);
    for (const auto j : idx) {
      if (static_cast<std::size_t> (j) == i || !detail::hasUnitNormal (cloud[j]))
        continue;
      const float c = ni.dot (cloud[j].getNormalVector3fMap ());
      if (std::abs (c) < 0.7f)
        continue;
      ++pairs;
      disagree += c < 0.0f;
    }
  }
  return (pairs ? static_cast<double> (disagree) / static_cast<double> (pairs) : 0.0);
}

} // namespace pcl_subsym

#define PCL_SUBSYM_INSTANTIATE_NormalOrientation(T)                                                                    \
  template void pcl_subsym::orientNormalsConsistently<T> (pcl::PointCloud<T>&, int, int,                               \
                                                          const typename pcl::search::Search<T>::Ptr&);                \
  template double pcl_subsym::normalSignDisagreement<T> (const pcl::PointCloud<T>&, int, std::size_t,                  \
                                                         const typename pcl::search::Search<T>::Ptr&);
