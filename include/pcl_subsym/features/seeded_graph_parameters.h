/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The parameters of SeededFeatureGraph, in a header of their own so that the pipeline's
 * Parameters can hold them without pulling in the graph builder and PCL.
 */
#pragma once

namespace pcl_subsym
{

/** \brief Every tunable value of SeededFeatureGraph (absolute lengths; the pipeline
  * derives them from the clicked examples' size). */
struct SeededGraphParameters
{
  /** \brief Descriptor ball radius R (IntrinsicDescriptorEstimation), absolute. */
  double descriptor_radius = 0.0;
  /** \brief Spacing of the working subsample (voxel cells of this size keep the point
    * nearest to their centre); 0 = every point. */
  double sample_spacing = 0.0;
  /** \brief Neighbours per point in the geodesic graph (symmetrised). */
  int graph_neighbours = 10;
  /** \brief Working points within this distance of a click join its type's model. */
  double click_radius = 0.0;
  /** \brief σ_descr = this × the RMS spread per value of a type's model samples around
    * their mean, at least sigma_floor (values are in units of their spread over the
    * cloud, so the floor is a tenth of that). */
  double sigma_scale = 1.0;
  double sigma_floor = 0.1;
  /** \brief One model of all clicks for every type (default true): the clicks of one
    * example are often mirror images of each other (a window's four corners), which a
    * mirror-invariant descriptor cannot tell apart, so their spread is the tolerance the
    * user has shown; false = a model per type from its own clicks. */
  bool pool_types = true;
  /** \brief Candidates: Mahalanobis distance at most this to some type's model (paper:
    * 3). */
  double max_mahalanobis = 3.0;
  /** \brief Non-maximum suppression radius among candidates, absolute. */
  double suppression_radius = 0.0;
  /** \brief Worker threads (0 = all cores). */
  int threads = 0;
};

} // namespace pcl_subsym
