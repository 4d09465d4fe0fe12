/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Stage 1 of the pipeline (optional, for LiDAR scans): resample a raw scan into an
 * isotropic triangle mesh with pcl::Poisson, cut away the surface Poisson invents far
 * from the data, and keep, for every input point, the mesh vertex it maps to so that
 * results computed on the mesh can be carried back to the input points.
 * \note Berner et al. 2011, §6 ("we first apply Poisson reconstruction to obtain an
 * isotropic resampling of the LiDAR scans").
 */
#pragma once

#include <pcl_subsym/error.h>
#include <pcl_subsym/io/cloud_io.h>

#include <pcl/PolygonMesh.h>
#include <pcl/Vertices.h>
#include <pcl/pcl_base.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

namespace pcl_subsym
{

/** \brief The parameters of PoissonResampling as a plain struct (filled from JSON by the
  * pipeline; the class has the same values as setters). All lengths are relative to the
  * input's mean nearest-neighbour spacing, so the defaults work in any unit. */
struct PoissonOptions
{
  /** \brief Octree depth of pcl::Poisson; 0 = chosen from the spacing (depthForSpacing). */
  int depth = 0;
  /** \brief Depth rule: the finest octree cell must be at most cell_spacing × spacing
    * (PoissonResampling::depthForSpacing). The mesh has about one vertex per cell² of
    * surface, and the cell ends up between cell_spacing / 2 and cell_spacing spacings, so
    * 2 gives 0.25–1 vertex per input point (synthetic facade: 52k vertices for 60k
    * points, 46k for 100k) and smooths noise at the scale of one to two spacings. */
  double cell_spacing = 2.0;
  /** \brief Noise level σ of the input (absolute; 0 = not known, see estimateNoise): when
    * given, the finest cell is also at least noise_cells × σ, so that the surface is
    * fitted over enough points to average the noise out when the noise is comparable to
    * the spacing (a dense scan of a rough or noisy surface). 3 σ: on the 300k synthetic
    * facade with 0.2 % noise (σ = 1.2 spacings) two spacings left the crease graph in
    * fragments (12 groups, F1 0.16); the 100k one, where 2 spacings are 2.8 σ, gave
    * F1 = 1. */
  double noise = 0.0;
  double noise_cells = 3.0;
  /** \brief Clamp of the automatic depth. Below 6 pcl::Poisson cannot resolve a facade's
    * windows at all; above 12 memory grows past a few GB. */
  int min_depth = 6;
  int max_depth = 12;
  /** \brief pcl::Poisson::setSamplesPerNode: fewest points per octree leaf (1–5 for
    * clean data, 15–20 for very noisy data). 1.5 is PoissonRecon's own default. */
  float samples_per_node = 1.5f;
  /** \brief pcl::Poisson::setPointWeight: screening weight pulling the surface through
    * the points (PoissonRecon's and PCL's default, 4). */
  float point_weight = 4.0f;
  /** \brief Trim: mesh vertices farther than trim_spacing × spacing from every input
    * point are removed with their faces; ≤ 0 keeps the whole (closed) Poisson surface.
    * 2: a vertex on the sampled surface is within about half a cell plus the noise of
    * some input point, so 2 spacings keeps the surface whole (on the 60k facade at 0.2 %
    * noise only 1.2 % of the input points — the > 2.6 σ noise tail — end up more than 2
    * spacings from a vertex, none more than 3.6) while cutting the closed surface
    * Poisson adds behind a one-sided scan and the skirts past open borders (there: half
    * the untrimmed area). */
  double trim_spacing = 2.0;
  /** \brief Threads of our passes (trimming and nearest-vertex searches); 0 = all
    * cores. Their results do not depend on it. */
  int threads = 0;
  /** \brief Threads of pcl::Poisson itself (pcl::Poisson::setThreads; 0 = all cores).
    * 1 by default: with more, PCL's parallel sums make the mesh differ in the last bits
    * (and by a vertex or two) from one thread count to another, it gains little on 2
    * cores, and on an oversubscribed machine OpenMP's spin-waiting makes it several
    * times slower (measured 0.62 s on 1 thread vs 3.5 s on 2 for a 10k facade). */
  int poisson_threads = 1;
};

/** \brief Poisson resampling of an oriented point cloud into a trimmed, isotropic mesh.
  *
  * Steps:
  *  1. the finite input points (of the indices, if set) with a valid normal go to
  *     pcl::Poisson<pcl::PointNormal> (normals are normalised; points with a zero or
  *     non-finite normal are skipped, and more than half of them skipped is an error:
  *     the cloud has no normals);
  *  2. the depth is setDepth's, or, when 0, depthForSpacing (longest side of the
  *     bounding box, mean spacing, cell factor, clamp);
  *  3. trimming: vertices farther than the trim distance (default 2 × spacing) from the
  *     nearest used input point are removed, with every face that uses one; vertices no
  *     kept face uses are removed too; the rest are renumbered in Poisson's order.
  *     This removes the closed "bubble" Poisson puts behind a one-sided scan;
  *  4. vertex normals: area-weighted mean of the incident faces' normals, unit; the face
  *     winding is turned, as a whole, to the side most vertices' nearest input normals
  *     agree with; a vertex whose normal still points against its nearest input
  *     point's normal (thin parts, noise) keeps the mesh's normal — the mesh is
  *     consistently oriented by construction;
  *  5. for every point of the input cloud (all of them, not only the indices) the index
  *     of its nearest output vertex, −1 for a non-finite point.
  *
  * Works on pcl::PointNormal only, not templated: its output must be the pipeline's
  * point type, and pcl::Poisson is precompiled in libpcl_surface for the normal types,
  * so a template would only add the heavy poisson4 headers to every user's build.
  *
  * Holds a shared pointer to the input cloud (PCLBase); not thread-safe, one instance per
  * thread.
  * \note Berner et al. 2011, §6.
  *
  * \code
  * pcl_subsym::PoissonResampling poisson;
  * poisson.setInputCloud (cloud); // pcl::PointCloud<pcl::PointNormal>::Ptr, oriented normals
  * poisson.setPointSpacing (spacing);
  * pcl::PolygonMesh mesh;
  * poisson.reconstruct (mesh); // getNearestVertices (): each input point's vertex
  * \endcode
  */
class PoissonResampling : public pcl::PCLBase<pcl::PointNormal>
{
public:
  using PointT = pcl::PointNormal;
  using PointCloud = pcl::PointCloud<PointT>;
  using Ptr = std::shared_ptr<PoissonResampling>;
  using ConstPtr = std::shared_ptr<const PoissonResampling>;
  using pcl::PCLBase<PointT>::input_;
  using pcl::PCLBase<PointT>::indices_;

  PoissonResampling ();

  /** \brief Set every parameter from a PoissonOptions. */
  void
  setOptions (const PoissonOptions& options)
  {
    options_ = options;
  }
  /** \brief The parameters in force. */
  const PoissonOptions&
  getOptions () const
  {
    return options_;
  }

  /** \brief Octree depth; 0 = automatic (depthForSpacing). */
  void
  setDepth (int depth)
  {
    options_.depth = depth;
  }
  int
  getDepth () const
  {
    return options_.depth;
  }
  /** \brief Depth rule's cell factor (finest cell ≤ factor × spacing). */
  void
  setCellSpacingFactor (double factor)
  {
    options_.cell_spacing = factor;
  }
  double
  getCellSpacingFactor () const
  {
    return options_.cell_spacing;
  }
  /** \brief Clamp of the automatic depth. */
  void
  setDepthRange (int min_depth, int max_depth)
  {
    options_.min_depth = min_depth;
    options_.max_depth = max_depth;
  }
  /** \brief pcl::Poisson's samples per node. */
  void
  setSamplesPerNode (float samples)
  {
    options_.samples_per_node = samples;
  }
  float
  getSamplesPerNode () const
  {
    return options_.samples_per_node;
  }
  /** \brief pcl::Poisson's point (screening) weight. */
  void
  setPointWeight (float weight)
  {
    options_.point_weight = weight;
  }
  float
  getPointWeight () const
  {
    return options_.point_weight;
  }
  /** \brief Trim distance in spacings (≤ 0: no trimming). */
  void
  setTrimDistanceFactor (double factor)
  {
    options_.trim_spacing = factor;
  }
  double
  getTrimDistanceFactor () const
  {
    return options_.trim_spacing;
  }
  /** \brief The mean point spacing to use; 0 (default) = measured with computeScale. */
  void
  setPointSpacing (double spacing)
  {
    spacing_ = spacing;
  }
  double
  getPointSpacing () const
  {
    return spacing_;
  }
  /** \brief Threads of our passes; 0 = all cores (PoissonOptions::threads). */
  void
  setNumberOfThreads (unsigned int threads = 0)
  {
    options_.threads = static_cast<int> (threads);
  }
  /** \brief Threads of pcl::Poisson; 0 = all cores (PoissonOptions::poisson_threads). */
  void
  setPoissonThreads (int threads)
  {
    options_.poisson_threads = threads;
  }
  int
  getPoissonThreads () const
  {
    return options_.poisson_threads;
  }

  /** \brief Reconstruct, trim and map.
    * \param[out] vertices the kept mesh vertices with unit normals (is_dense, width = size)
    * \param[out] polygons the kept triangles, indexing `vertices`
    * \param[out] nearest_vertex per input point (input_->size () entries) the index of
    *             the nearest vertex, −1 for a non-finite point
    * On failure (empty input, no normals, zero spacing, Poisson giving nothing, nothing
    * left after trimming) PCL_ERROR and all three outputs cleared. */
  void
  compute (PointCloud& vertices, std::vector<pcl::Vertices>& polygons, std::vector<int>& nearest_vertex);

  /** \brief The same as a pcl::PolygonMesh, the way PCL's surface reconstructions return
    * theirs (pcl::Poisson::reconstruct): mesh.cloud holds the kept vertices as x y z
    * normal_x normal_y normal_z curvature, mesh.polygons the triangles. The map from the
    * input points to the vertices is kept for getNearestVertices. On failure (as compute)
    * PCL_ERROR and an empty mesh. compute is the faster call when the vertices are wanted
    * as points: this one converts them to the mesh's blob. */
  void
  reconstruct (pcl::PolygonMesh& mesh);

  /** \brief Per input point, its nearest vertex of the last reconstruct (−1 for a
    * non-finite point; empty before, or after a failure). */
  const std::vector<int>&
  getNearestVertices () const
  {
    return nearest_vertex_;
  }

  /** \brief Depth used by the last compute (0 before). */
  int
  getUsedDepth () const
  {
    return used_depth_;
  }
  /** \brief Spacing and absolute trim distance used by the last compute. */
  double
  getUsedSpacing () const
  {
    return used_spacing_;
  }
  double
  getUsedTrimDistance () const
  {
    return used_trim_;
  }
  /** \brief Vertices Poisson produced, and how many the trim removed, in the last compute. */
  std::size_t
  getNumPoissonVertices () const
  {
    return poisson_vertices_;
  }
  std::size_t
  getNumTrimmedVertices () const
  {
    return trimmed_vertices_;
  }

  /** \brief The depth rule: the smallest d with 1.1 · longest_side / 2^d ≤ factor ·
    * spacing, clamped to [min_depth, max_depth]. 1.1 · longest_side is the side of
    * pcl::Poisson's bounding cube (its setScale default), so 2^d cells span it and the
    * finest cell is at most factor spacings wide. Example: the synthetic facade (22
    * long, 60k points, spacing 0.058) at factor 2 gives d = ⌈log2(24.2 / 0.117)⌉ =
    * ⌈7.7⌉ = 8 (cell 0.095); at 100k points (spacing 0.049) still 8.
    * Returns min_depth for a non-positive spacing or side. */
  static int
  depthForSpacing (double longest_side, double spacing, double factor, int min_depth = 6, int max_depth = 12);

  /** \brief The class name PCL's messages carry. */
  std::string
  getClassName () const
  {
    return "PoissonResampling";
  }

private:
  PoissonOptions options_;
  double spacing_ = 0.0;
  int used_depth_ = 0;
  double used_spacing_ = 0.0;
  double used_trim_ = 0.0;
  std::size_t poisson_vertices_ = 0;
  std::size_t trimmed_vertices_ = 0;
  std::vector<int> nearest_vertex_;
};

/** \brief Resample a loaded cloud (stage 1) and keep the file-row mapping.
  *
  * The returned LoadedCloud is the trimmed mesh:
  *  - `cloud`, `polygons`: the mesh vertices (unit normals) and triangles;
  *  - `input_index[v]`: for mesh vertex v, the file row of the input point nearest to it
  *    (so input_index is still "a file row for every analysis point", but no longer
  *    one-to-one: several vertices can name one row and rows can be named by none);
  *  - `row_to_analysis[r]` (size num_input_points): for file row r, the mesh vertex the
  *    row's point maps to (its nearest vertex), −1 for rows the loader dropped. This is
  *    the map to carry labels back to the file's rows;
  *  - `num_input_points`, `num_dropped`, `offset`: the input's (rows of the FILE);
  *  - `normals_from_file` = false (the normals are the mesh's); `scale` recomputed with
  *    computeScale on the vertices.
  * \param[in] in a loaded cloud (normals required, as loadCloud gives)
  * \param[in] opts the Poisson parameters
  * \param[out] row_to_analysis the same vector as the result's row_to_analysis
  * \throws StageError when the resampling fails (PoissonResampling cleared its
  * output: no normals, or nothing left after trimming). */
LoadedCloud
poissonResample (const LoadedCloud& in, const PoissonOptions& opts, std::vector<int>& row_to_analysis);

/** \brief Estimate the noise level σ of a sampled surface: for (up to max_samples evenly
  * strided) points, the RMS distance of the point's k nearest neighbours to their
  * least-squares plane, corrected by sqrt(k / (k − 3)) for the fitted plane's degrees of
  * freedom; the lower quartile over the points, divided by 0.93 (the lower quartile of
  * those figures for pure noise at k = 48). Creases and curvature raise single points'
  * figures; the lower quartile ignores them as long as a quarter of the surface is smooth
  * at the scale of k neighbours (a median did not: on a 25k-point facade most points are
  * within 48 neighbours of a window). A noise-free sampling of smooth surfaces gives
  * about (spacing)² / (curvature radius), i.e. nearly 0.
  * \param[in] cloud the points (non-finite ones skipped)
  * \param[in] k neighbours per plane fit (default 16)
  * \param[in] max_samples points evaluated at most (default 20000)
  * \param[in] threads 0 = all cores
  * \return σ in the cloud's units (0 for fewer than k + 1 points) */
double
estimateNoise (const pcl::PointCloud<pcl::PointNormal>& cloud, int k = 16, std::size_t max_samples = 20000,
               int threads = 0);

} // namespace pcl_subsym
