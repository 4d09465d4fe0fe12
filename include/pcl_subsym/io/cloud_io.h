/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Stage 0 of the pipeline: load a PCD, PLY (cloud or mesh), OBJ, LAS or XYZ text file into a
 * pcl::PointCloud<pcl::PointNormal>, check that it is something the pipeline can work
 * with, estimate normals when the file has none, and measure its scale. Georeferenced
 * coordinates are recentred (LoadedCloud::offset) so float keeps their precision.
 */
#pragma once

#include <pcl_subsym/io/input_error.h>

#include <pcl/PCLPointCloud2.h>
#include <pcl/Vertices.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Core>

#include <cstddef>
#include <limits>
#include <memory>
#include <string>
#include <vector>

namespace pcl_subsym
{

/** \brief Scale figures of a cloud, the units of the scale-relative defaults. */
struct ScaleInfo
{
  /** \brief Length of the axis-aligned bounding box diagonal. */
  double diagonal = 0.0;
  /** \brief Longest side of the axis-aligned bounding box. */
  double longest_side = 0.0;
  /** \brief Point spacing h = sqrt(area per point), measured from the density (the
    * 16-neighbour ball, see computeScale), so that it is the same on random, grid and
    * scan-line samplings of one density. */
  double spacing = 0.0;
};

/** \brief Options of loadCloud. */
struct LoadOptions
{
  /** \brief Neighbours for normal estimation (pcl::NormalEstimationOMP). */
  int normal_k = 16;
  /** \brief Estimate normals even when the file has valid ones. */
  bool recompute_normals = false;
  /** \brief Fewest finite points accepted. 20 is the floor below which no stage can
    * work (normals need k = 16 neighbours, the curvature fit 6, matching several
    * instances of many points each); the effective floor is max(min_points, normal_k + 1). */
  std::size_t min_points = 20;
  /** \brief Threads for normal estimation; 0 = all cores. */
  int threads = 0;
};

/** \brief What loadCloud returns: the analysis cloud and how it maps to the file. */
struct LoadedCloud
{
  /** \brief Finite points with unit normals (non-finite points dropped), in a canonical
    * order that depends on the positions alone (Z-order, see loadCloud), so that results
    * do not depend on the order of the file's rows; input_index maps them back. An
    * organized cloud (a range image) without dropped points keeps its grid order. */
  pcl::PointCloud<pcl::PointNormal>::Ptr cloud;
  /** \brief Faces of a mesh file, indexing `cloud` (faces on dropped points removed). */
  std::vector<pcl::Vertices> polygons;
  /** \brief For each point of `cloud`, its index (row) in the file. Results are mapped
    * back to the file's order through it (the tools write one output point per input point).
    * After poissonResample (stage 1) `cloud` is a mesh and this is, for each mesh vertex,
    * the file row of the input point nearest to it: still a row for every analysis
    * point, but no longer one-to-one (use row_to_analysis to map results back). */
  std::vector<std::size_t> input_index;
  /** \brief For each file row (num_input_points entries), the index in `cloud` of the
    * analysis point that row's results come from, −1 for a dropped row. Empty (as
    * loadCloud leaves it) means the identity through input_index: row input_index[i]
    * ↔ point i, dropped rows have none. Filled by poissonResample (row → nearest mesh
    * vertex), so labels are carried back as label[row] = label_of[row_to_analysis[row]]. */
  std::vector<int> row_to_analysis;
  /** \brief Points in the file, including the dropped ones. */
  std::size_t num_input_points = 0;
  /** \brief Points dropped for NaN/Inf coordinates. */
  std::size_t num_dropped = 0;
  /** \brief True when the normals came from the file, false when estimated. */
  bool normals_from_file = false;
  /** \brief Scale figures of `cloud`. */
  ScaleInfo scale;
  /** \brief Subtracted from every file coordinate on load (computed in double before
    * the cast to float): file position = cloud position + offset. Zero unless the
    * coordinates are georeferenced — the bounding-box centre c and longest side L of the
    * finite points satisfy max|c_i| > 1e4 (file units) or max|c_i| > 1e3 · L — in which
    * case it is c itself. The box is that of the bulk of the points (within 10 times the
    * 98th-percentile distance of the coordinate-wise median), so that a far outlier does
    * not move the offset away from the data. Writers of outputs "in input coordinates" must add it back
    * (in double). Also subtracted from an organized cloud's sensor origin. */
  Eigen::Vector3d offset = Eigen::Vector3d::Zero ();
  /** \brief The cloud this one was resampled from (set by poissonResample; null for a
    * cloud loaded as it is): outputs with one row per file point take the rows'
    * positions from it. */
  std::shared_ptr<const LoadedCloud> resampled_from;
};

/** \brief Load and check a point cloud or mesh file.
  *
  * Formats by extension (case-insensitive): `.pcd`, `.ply` (vertices and, if present,
  * faces), `.obj` (v, vn and f lines; our own reader), `.las` (LAS 1.0–1.4, point formats
  * 0–10, see readLas; `.laz` is refused with a hint to decompress it), and XYZ text
  * `.xyz`, `.txt`, `.pts`, `.asc`. Fields other than x y z and normal_x/y/z (colours,
  * intensity, labels, …) are ignored here (loadFileRows keeps them); coordinates of any
  * numeric type (float, double, integers) are read in double.
  *
  * The file must be a regular file (symlinks followed): a FIFO or a device is refused
  * before it is opened. Every size a header announces is checked, without overflow,
  * against the file's length before anything is allocated; an ASCII body must hold
  * exactly the rows its header announces, each of numbers only.
  *
  * XYZ text: one point per line, numbers separated by spaces, tabs, commas or
  * semicolons; the first three are x y z, further columns are ignored, except that when
  * every row has exactly 6 columns and columns 4–6 have unit length (±10 %) on every
  * row, they are taken as the normal nx ny nz (so `x y z r g b` colours are not
  * mistaken for normals). Blank lines and lines starting with '#' or "//" are skipped;
  * so are a first line of non-numeric words (column names) and a first line holding one
  * integer (the point count of .pts files). Any other row with a non-numeric token or
  * fewer than 3 numbers is an InputError naming the line. "nan"/"inf" values are
  * non-finite points (dropped like in the other formats).
  *
  * Normals are taken from the file when every kept point has a finite,
  * non-zero normal (they are normalised); otherwise (or with recompute_normals) they are
  * estimated and oriented consistently (see estimateNormals).
  *
  * Huge coordinates (georeferenced scans) are recentred: see LoadedCloud::offset. A
  * coordinate beyond float's range (outputs are single precision) or an extent beyond
  * 1e15 units (squared distances would overflow float) is an InputError.
  *
  * The kept points are sorted by their Morton (Z-order) code on a 2^10 grid over the
  * bounding box, ties by exact position, then by row: every later stage makes greedy
  * choices in point order, and in this order a permuted file gives the same result.
  *
  * \throws InputError("FILE: problem") when the file is missing, unreadable, truncated,
  * of an unknown format, not a regular file, has no x/y/z, has a malformed text row, has
  * too few finite points, or all its points (but for 2 % of outliers) coincide or lie on
  * one line.
  */
LoadedCloud
loadCloud (const std::string& path, const LoadOptions& options = LoadOptions ());

/** \brief Estimate unit normals with pcl::NormalEstimationOMP (k nearest neighbours) and
  * orient them consistently.
  *
  * Orientation: when sensor_origin is finite (loadCloud passes it for organized clouds,
  * i.e. range images) every normal is turned toward it (pcl::flipNormalTowardsViewpoint).
  * Otherwise orientNormalsConsistently (features/normal_orientation.h) propagates the
  * sign along a minimum spanning tree of the k-nearest-neighbour graph.
  * Points whose normal cannot be estimated get the normal of their nearest valid
  * neighbour.
  */
void
estimateNormals (
    pcl::PointCloud<pcl::PointNormal>& cloud, int k, int threads = 0,
    const Eigen::Vector4f& sensor_origin = Eigen::Vector4f::Constant (std::numeric_limits<float>::quiet_NaN ()));

/** \brief Bounding-box diagonal, longest side and the point spacing h = sqrt(area per
  * point), from the median squared distance to the 16th neighbour over at most 20000
  * points spread evenly over the cloud (deterministic), ignoring exact duplicates:
  * h^2 = pi median(r_16^2) / (16 - 1/3). It is the same on i.i.d. random, jittered-grid
  * and scan-line samplings of one density (within a few per cent; a perfect square
  * lattice measures ~1.0 h), unlike the mean nearest-neighbour distance (~0.5 h on random
  * samplings, ~0.85 h on jittered grids). Points near the cloud's border see a larger
  * ball; on small clouds that biases h up. */
ScaleInfo
computeScale (const pcl::PointCloud<pcl::PointNormal>& cloud);

/** \brief How far a cloud is from sampling a surface: the median, over at most `samples`
  * points spread evenly over the cloud (deterministic), of the surface variation
  * λ0 / (λ0 + λ1 + λ2) of the covariance of each one's k nearest neighbours (λ0 the
  * smallest eigenvalue). 0 on a plane; about 0.27 at k = 256 for points filling a volume
  * (uniform in a cube); measured at k = 256 on our scenes and scans: clean synthetic
  * scenes 0.02, 0.5 % noise 0.04–0.15, real facades and streets 0.01–0.05, a statue
  * 0.11. */
double
medianSurfaceVariation (const pcl::PointCloud<pcl::PointNormal>& cloud, int k = 256, std::size_t samples = 2000);

/** \brief Throw InputError(path, …) when the points are too few, all coincide, or all
  * lie on one line (no surface to analyse). The verdict is that of the 98 % of the
  * points nearest the coordinate-wise median, so that a few far outliers neither make a
  * facade with one point 10^9 away a "line" nor a line with one far point a surface. */
void
checkDegenerate (const pcl::PointCloud<pcl::PointNormal>& cloud, const std::string& path, std::size_t min_points);

/** \brief The rows of a point cloud file as a blob, every field kept (for outputs that
  * must carry the input's colours, intensities and labels through): PCD and PLY as
  * PCL reads them (a mesh's vertices; its faces are not kept), LAS as readLas does
  * (intensity, classification, returns, … as fields), OBJ and XYZ text as double x y z
  * (and float normal_x/y/z when loadCloud would take the normals).
  * Rows are in file order, one per point loadCloud counted (num_input_points).
  * \throws InputError as loadCloud does */
pcl::PCLPointCloud2
loadFileRows (const std::string& path);

/** \brief The field called name of a blob, or null (pcl::getFieldIndex as a pointer). */
const pcl::PCLPointField*
blobField (const pcl::PCLPointCloud2& blob, const std::string& name);

/** \brief Field f (its first element) of point i (row-major, row_step respected) as a
  * double, whatever its numeric type; NaN for an unknown type. */
double
blobFieldValue (const pcl::PCLPointCloud2& blob, const pcl::PCLPointField& f, std::size_t i);

} // namespace pcl_subsym
