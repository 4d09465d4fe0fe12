/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The rigid pose of a reference region on an instance region, chosen over the whole
 * surface of both and not only over the crease lines a match paired.
 */
#pragma once

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Core>

#include <vector>

namespace pcl_subsym
{

/** \brief Settings of alignRegion (absolute lengths, in the cloud's units). */
struct RegionAlignmentParameters
{
  /** \brief Points farther than this from the other region count as this far in the
    * score, and the ICP refinement pairs no points farther apart (0 = 5 % of the
    * reference region's bounding-box diagonal). */
  double truncation = 0.0;
  /** \brief Points taken from each region (an even stride over its rows; 0 = all). */
  int max_points = 400;
  /** \brief Iterations of the ICP refinement from every start. */
  int iterations = 20;
  /** \brief Poses whose score is within this factor of the best fit equally well; of
    * those, the one with the smallest rotation wins. */
  double slack = 1.5;
  /** \brief Paired points whose normals differ by more than this angle (degrees) count
    * as unpaired: a window turned inside out fits the wall's points, not its normals. */
  double max_normal_angle_deg = 60.0;
};

/** \brief One refined start of alignRegion. */
struct RegionPose
{
  /** \brief Reference → instance, rigid (a proper rotation and a translation). */
  Eigen::Matrix4d transform = Eigen::Matrix4d::Identity ();
  /** \brief Truncated RMS distance, both ways (reference → instance and back), with
    * pairs whose normals disagree counted as unpaired. */
  double score = 0.0;
  /** \brief Rotation angle of the pose (radians). */
  double angle = 0.0;
};

/** \brief What alignRegion found. */
struct RegionAlignment
{
  /** \brief The chosen pose. */
  RegionPose pose;
  /** \brief Index into starts of the chosen pose. */
  int chosen = 0;
  /** \brief Every start after its refinement: 0 the guess, 1 the translation of the
    * centroids (the copies in the reference's orientation), 2–5 the four proper
    * rotations taking the reference's principal axes onto the instance's. */
  std::vector<RegionPose> starts;
};

/** \brief Rigid pose of a reference region on an instance region.
  *
  * A match of a few crease edges (one corner of a window, one bar of a cross) pairs the
  * two regions' crease points correctly as edges but may pair the wrong corners: an L is
  * the top-left corner on one window and the bottom-right one on the next, and the warp
  * it seeds maps one window onto the other turned by 180°, or mirrored. The regions
  * themselves (the whole window once the dense stage has snapped them to their smooth
  * pieces) decide: several starts (the match's own pose, the copies' common orientation,
  * the principal axes) are refined by point-to-plane ICP (pcl::IterativeClosestPointWithNormals)
  * and scored by their truncated two-way RMS distance with normals agreeing. Of the
  * poses that fit within `slack` of the best, the one with the smallest rotation wins,
  * so that copies placed in one orientation correspond in that orientation, as the
  * reference subgraph's symmetries are chosen (alignToReferenceSymmetries).
  * \param[in] reference, instance positions and oriented normals of the two regions
  * \param[in] guess the match's pose, reference → instance (rigid)
  * \param[in] params truncation, subsampling, iterations, slack, normal tolerance
  * \return the chosen pose and every refined start; for an empty region, the guess with
  *   an infinite score */
RegionAlignment
alignRegion (const pcl::PointCloud<pcl::PointNormal>& reference, const pcl::PointCloud<pcl::PointNormal>& instance,
             const Eigen::Matrix4d& guess, const RegionAlignmentParameters& params = RegionAlignmentParameters ());

/** \brief Affine map of a reference region onto an instance region, from a rigid start.
  *
  * Copies differ by more than a pose: a window 1.7 wide against one 1.2 wide is off by a
  * quarter of a metre at its far side after the best rigid fit, beyond what a warp's
  * truncated data term pulls in. Starting from `start`, every iteration pairs each
  * reference point with its nearest instance point and each instance point with its
  * nearest reference point (both ways, so the map can neither shrink onto a part of the
  * instance nor swell over it), pairs farther than `truncation` or whose normals differ
  * by more than max_normal_angle_deg left out, and solves the 12 affine parameters by
  * least squares. A step whose map folds (determinant ≤ 0) or whose least squares is
  * degenerate (fewer than 12 pairs, a flat set) ends the iterations with the last good map.
  * \param[in] reference, instance positions and oriented normals of the two regions
  * \param[in] start the rigid pose to start from, reference → instance
  * \param[in] params truncation (required > 0), subsampling, iterations, normal tolerance
  * \return the affine map (last row 0 0 0 1) */
Eigen::Matrix4d
fitRegionAffine (const pcl::PointCloud<pcl::PointNormal>& reference, const pcl::PointCloud<pcl::PointNormal>& instance,
                 const Eigen::Matrix4d& start, const RegionAlignmentParameters& params);

/** \brief Rotation angle (radians) between the rotations of two rigid transforms. */
double
rotationBetween (const Eigen::Matrix4d& a, const Eigen::Matrix4d& b);

} // namespace pcl_subsym
