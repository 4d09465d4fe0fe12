/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The surface cut into smooth pieces along its crease lines, and instance regions
 * snapped to whole pieces: the part of the surface a matched crease pattern bounds.
 */
#pragma once

#include <pcl/PointIndices.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <vector>

namespace pcl_subsym
{

/** \brief Settings of segmentSmoothPieces (absolute lengths, in the cloud's units). */
struct SmoothSegmentParameters
{
  /** \brief Two points are neighbours within this distance (about 12 neighbours at 2
    * spacings on any sampling of one density). */
  double radius = 0.0;
  /** \brief Neighbours join one piece only when their normals differ by at most this
    * angle (degrees): a rounded edge without a crease still separates its faces. */
  double max_angle_deg = 25.0;
  /** \brief A point whose |kmax| is at least this is a crease point: it joins no piece
    * by itself and never carries a piece across. */
  float barrier_curvature = 0.0f;
  /** \brief A crease point joins the piece of its nearest non-crease point when that
    * point is at most this far; farther ones stay unassigned (-1). */
  double attach_radius = 0.0;
  /** \brief Pieces with fewer points than this are dissolved (their points are treated
    * like crease points): specks of a few points that the sampling left without a
    * neighbour in their piece. */
  int min_piece_points = 3;
};

/** \brief Smooth pieces of a surface bounded by its creases: a flood fill over the
  * radius graph of the points below the crease curvature, across neighbours whose
  * normals agree, then every crease point given to the piece of its nearest filled
  * point. This is pcl::RegionGrowing's idea with the crease curvature as its barrier,
  * written out because RegionGrowing tests PCL's curvature (the surface variation), not
  * our signed |kmax|, and cannot hand the barrier points to a piece afterwards.
  * \param[in] cloud positions and unit normals (non-finite points get -1)
  * \param[in] abs_kmax |kmax| per point (NaN: treated as a crease point)
  * \param[in] params radius, angle, barrier, attach radius
  * \param[out] num_pieces number of pieces; labels are 0 .. num_pieces-1
  * \return the piece of every point, or -1 */
std::vector<int>
segmentSmoothPieces (const pcl::PointCloud<pcl::PointNormal>& cloud, const std::vector<float>& abs_kmax,
                     const SmoothSegmentParameters& params, int& num_pieces);

/** \brief Pieces of the host cut off by creases: a strip of wall between a door and a
  * window whose crease bands close it off is still the wall. A non-host piece becomes a
  * host piece when most of its normals agree (within max_angle_deg) with the nearest
  * host point's and the median signed offset of its points from that point's tangent
  * plane is at most max_offset (a window's glass is a recess depth behind the wall).
  * \return the number of pieces made host */
int
extendHost (const pcl::PointCloud<pcl::PointNormal>& cloud, const std::vector<int>& pieces,
            const std::vector<char>& crease, std::vector<char>& host, double max_offset, double max_angle_deg);

/** \brief Objects standing on a host: the pieces that are not host pieces, joined where
  * they meet along a crease (the faces of one window, one key, one ornament): a crease
  * point joins the non-host pieces it has points of within link_radius. A crease point
  * with host points within host_radius joins nothing: it lies on an object's outer
  * border, or in a narrow strip of host between two objects. Host pieces (the wall, a
  * keyboard's base) join nothing, so the objects on a host stay apart.
  * \param[in] cloud positions
  * \param[in] pieces segmentSmoothPieces's labels
  * \param[in] crease per point: a crease point (it may carry a piece label by attachment)
  * \param[in] host per piece: a host piece
  * \param[in] link_radius how far a crease point looks for the pieces it joins
  * \param[in] host_radius how far it looks for the host that keeps it from joining any
  * \return per piece its object (the smallest piece id of the object), -1 for host pieces */
std::vector<int>
linkPiecesIntoObjects (const pcl::PointCloud<pcl::PointNormal>& cloud, const std::vector<int>& pieces,
                       const std::vector<char>& crease, const std::vector<char>& host, double link_radius,
                       double host_radius);

/** \brief Which pieces an instance region takes when it is snapped to whole pieces:
  * those of which at least min_fraction of the points lie in the region (a piece that
  * extends far beyond the region, the wall around a window, is not taken).
  * \param[in] region the region's point indices
  * \param[in] pieces segmentSmoothPieces's labels
  * \param[in] piece_sizes points per piece
  * \param[in] min_fraction the share of a piece that must lie in the region
  * \return the taken pieces, ascending */
std::vector<int>
piecesTakenBy (const std::vector<int>& region, const std::vector<int>& pieces, const std::vector<int>& piece_sizes,
               double min_fraction);

} // namespace pcl_subsym
