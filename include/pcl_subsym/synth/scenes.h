/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Synthetic scenes with ground truth (the library side of pcl_subsym_synth): surfaces
 * whose repeated parts vary non-rigidly in a known two-dimensional shape space, sampled
 * with exact normals, with per-point instance labels and template coordinates, optional
 * Gaussian noise and an optional hole in one instance.
 *
 * Five scenes (the crease graphs of their instances differ: one closed loop with an arch,
 * a tapered box, a loop with interior T and X junctions, a bevelled rhombus on a sphere;
 * the fifth is the first one repeated along a street, for tiling):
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
 *  - "mullions": a 16 × 8 wall (front face z = 0, x ∈ [0, 16], y ∈ [0.5, 8]) on a plinth
 *    (y ∈ [0, 0.5], standing out 0.12, with its top and end faces), with 2 floors × 5
 *    columns of recessed RECTANGULAR windows (instances 1..10, floor-major from the bottom
 *    left; sills at y = 1.1 and 4.6, columns at x = 1.6 + 3.2 c), each divided by a cross
 *    of raised bars: a vertical mullion on the window's axis and a horizontal transom at
 *    0.62 of the opening height, both b = 0.16 wide, standing e = 0.14 out of the glass
 *    (the glass is at z = −d, d = 0.32); and one raised sign panel (3 × 0.5, 0.1 out, at
 *    x ∈ [6.5, 9.5], y ∈ [3.8, 4.3]). Wall, plinth and sign are background. Latent per
 *    window: [w, h], w ∈ [1.2, 1.7] (opening width), h ∈ [1.8, 2.5] (opening height);
 *    bar width, bar depth, recess depth and the transom fraction are the same for all,
 *    so the bars do NOT scale with the window. The crease graph of a window has four T
 *    junctions (bars meeting the reveal) and an X junction (the bars crossing).
 *
 *  - "ornaments": an apse against a 13 × 8.5 wall (z = 0, x ∈ [−6.5, 6.5], y ∈ [0, 8.5]):
 *    a half-cylinder drum of radius R = 4 about the y axis (y ∈ [0, 3.25]), a cornice
 *    band (radius 4.15, y ∈ [3.25, 3.5], with its top and bottom faces) and a semi-dome
 *    (the quarter sphere of radius R centred at C = (0, 3.5, 0), z ≥ 0, y ≥ 3.5). On the
 *    semi-dome sit 11 raised rhombus tiles with bevelled sides (instances 1..11: 5 on the
 *    ring at latitude 14°, longitudes −72°, −36°, 0°, 36°, 72°; 4 at latitude 40°,
 *    longitudes ±22.5°, ±67.5°; 2 at latitude 66°, longitudes ±45°; ring by ring from
 *    the bottom, left to right; longitude 0 faces +z), each turned in the dome's tangent
 *    plane by its own angle ρ ∈ [0, π) drawn from the seed (rotated copies). Wall, drum,
 *    band and dome are background. Latent per tile: [a, b], the footprint's
 *    half-diagonals along the tile's own x and y axes, a ∈ [0.5, 0.8], b ∈ [0.32, 0.5];
 *    relief H = 0.14 and bevel t = 0.12 are the same for all. The tiles are BENT with the
 *    dome exactly (see SphereBend), and since every rotation about a dome normal and
 *    every move along the sphere is a symmetry of the sphere, tiles with equal latents are
 *    rigid copies whatever their place and turn.
 *
 *  - "street": 12 facades of the "facade" scene side by side along +x with no gap (a
 *    264 × 13 front, z = 0, x ∈ [0, 264], y up): facade k (k = 0..11, from x = 0) is the
 *    facade generated from its own seed s_k = splitmix64 (latent stream of the seed + k),
 *    translated by (22 k, 0, 0). So every facade has its 15 arched windows, its door and
 *    its cornice, and each draws its windows' latents [w, h] from s_k: they vary along the
 *    whole street. The cornices run on into each other: only the street's two ends
 *    (x = 0 and x = 264) have end caps. Instances 1..180, facade by facade, each in the
 *    facade's floor-major order (instance 15 k + 5 f + c + 1 is window (f, c) of facade
 *    k; its "column" is the street's column 5 k + c, its "facade" k). All windows are one
 *    group with the facade's window template and latent [w, h].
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
 *  - Mullion window, in the window frame above (origin = bottom centre of the opening on
 *    the wall plane, x right, y up, z out of the wall). Each axis is mapped piecewise
 *    affinely so that the bars land on fixed template bands whatever (w, h):
 *        tu: x = −w/2, −b/2, b/2, w/2        ↦ −½, −β_u, β_u, ½        (β_u = 0.055)
 *        tv: y = 0, φh − b/2, φh + b/2, h    ↦ 0, φ − β_v, φ + β_v, 1  (φ = 0.62, β_v = 0.04)
 *        tw = −z / d                          (0 at the wall, 1 on the glass, 1 − e/d on
 *                                              the bars' front faces)
 *    linear between the listed values. The instance surface is the reveal (the opening's
 *    four sides × z ∈ [−d, 0], minus where the bars abut it), the four glass panes, the
 *    bars' front faces and their eight side faces.
 *
 *  - Ornament tile, in its flat local frame (origin = footprint centre, x and y the tile's
 *    own axes in the tangent plane, z the height above the dome). With the inradius
 *    r = ab / √(a² + b²) of the footprint rhombus |x|/a + |y|/b ≤ 1 and the height
 *    fraction s, the cross-section at height sH is the rhombus of half-diagonals
 *    a·k(s), b·k(s), k(s) = 1 − s·t/r (every edge inset by s·t: a frustum, NOT a scaled
 *    copy for different (a, b)):
 *        tw = z / H,  tu = x / (2 a k(tw)),  tv = y / (2 b k(tw))
 *    Top face: tw = 1, |tu| + |tv| ≤ ½; bevels: |tu| + |tv| = ½. The world position is the
 *    bent local position (SphereBend::localToWorld), so the map is exact on the dome.
 *
 * Sampling (SceneOptions::sampling), N points before the hole in every case:
 *  - "random" (default): N i.i.d. points uniform by area over the whole surface (each
 *    point picks its piece with probability proportional to the piece's exact area, then
 *    a uniform position in the piece's area-preserving parameterisation; the bent tiles'
 *    pieces, whose parameterisation is not area-preserving, by rejection with the exact
 *    area element). Clumps and gaps as a scanner's points have them.
 *  - "grid": every piece gets points in proportion to its exact area (largest remainder),
 *    placed on a half-jittered grid of its parameterisation (blue-noise-like; on the bent
 *    tiles thinned by the area element, which varies by a few per cent).
 *  - "scanline": a terrestrial laser station in front of the scene (ScanStation): rays
 *    on a regular grid of azimuth φ (columns) and elevation θ (rows) with one angular
 *    step δ in both, each ray jittered by at most ±0.1 δ in each angle, each keeping the
 *    FIRST surface it meets. So density falls with range and with obliquity
 *    (∝ cos(incidence) / (range² cos θ)), shadowed parts get no points (a window reveal
 *    facing away from the station, the plate behind a key, the tops of sills above the
 *    station, the backs of the tiles) and no point faces away from the station. δ is
 *    chosen so that the grid gives at least N hits; exactly N of them are kept, a random
 *    subset in scan order (rows from the lowest elevation up, each row by increasing
 *    azimuth). Stations (up is the world axis that is "up" in the scene):
 *        facade    (9.9, 1.6, 27.5), up +y: on the ground 1.25 wall widths in front,
 *                  left of the centre, 1.6 above the ground;
 *        keyboard  (7.1, −12, 8.5), up +z: above and in front of the plate, looking down
 *                  at ≈ 30° onto its centre;
 *        mullions  (7.2, 1.6, 20), up +y: 1.25 wall widths in front;
 *        ornaments (1.2, 1.6, 20), up +y: 1.25 wall widths in front of the wall, 16 in
 *                  front of the apse;
 *        street    (132, 1.6, 150), up +y: in front of the street's middle, far enough
 *                  that it sees the whole street (±41° of azimuth; the end facades at
 *                  ≈ 200, obliquely).
 *    Rays are cast exactly against a fine triangle tessellation of every piece in its
 *    parameterisation (a bounding volume hierarchy); the hit's parameters, found by
 *    barycentric interpolation and checked against the piece's exact domain, are moved
 *    onto the exact surface along the ray on curved pieces (Newton; planar pieces are
 *    exact already) and evaluated there: the sample's position, normal, instance and
 *    template coordinates are exact and it lies on its ray. (Which surface a ray meets
 *    first is decided on the tessellation, whose chords stay within 3e-4 of the curved
 *    pieces: a ray grazing a curved silhouette closer than that may be misjudged; a ray
 *    that slips through a crack where two pieces meet and reaches a surface from behind
 *    returns nothing.)
 * The geometry and the latent parameters depend on the seed only, never on N; the
 * sampling, the noise and the hole draw from separate streams of the seed, so the same
 * seed with and without noise gives the same clean points.
 *
 * Point order (random and grid): piece by piece (facade: wall, then each window's reveal
 * and glass, door, cornice; street: facade by facade from x = 0, each in that order;
 * keyboard: plate, plate sides, then each key's top and sides; mullions: wall, plinth,
 * sign, then each window's faces; ornaments: wall, drum, band, dome, then each tile's
 * top and bevels), not shuffled. Scanline: scan order.
 *
 * Determinism: std::mt19937_64 (bit-exact by the standard) with our own uniform and
 * Box–Muller transforms; same options → same points, bit for bit.
 */
#pragma once

#include <pcl_subsym/error.h>
#include <pcl_subsym/point_types.h>

#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <Eigen/Core>

#include <nlohmann/json_fwd.hpp>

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
  /** \brief How the surface is sampled: "random" (default: i.i.d. uniform by area, the
    * way a scanner's points fall far more closely than a grid), "grid" (a half-jittered
    * grid in each piece's area-preserving parameterisation: blue-noise-like) or
    * "scanline" (a terrestrial laser station in front of the scene: rows of constant
    * elevation angle, density falling with range, shadowed parts missing). */
  std::string sampling = "random";

  /** \brief Largest accepted num_points (memory guard). */
  static constexpr long long kMaxPoints = 50000000;

  /** \return an empty string when the options are valid, else what is wrong
    * (e.g. "unknown scene 'x' (known: facade, keyboard, mullions, ornaments, street)").
    * hole_instance is checked against the scene's number of instances (180 on the street). */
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
  straightHeight () const
  {
    return height - 0.5 * width;
  }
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
  double width = 0.88; ///< W, footprint width (x)
  double depth = 0.88; ///< D, footprint depth (y)
  double height = 0.5; ///< H, cap height (z)
  double taper = 0.06; ///< t, inset of the top face on every side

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

/** \brief The canonical rectangular window with a cross of bars of the "mullions" scene
  * (see the file comment for the frame and the template coordinates). */
struct MullionShape
{
  double width = 1.45;     ///< w, opening width
  double height = 2.1;     ///< h, opening height
  double depth = 0.32;     ///< d, recess depth (glass at z = −d)
  double bar_width = 0.16; ///< b, width of the mullion and of the transom
  double bar_depth = 0.14; ///< e, how far the bars stand out of the glass (front at z = e − d)
  double transom = 0.62;   ///< φ, height of the transom's axis as a fraction of h
  /** \brief β_u: the mullion covers |tu| ≤ β_u in template coordinates. */
  static constexpr double kBarU = 0.055;
  /** \brief β_v: the transom covers |tv − φ| ≤ β_v in template coordinates. */
  static constexpr double kBarV = 0.04;

  /** \brief Template coordinates → local position (exact for every template point). */
  Eigen::Vector3d
  templateToLocal (const Eigen::Vector3d& t) const;
  /** \brief Local position → template coordinates (the inverse, everywhere). */
  Eigen::Vector3d
  localToTemplate (const Eigen::Vector3d& p) const;
  /** \return the Euclidean distance of a local point to the window surface (reveal, glass,
    * bars), computed analytically (the surface is 27 rectangles). */
  double
  distance (const Eigen::Vector3d& p) const;
};

/** \brief The canonical bevelled rhombus tile of the "ornaments" scene, in its flat local
  * frame (see the file comment). */
struct OrnamentShape
{
  double a = 0.65;      ///< half-diagonal of the footprint along the tile's x axis
  double b = 0.42;      ///< half-diagonal of the footprint along the tile's y axis
  double relief = 0.14; ///< H, height of the top face above the dome
  double bevel = 0.12;  ///< t, inset of the top face's edges (perpendicular to them)

  /** \return r = ab / √(a² + b²), the inradius of the footprint rhombus. */
  double
  inradius () const;
  /** \brief Template coordinates → flat local position. */
  Eigen::Vector3d
  templateToLocal (const Eigen::Vector3d& t) const;
  /** \brief Flat local position → template coordinates (the inverse, for z < H·r/t). */
  Eigen::Vector3d
  localToTemplate (const Eigen::Vector3d& p) const;
};

/** \brief The exact bending of a tile's flat local frame onto a sphere (the ornaments'
  * dome): the local point (x, y, z) goes to
  *     p = C + (R + z) · Q · (x, y, R) / |(x, y, R)|,
  * the central (gnomonic) projection of the tangent plane onto the sphere, lifted by z
  * along the sphere's normal. Q's columns are the tile's x and y axes and the sphere's
  * outward normal at the tile centre (a rotation). The map commutes with every rotation
  * about that normal, so the bent shape of a tile does not depend on its turn ρ, and
  * straight lines of the tangent plane go to great circles. */
struct SphereBend
{
  Eigen::Vector3d centre = Eigen::Vector3d::Zero ();    ///< C, the sphere's centre
  double radius = 1.0;                                  ///< R
  Eigen::Matrix3d frame = Eigen::Matrix3d::Identity (); ///< Q (tile x, tile y, normal)

  /** \brief Flat local position → world position. */
  Eigen::Vector3d
  localToWorld (const Eigen::Vector3d& l) const;
  /** \brief World position → flat local position (the inverse, on the tile's half of
    * the sphere's surroundings; NaN on the other half). */
  Eigen::Vector3d
  worldToLocal (const Eigen::Vector3d& p) const;
  /** \return d world / d local at a local position (3 × 3). */
  Eigen::Matrix3d
  jacobian (const Eigen::Vector3d& l) const;
};

/** \brief Kinds of instances. */
enum class InstanceKind { Window, Key, MullionWindow, Ornament };

/** \brief One instance of a scene with its ground truth. */
struct Instance
{
  int id = 0;    ///< 1..K, the `instance` field of the truth
  int group = 0; ///< the symmetry group (one per kind; 0 in every scene)
  InstanceKind kind = InstanceKind::Window;
  std::string class_name;     ///< "window", "key", "mullion_window" or "ornament"
  std::vector<double> latent; ///< window [w, h]; key [W, H]; mullion window [w, h]; ornament [a, b]
  WindowShape window;         ///< the shape when kind == Window
  KeyShape key;               ///< the shape when kind == Key
  MullionShape mullion;       ///< the shape when kind == MullionWindow
  OrnamentShape ornament;     ///< the shape when kind == Ornament
  SphereBend bend;            ///< the placement when kind == Ornament
  /** \brief Placement local → world. Window, Key, MullionWindow: p_world = origin +
    * p_local (the local axes are the world axes). Ornament: p_world =
    * bend.localToWorld (p_local), and origin = C + R·n is the footprint centre on the dome. */
  Eigen::Vector3d origin = Eigen::Vector3d::Zero ();
  /** \brief The local axes in world coordinates (identity but for ornaments, whose axes
    * are bend.frame: the tangent frame at the tile centre, the rigid part of the bend). */
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity ();
  Eigen::Vector3d bbox_min = Eigen::Vector3d::Zero (); ///< world bounding box of the surface
  Eigen::Vector3d bbox_max = Eigen::Vector3d::Zero ();
  double diagonal = 0.0; ///< bounding-box diagonal of the instance
  int row =
      0; ///< facade, mullions, street: floor (0 = ground); keyboard: row (0 = front); ornaments: ring (0 = lowest)
  int column =
      0; ///< facade, mullions: column; street: the street's column 5 k + c; keyboard, ornaments: position in the row / ring
  int facade = -1;            ///< street: the facade k (0..11 from x = 0) the window is on; −1 in the other scenes
  double width_units = 0.0;   ///< keyboard: key width in units (1, 1.25, …); 0 otherwise
  double turn = 0.0;          ///< ornaments: the tile's turn ρ in the tangent plane (radians)
  double latitude = 0.0;      ///< ornaments: latitude of the tile centre on the dome (radians)
  double longitude = 0.0;     ///< ornaments: longitude of the tile centre (radians, 0 faces +z)
  std::size_t num_points = 0; ///< points in the output cloud (after the hole)
  std::size_t num_hole_points = 0; ///< points removed by the hole

  /** \brief Template coordinates → world position on this instance. */
  Eigen::Vector3d
  templateToWorld (const Eigen::Vector3d& t) const;
  /** \brief World position (on the surface) → template coordinates. */
  Eigen::Vector3d
  worldToTemplate (const Eigen::Vector3d& p) const;
  /** \return the distance of a world point to this instance's surface: analytic for
    * windows, keys and mullion windows; for ornaments the exact minimum over the five
    * bent faces, each a smooth convex problem solved to machine precision (Gauss–Newton
    * inside the face, golden section along its edges). */
  double
  distanceToSurface (const Eigen::Vector3d& p) const;
  /** \return a JSON description (id, class, group, latent, diagonal, num_points, …). */
  nlohmann::ordered_json
  toJson () const;
};

/** \brief The terrestrial laser station of a "scanline" sampling. A ray of column i and
  * row j leaves `position` in the direction
  *     cos θ (cos φ · forward + sin φ · right) + sin θ · up,
  *     φ = azimuth0 + i·step + ε_ij,  θ = elevation0 + j·step + η_ij,  |ε|, |η| ≤ jitter·step,
  * with forward the horizontal direction to the centre of the scene's bounding box and
  * right = forward × up. */
struct ScanStation
{
  Eigen::Vector3d position = Eigen::Vector3d::Zero ();
  Eigen::Vector3d up = Eigen::Vector3d::UnitY ();
  Eigen::Vector3d forward = -Eigen::Vector3d::UnitZ ();
  Eigen::Vector3d right = Eigen::Vector3d::UnitX ();
  double step = 0.0;        ///< δ, the angular step of rows and columns (radians)
  double azimuth0 = 0.0;    ///< φ of column 0 (radians)
  double elevation0 = 0.0;  ///< θ of row 0 (radians)
  double jitter = 0.0;      ///< largest angular jitter as a fraction of the step
  long long columns = 0;    ///< rays per row
  long long rows = 0;       ///< rows
  std::size_t num_hits = 0; ///< rays that hit the scene (≥ N; N of them are kept)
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
  std::vector<Instance> instances;    ///< instances[i].id == i + 1
  Eigen::Vector3d bbox_min, bbox_max; ///< analytic bounding box of the whole surface
  double bbox_diagonal = 0.0;
  double longest_side = 0.0;
  double noise_sigma = 0.0;                             ///< absolute std dev = noise × longest_side
  int hole_instance = 0;                                ///< instance with the hole, 0 if none
  Eigen::Vector3d hole_seed = Eigen::Vector3d::Zero (); ///< where the hole was grown from
  std::size_t num_background_points = 0;
  /** \brief The station, when options.sampling == "scanline" (else default values). */
  ScanStation scanner;

  /** \return the PREFIX.json contents (pcl_subsym_synth's truth file, see the README):
    * `{ "scene", "description", "options": {points, noise, hole, seed, hole_instance},
    *    "num_points", "num_background_points", "num_hole_points", "bbox_min", "bbox_max",
    *    "bbox_diagonal", "longest_side", "noise_sigma",
    *    "groups": [ { "id": 0, "class", "template", "dimension": 2, "latent_names",
    *                  "num_instances" } ],
    *    "instances": [ { "id", "class", "group", "latent", "diagonal", "num_points",
    *                     "num_hole_points", "transform" (4×4 row-major, local → world),
    *                     "bbox_min", "bbox_max", "shape": {…}, "floor"|"row", "column",
    *                     ["width_units"], ["facade"] } ],
    *    "hole": null | { "instance", "fraction", "num_points", "seed_point" },
    *    ["scanner": { "position", "up", "forward", "right", "step", "azimuth0", "elevation0",
    *                  "jitter", "columns", "rows", "num_hits" }] }`
    * (options also hold "sampling"; "scanner" only with the scanline sampling; ornaments'
    * instances add "ring", "column", "turn", "latitude", "longitude" and their transform
    * is the tangent frame at the tile centre, the rigid part of the bend; street instances
    * add "facade", the facade k they are on). */
  nlohmann::ordered_json
  toJson () const;
};

/** \return the names of the samplings: {"random", "grid", "scanline"}. */
std::vector<std::string>
samplingNames ();

/** \return the names of the scenes: {"facade", "keyboard", "mullions", "ornaments", "street"}. */
std::vector<std::string>
sceneNames ();

/** \return a one-line description of a scene, empty for unknown names. */
std::string
sceneDescription (const std::string& name);

/** \return the number of instances a scene has (15 facade, 62 keyboard, 10 mullions,
  * 11 ornaments, 180 street), 0 if unknown. */
int
sceneInstanceCount (const std::string& name);

/** \brief Generate a scene. A pure function of its options (no global state), so calls
  * from several threads are safe.
  * \param[in] options scene name, N, noise, hole, seed, sampling
  * \return the scene with its truth
  * \throws ParameterError when options.check () fails (what () is its message); StageError
  * when the scene cannot be sampled as asked (the scan grid cannot reach the number of
  * points). */
Scene
generateScene (const SceneOptions& options);

} // namespace synth
} // namespace pcl_subsym
