/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The local descriptor of the semi-supervised mode (Berner et al. 2011, §4.3): at every
 * point, a histogram of intrinsic distances to the samples in a ball.
 */
#pragma once

#include <pcl_subsym/point_types.h>

#include <pcl/features/feature.h>

#include <memory>
#include <utility>
#include <vector>

namespace pcl_subsym
{

/** \brief IntrinsicDescriptorEstimation computes, at every point, the descriptor the
  * semi-supervised mode compares clicked feature points with: "histograms of intrinsic
  * distances to nearby samples within a neighborhood ball".
  *
  * Per query point p with ball B = the surface points within R (setRadiusSearch) and
  * geodesic distances g(q) from p by Dijkstra on the symmetrised k-nearest-neighbour
  * graph of the surface (setGraphNeighbours, default 10), restricted to the ball, the 19
  * values of pcl_subsym::IntrinsicDescriptor are:
  *  - [0, 8): the histogram of g/R in 8 bins over [0, 2), points beyond 2R or not
  *    reachable inside the ball in the last bin, as fractions of |B| (the paper's
  *    descriptor; a crease shows as geodesic distances longer than the chords);
  *  - [8, 12): per shell of the Euclidean distance e/R (4 shells of 1/4), the mean
  *    geodesic excess min(g/e − 1, 1) (how much the surface folds at that range);
  *  - [12, 14): the ball's centroid offset from p divided by R, in the tangent plane
  *    (magnitude) and along the normal (signed: positive on the side the normal points);
  *  - [14, 17): the ball's covariance eigenvalues over their sum, ascending (flat, line,
  *    isotropic);
  *  - [17, 19): for the points of the outer half of the ball (e > R/2) seen from p in its
  *    tangent plane: the fraction of 12 equal angular sectors that hold none, and the
  *    largest empty angle over 2π.
  * Fractions of |B| and ratios of R make the descriptor independent of the units and
  * of the sampling density; it is invariant under rigid motions and mirrors.
  *
  * Why more than the histogram: normalised by the ball's count, a histogram of geodesic
  * distances is the same on a flat disc, on the straight border of a hole and at a hole's
  * corner (each is a cone of angle < 2π with the same radial profile), yet the corners
  * of window holes are what a user clicks on a facade scan; the centroid offset and the
  * empty sectors tell them apart.
  *
  * Invalid results (a non-finite query or normal, fewer than 5 ball points) are NaN and
  * make the output's is_dense false. The normal at p is the normal of its nearest
  * surface point (normals belong to the surface, as in every pcl::FeatureFromNormals).
  * Holds non-owning shared references to the input, surface, normals and search method;
  * compute() is parallelised with OpenMP (setNumberOfThreads, 0 = all cores) and its
  * result does not depend on the thread count.
  * \note Berner et al. 2011, §4.3.
  * \ingroup features
  */
template <typename PointInT, typename PointNT, typename PointOutT = pcl_subsym::IntrinsicDescriptor>
class IntrinsicDescriptorEstimation : public pcl::FeatureFromNormals<PointInT, PointNT, PointOutT>
{
public:
  using Ptr = std::shared_ptr<IntrinsicDescriptorEstimation<PointInT, PointNT, PointOutT>>;
  using ConstPtr = std::shared_ptr<const IntrinsicDescriptorEstimation<PointInT, PointNT, PointOutT>>;
  using pcl::Feature<PointInT, PointOutT>::feature_name_;
  using pcl::Feature<PointInT, PointOutT>::getClassName;
  using pcl::Feature<PointInT, PointOutT>::indices_;
  using pcl::Feature<PointInT, PointOutT>::input_;
  using pcl::Feature<PointInT, PointOutT>::surface_;
  using pcl::Feature<PointInT, PointOutT>::tree_;
  using pcl::Feature<PointInT, PointOutT>::search_radius_;
  using pcl::FeatureFromNormals<PointInT, PointNT, PointOutT>::normals_;
  using PointCloudOut = typename pcl::Feature<PointInT, PointOutT>::PointCloudOut;
  using PointCloudIn = typename pcl::Feature<PointInT, PointOutT>::PointCloudIn;

  /** \brief Number of values per point. */
  static constexpr int kSize = 19;

  IntrinsicDescriptorEstimation () : graph_neighbours_ (10), threads_ (0)
  {
    feature_name_ = "IntrinsicDescriptorEstimation";
  }

  /** \brief Neighbours per surface point in the graph the geodesic distances run on
    * (symmetrised; default 10). */
  void
  setGraphNeighbours (int k)
  {
    graph_neighbours_ = k;
  }
  int
  getGraphNeighbours () const
  {
    return graph_neighbours_;
  }

  /** \brief The graph the geodesics run on: per surface point, its neighbours and the
    * edge lengths (symmetric). */
  using GeodesicGraph = std::vector<std::vector<std::pair<int, float>>>;

  /** \brief Use this graph of the search surface instead of building the symmetrised
    * k-nearest-neighbour graph in compute (a caller that needs the graph too builds it
    * once, with detail::intrinsicKnnGraph). Ignored unless it has one list per surface
    * point; null = build it. */
  void
  setGeodesicGraph (const std::shared_ptr<const GeodesicGraph>& graph)
  {
    geodesic_graph_ = graph;
  }

  /** \brief Worker threads (0 = all cores). */
  void
  setNumberOfThreads (unsigned int threads)
  {
    threads_ = threads;
  }
  unsigned int
  getNumberOfThreads () const
  {
    return threads_;
  }

protected:
  void
  computeFeature (PointCloudOut& output) override;

private:
  int graph_neighbours_;
  unsigned int threads_;
  std::shared_ptr<const GeodesicGraph> geodesic_graph_;
};

} // namespace pcl_subsym

#ifdef PCL_NO_PRECOMPILE
#include <pcl_subsym/features/impl/intrinsic_descriptor.hpp>
#endif
