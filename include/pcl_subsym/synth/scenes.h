/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Synthetic scenes with ground truth (the library side of pcl_subsym_synth): surfaces
 * whose repeated parts vary non-rigidly in a known two-dimensional shape space, sampled
 * near-uniformly with exact normals, with per-point instance labels and template
 * coordinates, optional Gaussian noise and an optional hole in one instance.
 *
 * Two scenes:
 *
 *  - "facade": a 22 × 13 wall (front face z = 0, x ∈ [0, 22], y ∈ [0, 12.2] up to the
 *    cornice) with 3 floors × 5 columns of recessed ARCHED windows (instances 1..15,
 *    floor-major from the bottom left), a rectangular recessed door (1.4 × 2.6, depth 0.4,
 *    at x = 8.8 on the ground) and a cornice (cove r = 0.3, soffit, fascia, top, with end
 *    caps) along the top. Wall, door and cornice are background (instance 0).
 *    Latent per window: [w, h], w ∈ [1.2, 1.8] (opening width), h ∈ [2.0, 3.0] (total
 *    opening height, arch included), drawn uniformly per window from the seed; the
 *    recess depth d = 0.3 is the same for all.
 *
 *  - "keyboard": a 15.8 × 5.8 plate (top z = 0, 0.6 thick, sides sampled) with 62 keys in
 *    5 rows of 15 units (u = 1): widths 1u, 1.25u, 1.5u, 2u and a 6u space bar. Each key is
 *    a tapered cap (top face + 4 planar trapezoid sides) on the plate, footprint
 *    (k·u − 0.18) × 0.82 (the 0.18 gap is ≈ 4 point spacings at 60000 points, so the plate between keys is sampled), top inset by the constant taper t = 0.06 on every side, so keys
 *    of different widths are NOT scaled copies. Two cap heights drawn from the seed,
 *    H_low ∈ [0.40, 0.50] on rows 0, 2, 4 and H_high ∈ [0.55, 0.70] on rows 1, 3 (row 0 is
 *    the front, space-bar row). Latent per key: [W, H] (footprint width, cap height).
 *    The plate is background. Instances 1..62 row by row from the front left.
 *
 * Template coordinates (tu, tv, tw) — equal template coordinates on two instances of a
 * group are corresponding points under the scene's known deformation, which maps
 * template coordinates identically; the maps below are exact (piecewise affine /
 * bilinear, no approximation):
 *
 *  - Window, in its local frame (origin = bottom centre of the opening on the wall's front
 *    plane, x right, y up, z out of the wall; the glass is the plane z = −d). The opening
 *    is the rectangle |x| ≤ w/2, 0 ≤ y ≤ h_s with h_s = h − w/2, topped by the half disc of
 *    radius w/2 centred at (0, h_s). The instance surface is the reveal (the opening
 *    outline × z ∈ [−d, 0]: sill, two sides, curved arch reveal) plus the glass.
 *        tu = x / w                                  ∈ [−½, ½]
 *        tv = y / h_s                 if y ≤ h_s     ∈ [0, 1]   (straight part)
 *        tv = 1 + (y − h_s) / w       if y >  h_s    ∈ (1, 1.5] (arch part)
 *        tw = −z / d                                 ∈ [0, 1]   (0 at the wall, 1 on the glass)
 *    The straight part is scaled by (w, h_s) and the arch by w alone, so the arch maps
 *    onto the arch exactly under any change of (w, h). Glass: tw = 1; side reveals:
 *    tu = ±½; sill: tv = 0; arch reveal: tu² + (tv − 1)² = ¼.
 *
 *  - Key, in its local frame (origin = centre of the footprint on the plate top z = 0, x
 *    across the width, y across the depth towards the back, z up). With the half extents
 *    at height fraction s, a(s) = W/2 − t·s and b(s) = D/2 − t·s:
 *        tw = z / H ∈ [0, 1],  tu = x / (2 a(tw)) ∈ [−½, ½],  tv = y / (2 b(tw)) ∈ [−½, ½]
 *    Top face: tw = 1; side faces: |tu| = ½ or |tv| = ½.
 *
 * Sampling: every surface piece gets points in proportion to its exact area (largest
 * remainder, so the total is exactly N before the hole), placed on a jittered grid in an
 * area-preserving parameterisation of the piece (blue-noise-like, near-uniform density).
 * The geometry and the latent parameters depend on the seed only, never on N; the
 * sampling, the noise and the hole draw from separate streams of the seed, so the same
 * seed with and without noise gives the same clean points.
 *
 * Point order: piece by piece (facade: wall, then each window's reveal and glass, door,
 * cornice; keyboard: plate, plate sides, then each key's top and sides), not shuffled.
 *
 * Determinism: std::mt19937_64 (bit-exact by the standard) with our own uniform and
 * Box–Muller transforms; same options → same points, bit for bit.
 */
#pragma once

#include <pcl_subsym/io/json.h>
#include <pcl_subsym/point_types.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Core>

#include <cstdint>
#include <string>
#include <vector>

namespace pcl_subsym
{
namespace synth
{

/** \brief The options of a synthetic scene (the options of pcl_subsym_synth). */
struct SceneOptions
{
  /** \brief Scene name, one of sceneNames (). */
  std::string scene = "facade";
  /** \brief Number of surface samples N before the hole is cut (N ≥ 1). */
  long long num_points = 100000;
  /** \brief Standard deviation of the isotropic Gaussian noise added to each coordinate,
    * as a fraction of the longest side of the scene's bounding box (the paper's 0.2 % is
    * 0.002). \note Berner et al. 2011, Fig. 9. */
  double noise = 0.0;
  /** \brief Fraction in [0, 1) of the points of one instance removed as one contiguous
    * (geodesically grown) patch. */
  double hole = 0.0;
  /** \brief Seed of every random choice (0 ≤ seed ≤ 2^53 so JSON stores it exactly). */
  std::uint64_t seed = 1;
  /** \brief Instance that gets the hole (1..K); 0 = chosen from the seed. */
  int hole_instance = 0;

  /** \brief Largest accepted num_points (memory guard). */
  static constexpr long long kMaxPoints = 50000000;

  /** \return an empty string when the options are valid, else what is wrong
    * (e.g. "unknown scene 'x' (known: facade, keyboard)"). hole_instance is checked
    * against the scene's number of instances. */
  std::string
  check () const;
};

/** \brief The canonical arched window of the facade (see the file comment for the
  * frame and the template coordinates). */
struct WindowShape
{
  double width = 1.5;  ///< w, opening width = 2 × arch radius
  double height = 2.5; ///< h, total opening height, arch included
  double depth = 0.3;  ///< d, recess depth (glass at z = −d)

  /** \return h_s = h − w/2, the height of the straight part. */
  double
  straightHeight () const { return height - 0.5 * width; }
  /** \brief Template coordinates → local position (exact for every template point). */
  Eigen::Vector3d
  templateToLocal (const Eigen::Vector3d& t) const;
  /** \brief Local position → template coordinates (the inverse on the surface). */
  Eigen::Vector3d
  localToTemplate (const Eigen::Vector3d& p) const;
  /** \return the Euclidean distance of a local point to the window surface (reveal and
    * glass), computed analytically. */
  double
  distance (const Eigen::Vector3d& p) const;
};

/** \brief The canonical tapered key cap of the keyboard (see the file comment). */
struct KeyShape
{
  double width = 0.88;  ///< W, footprint width (x)
  double depth = 0.88;  ///< D, footprint depth (y)
  double height = 0.5;  ///< H, cap height (z)
  double taper = 0.06;  ///< t, inset of the top face on every side

  /** \brief Template coordinates → local position. */
  Eigen::Vector3d
  templateToLocal (const Eigen::Vector3d& t) const;
  /** \brief Local position → template coordinates (the inverse on the surface). */
  Eigen::Vector3d
  localToTemplate (const Eigen::Vector3d& p) const;
  /** \return the Euclidean distance of a local point to the cap surface (top and 4 sides,
    * not the footprint), computed analytically. */
  double
  distance (const Eigen::Vector3d& p) const;
};

/** \brief Kinds of instances. */
enum class InstanceKind { Window, Key };

/** \brief One instance of a scene with its ground truth. */
struct Instance
{
  int id = 0;                    ///< 1..K, the `instance` field of the truth
  int group = 0;                 ///< the symmetry group (one per kind; 0 in both scenes)
  InstanceKind kind = InstanceKind::Window;
  std::string class_name;        ///< "window" or "key"
  std::vector<double> latent;    ///< window [w, h]; key [W, H]
  WindowShape window;            ///< the shape when kind == Window
  KeyShape key;                  ///< the shape when kind == Key
  /** \brief Rigid placement local → world: p_world = origin + p_local (axes are the world
    * axes in both scenes). */
  Eigen::Vector3d origin = Eigen::Vector3d::Zero ();
  Eigen::Vector3d bbox_min = Eigen::Vector3d::Zero (); ///< world bounding box of the surface
  Eigen::Vector3d bbox_max = Eigen::Vector3d::Zero ();
  double diagonal = 0.0;         ///< bounding-box diagonal of the instance
  int row = 0;                   ///< facade: floor (0 = ground); keyboard: row (0 = front)
  int column = 0;                ///< facade: column; keyboard: position in the row
  double width_units = 0.0;      ///< keyboard: key width in units (1, 1.25, …); 0 for windows
  std::size_t num_points = 0;    ///< points in the output cloud (after the hole)
  std::size_t num_hole_points = 0; ///< points removed by the hole

  /** \brief Template coordinates → world position on this instance. */
  Eigen::Vector3d
  templateToWorld (const Eigen::Vector3d& t) const;
  /** \brief World position (on the surface) → template coordinates. */
  Eigen::Vector3d
  worldToTemplate (const Eigen::Vector3d& p) const;
  /** \return the analytic distance of a world point to this instance's surface. */
  double
  distanceToSurface (const Eigen::Vector3d& p) const;
  /** \return a JSON description (id, class, group, latent, diagonal, num_points, …). */
  json::Value
  toJson () const;
};

/** \brief A generated scene: the cloud, its per-point truth, the hole, the instances.
  * Plain value type; owns everything it holds. */
struct Scene
{
  SceneOptions options;
  /** \brief Output points (noisy when noise > 0) with the exact normals of the clean
    * surface; curvature = 0. Hole points are not in it. */
  pcl::PointCloud<pcl::PointNormal> cloud;
  /** \brief One row per cloud point, same order: clean position, instance (0 =
    * background), template coordinates (NaN on background). */
  pcl::PointCloud<PointSynthTruth> truth;
  /** \brief The removed hole points (clean positions, truth fields); empty if hole = 0. */
  pcl::PointCloud<PointSynthTruth> hole;
  std::vector<Instance> instances;           ///< instances[i].id == i + 1
  Eigen::Vector3d bbox_min, bbox_max;        ///< analytic bounding box of the whole surface
  double bbox_diagonal = 0.0;
  double longest_side = 0.0;
  double noise_sigma = 0.0;                  ///< absolute std dev = noise × longest_side
  int hole_instance = 0;                     ///< instance with the hole, 0 if none
  Eigen::Vector3d hole_seed = Eigen::Vector3d::Zero (); ///< where the hole was grown from
  std::size_t num_background_points = 0;

  /** \return the PREFIX.json contents (SPEC.md, pcl_subsym_synth):
    * `{ "scene", "description", "options": {points, noise, hole, seed, hole_instance},
    *    "num_points", "num_background_points", "num_hole_points", "bbox_min", "bbox_max",
    *    "bbox_diagonal", "longest_side", "noise_sigma",
    *    "groups": [ { "id": 0, "class", "template", "dimension": 2, "latent_names",
    *                  "num_instances" } ],
    *    "instances": [ { "id", "class", "group", "latent", "diagonal", "num_points",
    *                     "num_hole_points", "transform" (4×4 row-major, local → world),
    *                     "bbox_min", "bbox_max", "shape": {…}, "floor"|"row", "column",
    *                     ["width_units"] } ],
    *    "hole": null | { "instance", "fraction", "num_points", "seed_point" } }` */
  json::Value
  toJson () const;
};

/** \return the names of the scenes: {"facade", "keyboard"}. */
std::vector<std::string>
sceneNames ();

/** \return a one-line description of a scene, empty for unknown names. */
std::string
sceneDescription (const std::string& name);

/** \return the number of instances a scene has (15 facade, 62 keyboard), 0 if unknown. */
int
sceneInstanceCount (const std::string& name);

/** \brief Generate a scene. A pure function of its options (no global state), so calls
  * from several threads are safe.
  * \param[in] options scene name, N, noise, hole, seed
  * \return the scene with its truth
  * \throws std::invalid_argument when options.check () fails. */
Scene
generateScene (const SceneOptions& options);

} // namespace synth
} // namespace pcl_subsym
