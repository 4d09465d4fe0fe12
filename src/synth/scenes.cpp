/*
 * pcl_subsym — synthetic scenes with ground truth (see include/pcl_subsym/synth/scenes.h).
 */
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/synth/random.h>
#include <pcl_subsym/synth/scenes.h>
#include <pcl_subsym/error.h>
#include <pcl_subsym/io/json_util.h>

#include <pcl/kdtree/kdtree_flann.h>

#include <nlohmann/json.hpp>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <queue>
#include <random>
#include <sstream>
#include <utility>

namespace pcl_subsym
{
namespace synth
{

using nlohmann::ordered_json;

namespace
{

constexpr double kPi = M_PI;
const double kNaN = std::numeric_limits<double>::quiet_NaN ();

/** Width of the jitter window as a fraction of a grid cell (1 = fully stratified, 0 =
  * regular grid). 0.5 breaks the lattice yet keeps neighbours of one piece at least half
  * a cell apart (a Poisson-disc-like minimum distance): nearest-neighbour spacing CV
  * ≈ 0.19 (facade) / 0.24 (keyboard, many small faces and seams) against 0.34 / 0.35 with
  * full jitter and ≈ 0.52 for uniform random samples. */
constexpr double kJitter = 0.5;

// Streams of one seed: every random choice draws from its own stream, so that the
// geometry does not depend on N, and the sampling not on the noise or the hole.
enum Stream : std::uint64_t { kLatentStream = 1, kSamplingStream = 2, kNoiseStream = 3, kHoleStream = 4 };

/** Scanline: largest angular jitter of a ray, as a fraction of the angular step. */
constexpr double kScanJitter = 0.1;
/** Scanline: the grid aims at this many times N hits (then N are kept). */
constexpr double kScanOversample = 1.03;
/** Largest angle of an arc's chords in the ray-casting tessellation (chord error
  * r (1 − cos (θ/2)) ≤ 3e-5 r). */
constexpr double kChordAngle = M_PI / 128.0;

std::uint64_t
splitmix64 (std::uint64_t x)
{
  x += 0x9E3779B97F4A7C15ULL;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ULL;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBULL;
  return x ^ (x >> 31);
}

std::uint64_t
streamSeed (std::uint64_t seed, Stream stream)
{
  return splitmix64 (splitmix64 (seed) ^ (0xD1B54A32D192ED03ULL * static_cast<std::uint64_t> (stream)));
}

// ------------------------------------------------------------------ geometry helpers

/** Distance of q to the segment [a, b], in 2D or 3D. */
template <int Dim>
double
segmentDistance (const Eigen::Matrix<double, Dim, 1>& q, const Eigen::Matrix<double, Dim, 1>& a,
                 const Eigen::Matrix<double, Dim, 1>& b)
{
  const Eigen::Matrix<double, Dim, 1> ab = b - a;
  const double len2 = ab.squaredNorm ();
  const double f = len2 > 0.0 ? std::clamp ((q - a).dot (ab) / len2, 0.0, 1.0) : 0.0;
  return (q - (a + f * ab)).norm ();
}

/** Distance of q to a planar convex polygon (vertices in order). */
double
convexPolygonDistance (const Eigen::Vector3d& q, const std::vector<Eigen::Vector3d>& v)
{
  Eigen::Vector3d n = Eigen::Vector3d::Zero (); // Newell normal: consistent with the order
  for (std::size_t i = 0; i < v.size (); ++i)
    n += v[i].cross (v[(i + 1) % v.size ()]);
  n.normalize ();
  bool inside = true;
  for (std::size_t i = 0; i < v.size () && inside; ++i)
    if ((v[(i + 1) % v.size ()] - v[i]).cross (q - v[i]).dot (n) < 0.0)
      inside = false;
  if (inside)
    return std::abs ((q - v[0]).dot (n));
  double d = std::numeric_limits<double>::infinity ();
  for (std::size_t i = 0; i < v.size (); ++i)
    d = std::min (d, segmentDistance<3> (q, v[i], v[(i + 1) % v.size ()]));
  return d;
}

/** A planar curve of line segments and circular arcs, parameterised by arc length. */
class Path2D
{
public:
  void
  line (const Eigen::Vector2d& a, const Eigen::Vector2d& b)
  {
    Segment s;
    s.a = a;
    s.b = b;
    s.length = (b - a).norm ();
    add (s);
  }

  /** Arc of centre c and radius r from angle th0 to th1 (either direction). */
  void
  arc (const Eigen::Vector2d& c, double r, double th0, double th1)
  {
    Segment s;
    s.is_arc = true;
    s.c = c;
    s.r = r;
    s.th0 = th0;
    s.th1 = th1;
    s.length = r * std::abs (th1 - th0);
    add (s);
  }

  double
  length () const
  {
    return length_;
  }

  /** Arc lengths of the segment ends, arcs cut into chords of at most max_angle: the
    * knots of a tessellation that follows the path. */
  std::vector<double>
  knots (double max_angle) const
  {
    std::vector<double> k{0.0};
    for (std::size_t i = 0; i < segments_.size (); ++i) {
      const Segment& g = segments_[i];
      const int m = g.is_arc ? std::max (1, static_cast<int> (std::ceil (std::abs (g.th1 - g.th0) / max_angle))) : 1;
      for (int j = 1; j <= m; ++j) {
        const double s = j == m ? start_[i] + g.length : start_[i] + g.length * j / m;
        if (s > k.back ())
          k.push_back (s);
      }
    }
    k.back () = length_;
    return k;
  }

  /** Position and unit tangent at arc length s ∈ [0, length]. */
  void
  eval (double s, Eigen::Vector2d& p, Eigen::Vector2d& tangent) const
  {
    std::size_t k = static_cast<std::size_t> (std::upper_bound (start_.begin (), start_.end (), s) - start_.begin ());
    k = k == 0 ? 0 : k - 1;
    const Segment& g = segments_[k];
    const double f = g.length > 0.0 ? std::clamp ((s - start_[k]) / g.length, 0.0, 1.0) : 0.0;
    if (!g.is_arc) {
      p = g.a + f * (g.b - g.a);
      tangent = (g.b - g.a) / g.length;
    }
    else {
      const double th = g.th0 + f * (g.th1 - g.th0);
      const double dir = g.th1 >= g.th0 ? 1.0 : -1.0;
      p = g.c + g.r * Eigen::Vector2d (std::cos (th), std::sin (th));
      tangent = dir * Eigen::Vector2d (-std::sin (th), std::cos (th));
    }
  }

private:
  struct Segment
  {
    bool is_arc = false;
    Eigen::Vector2d a = Eigen::Vector2d::Zero (), b = Eigen::Vector2d::Zero (), c = Eigen::Vector2d::Zero ();
    double r = 0.0, th0 = 0.0, th1 = 0.0, length = 0.0;
  };

  void
  add (const Segment& s)
  {
    start_.push_back (length_);
    segments_.push_back (s);
    length_ += s.length;
  }

  std::vector<Segment> segments_;
  std::vector<double> start_;
  double length_ = 0.0;
};

// ------------------------------------------------------------------ surface pieces

/** A clean surface sample: position, unit normal, instance and template coordinates. */
struct Sample
{
  Eigen::Vector3d p, n, t;
  int instance = 0;
};

/** A piece of surface with an area-preserving parameterisation over [0, U] × [0, V]
  * (restricted by `inside`): a uniform density in (u, v) is uniform on the surface.
  * Pieces whose parameterisation is not area-preserving (the bent tiles) give their
  * area element in `density` instead, and are sampled by rejection. */
struct Patch
{
  double U = 0.0, V = 0.0;
  double area = 0.0; // exact surface area of the domain
  int instance = 0;
  std::function<bool (double, double)> inside; // empty: the whole rectangle
  std::function<void (double, double, Sample&)> eval;
  /** Empty: area-preserving. Else the area element (surface area per (u, v) area),
    * at most density_max. */
  std::function<double (double, double)> density;
  double density_max = 1.0;
  /** Tessellation lines in u and v for ray casting; empty: {0, U} and {0, V} (eval is
    * affine in (u, v), as on every planar piece). Curved pieces list lines close enough
    * that the chords stay within 1e-4 of the surface. */
  std::vector<double> u_knots, v_knots;
};

using TemplateFn2 = std::function<Eigen::Vector3d (double, double)>;

Patch
makePlanar (const Eigen::Vector3d& o, const Eigen::Vector3d& e1, const Eigen::Vector3d& e2, const Eigen::Vector3d& n,
            double U, double V, double area, int instance, std::function<bool (double, double)> inside,
            TemplateFn2 tmpl)
{
  Patch p;
  p.U = U;
  p.V = V;
  p.area = area;
  p.instance = instance;
  p.inside = std::move (inside);
  p.eval = [o, e1, e2, n, instance, tmpl] (double u, double v, Sample& s) {
    s.p = o + u * e1 + v * e2;
    s.n = n;
    s.instance = instance;
    s.t = tmpl ? tmpl (u, v) : Eigen::Vector3d (kNaN, kNaN, kNaN);
  };
  return p;
}

/** The 2D path (in the plane spanned by A, B at o) extruded along E over [0, len]. The
  * normal is the path's left (or right) normal. tmpl gets the 2D path point and the
  * extrusion coordinate. */
Patch
makeExtrusion (const Path2D& path, bool left_normal, const Eigen::Vector3d& o, const Eigen::Vector3d& A,
               const Eigen::Vector3d& B, const Eigen::Vector3d& E, double len, int instance,
               std::function<Eigen::Vector3d (const Eigen::Vector2d&, double)> tmpl)
{
  Patch p;
  p.U = path.length ();
  p.V = len;
  p.area = p.U * p.V;
  p.instance = instance;
  p.u_knots = path.knots (kChordAngle);
  p.eval = [path, left_normal, o, A, B, E, instance, tmpl] (double u, double v, Sample& s) {
    Eigen::Vector2d q, tan;
    path.eval (u, q, tan);
    const Eigen::Vector2d n2 =
        left_normal ? Eigen::Vector2d (-tan.y (), tan.x ()) : Eigen::Vector2d (tan.y (), -tan.x ());
    s.p = o + q.x () * A + q.y () * B + v * E;
    s.n = (n2.x () * A + n2.y () * B).normalized ();
    s.instance = instance;
    s.t = tmpl ? tmpl (q, v) : Eigen::Vector3d (kNaN, kNaN, kNaN);
  };
  return p;
}

/** The half-jittered grid of step h over a patch's (u, v) rectangle (a random offset,
  * then one jittered point per cell), keeping the points `accept` takes. */
template <typename Accept>
void
jitteredGrid (const Patch& patch, double h, Random& rng, const Accept& accept, std::vector<Eigen::Vector2d>& uv)
{
  const double ox = rng.uniform () * h, oy = rng.uniform () * h;
  const long long nx = static_cast<long long> (std::ceil ((patch.U + ox) / h));
  const long long ny = static_cast<long long> (std::ceil ((patch.V + oy) / h));
  for (long long j = 0; j < ny; ++j)
    for (long long i = 0; i < nx; ++i) {
      const double u = (static_cast<double> (i) + 0.5 + kJitter * (rng.uniform () - 0.5)) * h - ox;
      const double v = (static_cast<double> (j) + 0.5 + kJitter * (rng.uniform () - 0.5)) * h - oy;
      if (accept (u, v))
        uv.emplace_back (u, v);
    }
}

/** Tops uv up to n with uniform samples of the (u, v) rectangle that `accept` takes, then
  * evaluates every (u, v) of the patch into out. */
template <typename Accept>
void
topUpAndEvaluate (const Patch& patch, std::size_t n, Random& rng, const Accept& accept,
                  std::vector<Eigen::Vector2d>& uv, std::vector<Sample>& out)
{
  std::size_t attempts = 0;
  while (uv.size () < n) {
    const double u = rng.uniform () * patch.U, v = rng.uniform () * patch.V;
    if (accept (u, v))
      uv.emplace_back (u, v);
    else if (++attempts > 1000000 + 1000 * n)
      throw StageError ("synth: cannot sample a surface piece (empty domain)");
  }
  for (const auto& q : uv) {
    Sample s;
    patch.eval (q.x (), q.y (), s);
    out.push_back (s);
  }
}

/** Exactly n samples on a patch: a jittered grid of cell area = area / n in the (u, v)
  * rectangle, clipped to the domain, then topped up or thinned at random to n. */
void
samplePatch (const Patch& patch, std::size_t n, Random& rng, std::vector<Sample>& out)
{
  if (n == 0)
    return;
  const auto accept = [&] (double u, double v) {
    return u >= 0.0 && u <= patch.U && v >= 0.0 && v <= patch.V && (!patch.inside || patch.inside (u, v));
  };
  std::vector<Eigen::Vector2d> uv;
  uv.reserve (n + n / 8 + 16);
  jitteredGrid (patch, std::sqrt (patch.area / static_cast<double> (n)), rng, accept, uv);
  if (uv.size () > n) { // thin: drop a random subset, keep the grid order of the rest
    const std::size_t excess = uv.size () - n;
    std::vector<std::size_t> idx (uv.size ());
    std::iota (idx.begin (), idx.end (), std::size_t (0));
    std::vector<char> drop (uv.size (), 0);
    for (std::size_t i = 0; i < excess; ++i) {
      std::swap (idx[i], idx[i + rng.index (idx.size () - i)]);
      drop[idx[i]] = 1;
    }
    std::size_t k = 0;
    for (std::size_t i = 0; i < uv.size (); ++i)
      if (!drop[i])
        uv[k++] = uv[i];
    uv.resize (k);
  }
  topUpAndEvaluate (patch, n, rng, accept, uv, out);
}

/** Exactly n i.i.d. uniform samples of a patch: rejection from its (u, v) rectangle,
  * against `inside` and, for weighted pieces (Patch::density), with probability
  * density / density_max, so that the points are uniform on the surface. Unweighted
  * pieces draw no third number, so their samples do not depend on the weighting code. */
void
samplePatchRandom (const Patch& patch, std::size_t n, Random& rng, std::vector<Sample>& out)
{
  std::size_t attempts = 0, made = 0;
  while (made < n) {
    const double u = rng.uniform () * patch.U, v = rng.uniform () * patch.V;
    const bool in = !patch.inside || patch.inside (u, v);
    if (!in || (patch.density && rng.uniform () * patch.density_max >= patch.density (u, v))) {
      if (++attempts > 1000000 + 1000 * n)
        throw StageError ("synth: cannot sample a surface piece (empty domain)");
      continue;
    }
    Sample s;
    patch.eval (u, v, s);
    out.push_back (s);
    ++made;
  }
}

/** Weighted pieces, grid: samplePatch's half-jittered grid, dense enough that thinning
  * each grid point with probability density / density_max leaves n on average, then
  * thinned or topped up (by weighted rejection) to exactly n. */
void
samplePatchGridWeighted (const Patch& patch, std::size_t n, Random& rng, std::vector<Sample>& out)
{
  if (n == 0)
    return;
  const auto accept = [&] (double u, double v) {
    return u >= 0.0 && u <= patch.U && v >= 0.0 && v <= patch.V && (!patch.inside || patch.inside (u, v)) &&
           rng.uniform () * patch.density_max < patch.density (u, v);
  };
  std::vector<Eigen::Vector2d> uv;
  jitteredGrid (patch, std::sqrt (patch.area / (static_cast<double> (n) * patch.density_max)), rng, accept, uv);
  while (uv.size () > n) // thin: drop random points, keep the grid order of the rest
    uv.erase (uv.begin () + static_cast<std::ptrdiff_t> (rng.index (uv.size ())));
  topUpAndEvaluate (patch, n, rng, accept, uv, out);
}

// ------------------------------------------------------------------ scene geometry

struct Geometry
{
  std::vector<Instance> instances;
  std::vector<Patch> patches;
  Eigen::Vector3d bbox_min, bbox_max;
  Eigen::Vector3d station = Eigen::Vector3d::Zero (); // the scanline station
  Eigen::Vector3d up = Eigen::Vector3d::UnitY ();     // the scene's up direction
};

const Eigen::Vector3d kX (1.0, 0.0, 0.0), kY (0.0, 1.0, 0.0), kZ (0.0, 0.0, 1.0);

void
finishInstance (Instance& inst)
{
  inst.diagonal = (inst.bbox_max - inst.bbox_min).norm ();
}

// Facade layout (units: metres, say).
constexpr double kWallWidth = 22.0;
constexpr double kWallTop = 12.2;   // the front face ends under the cornice
constexpr double kCoveRadius = 0.3; // cornice: cove from the wall ...
constexpr double kSoffitZ0 = 0.3;   // ... soffit from z = 0.3 to the fascia
constexpr double kFasciaZ = 0.55;
constexpr double kSoffitY = kWallTop + kCoveRadius;
constexpr double kCorniceTop = 13.0;
constexpr double kWindowDepth = 0.3;
constexpr double kDoorX = 8.8, kDoorWidth = 1.4, kDoorHeight = 2.6, kDoorDepth = 0.4;
constexpr int kFloors = 3, kColumns = 5;
constexpr double kColumnX0 = 2.2, kColumnStep = 4.4;
const double kFloorY[kFloors] = {1.2, 5.0, 8.8};

/** The facade; without the cornice's left / right end cap when `left_cap` / `right_cap`
  * is false (inside a street, where the next facade's cornice continues it). */
Geometry
buildFacade (std::uint64_t seed, bool left_cap = true, bool right_cap = true)
{
  Geometry g;
  Random latent (streamSeed (seed, kLatentStream));
  for (int f = 0; f < kFloors; ++f)
    for (int c = 0; c < kColumns; ++c) {
      Instance inst;
      inst.id = static_cast<int> (g.instances.size ()) + 1;
      inst.kind = InstanceKind::Window;
      inst.class_name = "window";
      inst.window.width = latent.uniform (1.2, 1.8);
      inst.window.height = latent.uniform (2.0, 3.0);
      inst.window.depth = kWindowDepth;
      inst.latent = {inst.window.width, inst.window.height};
      // (x0 + step c) in tenths, so that the JSON shows 6.6, not 6.6000000000000005
      inst.origin = Eigen::Vector3d ((10.0 * kColumnX0 + 10.0 * kColumnStep * c) / 10.0, kFloorY[f], 0.0);
      inst.bbox_min = inst.origin + Eigen::Vector3d (-0.5 * inst.window.width, 0.0, -kWindowDepth);
      inst.bbox_max = inst.origin + Eigen::Vector3d (0.5 * inst.window.width, inst.window.height, 0.0);
      inst.row = f;
      inst.column = c;
      finishInstance (inst);
      g.instances.push_back (inst);
    }

  const std::vector<Instance> windows = g.instances;
  const auto in_opening = [windows] (double x, double y) {
    if (std::abs (x - kDoorX) <= 0.5 * kDoorWidth && y <= kDoorHeight)
      return true;
    for (const auto& w : windows) {
      const double r = 0.5 * w.window.width, hs = w.window.straightHeight ();
      const double lx = x - w.origin.x (), ly = y - w.origin.y ();
      if (std::abs (lx) > r || ly < 0.0 || ly > w.window.height)
        continue;
      if (ly <= hs || lx * lx + (ly - hs) * (ly - hs) <= r * r)
        return true;
    }
    return false;
  };

  // Wall front face minus the openings.
  double wall_area = kWallWidth * kWallTop - kDoorWidth * kDoorHeight;
  for (const auto& w : windows) {
    const double r = 0.5 * w.window.width;
    wall_area -= w.window.width * w.window.straightHeight () + 0.5 * kPi * r * r;
  }
  g.patches.push_back (makePlanar (
      Eigen::Vector3d::Zero (), kX, kY, kZ, kWallWidth, kWallTop, wall_area, 0,
      [in_opening] (double u, double v) { return !in_opening (u, v); }, nullptr));

  // Windows: reveal (sill, right side, arch, left side, counter-clockwise, normals into
  // the opening) and glass.
  for (const auto& w : windows) {
    const double wd = w.window.width, r = 0.5 * wd, hs = w.window.straightHeight (), d = w.window.depth;
    const auto tmpl_xy = [wd, hs] (double x, double y) {
      return Eigen::Vector2d (x / wd, y <= hs ? y / hs : 1.0 + (y - hs) / wd);
    };
    Path2D outline;
    outline.line (Eigen::Vector2d (-r, 0.0), Eigen::Vector2d (r, 0.0));
    outline.line (Eigen::Vector2d (r, 0.0), Eigen::Vector2d (r, hs));
    outline.arc (Eigen::Vector2d (0.0, hs), r, 0.0, kPi);
    outline.line (Eigen::Vector2d (-r, hs), Eigen::Vector2d (-r, 0.0));
    g.patches.push_back (makeExtrusion (outline, true, w.origin, kX, kY, -kZ, d, w.id,
                                        [tmpl_xy, d] (const Eigen::Vector2d& q, double e) {
                                          const Eigen::Vector2d t = tmpl_xy (q.x (), q.y ());
                                          return Eigen::Vector3d (t.x (), t.y (), e / d);
                                        }));
    g.patches.push_back (makePlanar (
        w.origin + Eigen::Vector3d (-r, 0.0, -d), kX, kY, kZ, wd, w.window.height, wd * hs + 0.5 * kPi * r * r, w.id,
        [r, hs] (double u, double v) {
          const double x = u - r;
          return v <= hs || x * x + (v - hs) * (v - hs) <= r * r;
        },
        [tmpl_xy, r] (double u, double v) {
          const Eigen::Vector2d t = tmpl_xy (u - r, v);
          return Eigen::Vector3d (t.x (), t.y (), 1.0);
        }));
  }

  // Door: reveal (right side, lintel, left side) and the door leaf.
  {
    const double r = 0.5 * kDoorWidth;
    Path2D reveal;
    reveal.line (Eigen::Vector2d (r, 0.0), Eigen::Vector2d (r, kDoorHeight));
    reveal.line (Eigen::Vector2d (r, kDoorHeight), Eigen::Vector2d (-r, kDoorHeight));
    reveal.line (Eigen::Vector2d (-r, kDoorHeight), Eigen::Vector2d (-r, 0.0));
    g.patches.push_back (
        makeExtrusion (reveal, true, Eigen::Vector3d (kDoorX, 0.0, 0.0), kX, kY, -kZ, kDoorDepth, 0, nullptr));
    g.patches.push_back (makePlanar (Eigen::Vector3d (kDoorX - r, 0.0, -kDoorDepth), kX, kY, kZ, kDoorWidth,
                                     kDoorHeight, kDoorWidth * kDoorHeight, 0, nullptr, nullptr));
  }

  // Cornice: profile in (z, y), extruded along x; outward normals on the right.
  {
    Path2D profile;
    profile.arc (Eigen::Vector2d (kCoveRadius, kWallTop), kCoveRadius, kPi, 0.5 * kPi);
    profile.line (Eigen::Vector2d (kSoffitZ0, kSoffitY), Eigen::Vector2d (kFasciaZ, kSoffitY));
    profile.line (Eigen::Vector2d (kFasciaZ, kSoffitY), Eigen::Vector2d (kFasciaZ, kCorniceTop));
    profile.line (Eigen::Vector2d (kFasciaZ, kCorniceTop), Eigen::Vector2d (0.0, kCorniceTop));
    g.patches.push_back (makeExtrusion (profile, false, Eigen::Vector3d::Zero (), kZ, kY, kX, kWallWidth, 0, nullptr));
    // End caps: the profile's cross-section, { 0 ≤ z ≤ Z(y) }.
    const double cap_area = kCoveRadius * kCoveRadius * (1.0 - 0.25 * kPi) + kFasciaZ * (kCorniceTop - kSoffitY);
    const auto cap_inside = [] (double u, double v) {
      if (v >= kCoveRadius)
        return true;
      return u <= kCoveRadius - std::sqrt (std::max (0.0, kCoveRadius * kCoveRadius - v * v));
    };
    for (int side = 0; side < 2; ++side)
      if (side ? right_cap : left_cap)
        g.patches.push_back (makePlanar (Eigen::Vector3d (side ? kWallWidth : 0.0, kWallTop, 0.0), kZ, kY,
                                         side ? kX : Eigen::Vector3d (-kX), kFasciaZ, kCorniceTop - kWallTop, cap_area,
                                         0, cap_inside, nullptr));
  }
  g.bbox_min = Eigen::Vector3d (0.0, 0.0, -std::max (kDoorDepth, kWindowDepth));
  g.bbox_max = Eigen::Vector3d (kWallWidth, kCorniceTop, kFasciaZ);
  g.station = Eigen::Vector3d (9.9, 1.6, 27.5);
  g.up = kY;
  return g;
}

// Street layout: kFacades facades side by side along +x, kWallWidth apart (no gap).
constexpr int kFacades = 12;
constexpr int kFacadeWindows = kFloors * kColumns;

/** The facade seed of facade k of a street: a pure function of the street's seed, drawn
  * from its latent stream (so the sampling, noise and hole streams stay the street's). */
std::uint64_t
streetFacadeSeed (std::uint64_t seed, int k)
{
  return splitmix64 (streamSeed (seed, kLatentStream) + static_cast<std::uint64_t> (k));
}

/** A patch of a facade moved by `offset`, its instance ids raised by `shift`. Domain,
  * area, density and knots are in the patch's own parameters and stay as they are. */
Patch
translatedPatch (const Patch& p, const Eigen::Vector3d& offset, int shift)
{
  Patch q = p;
  q.instance = p.instance > 0 ? p.instance + shift : 0;
  q.eval = [eval = p.eval, offset, shift] (double u, double v, Sample& s) {
    eval (u, v, s);
    s.p += offset;
    if (s.instance > 0)
      s.instance += shift;
  };
  return q;
}

/** The street: kFacades facades, facade k from streetFacadeSeed (seed, k), moved by
  * (k · kWallWidth, 0, 0), its instances renumbered 15 k + 1 .. 15 k + 15. */
Geometry
buildStreet (std::uint64_t seed)
{
  Geometry g;
  for (int k = 0; k < kFacades; ++k) {
    const Geometry f = buildFacade (streetFacadeSeed (seed, k), k == 0, k == kFacades - 1);
    const Eigen::Vector3d offset (kWallWidth * k, 0.0, 0.0);
    const int shift = kFacadeWindows * k;
    for (Instance inst : f.instances) {
      inst.id += shift;
      inst.origin += offset;
      inst.bbox_min += offset;
      inst.bbox_max += offset;
      inst.column += kColumns * k;
      inst.facade = k;
      g.instances.push_back (inst);
    }
    for (const auto& p : f.patches)
      g.patches.push_back (translatedPatch (p, offset, shift));
    if (k == 0)
      g.bbox_min = f.bbox_min;
    g.bbox_max = f.bbox_max + offset;
  }
  g.station = Eigen::Vector3d (0.5 * kFacades * kWallWidth, 1.6, 150.0);
  g.up = kY;
  return g;
}

// Keyboard layout (units: key pitch u = 1).
constexpr double kKeyGap = 0.18, kKeyTaper = 0.06, kPlateMargin = 0.4, kPlateThickness = 0.6;
constexpr int kRows = 5;
constexpr double kRowLength = 15.0;

std::vector<std::vector<double>>
keyboardRows ()
{
  std::vector<std::vector<double>> rows (kRows);
  rows[0] = {1.5, 1.25, 1.25, 6.0, 1.25, 1.25, 1.25, 1.25}; // front row with the space bar
  rows[1] = {2.0};
  rows[1].insert (rows[1].end (), 10, 1.0);
  rows[1].insert (rows[1].end (), {1.5, 1.5});
  rows[2] = {2.0};
  rows[2].insert (rows[2].end (), 11, 1.0);
  rows[2].push_back (2.0);
  rows[3] = {1.5};
  rows[3].insert (rows[3].end (), 12, 1.0);
  rows[3].push_back (1.5);
  rows[4].assign (13, 1.0);
  rows[4].push_back (2.0);
  return rows;
}

Geometry
buildKeyboard (std::uint64_t seed)
{
  Geometry g;
  Random latent (streamSeed (seed, kLatentStream));
  const double h_low = latent.uniform (0.40, 0.50);
  const double h_high = latent.uniform (0.55, 0.70);
  const auto rows = keyboardRows ();
  for (int r = 0; r < kRows; ++r) {
    double x = 0.0;
    for (std::size_t k = 0; k < rows[r].size (); ++k) {
      const double units = rows[r][k];
      Instance inst;
      inst.id = static_cast<int> (g.instances.size ()) + 1;
      inst.kind = InstanceKind::Key;
      inst.class_name = "key";
      inst.key.width = units - kKeyGap;
      inst.key.depth = 1.0 - kKeyGap;
      inst.key.height = (r % 2 == 0) ? h_low : h_high;
      inst.key.taper = kKeyTaper;
      inst.latent = {inst.key.width, inst.key.height};
      inst.origin = Eigen::Vector3d (x + 0.5 * units, r + 0.5, 0.0);
      inst.bbox_min = inst.origin + Eigen::Vector3d (-0.5 * inst.key.width, -0.5 * inst.key.depth, 0.0);
      inst.bbox_max = inst.origin + Eigen::Vector3d (0.5 * inst.key.width, 0.5 * inst.key.depth, inst.key.height);
      inst.row = r;
      inst.column = static_cast<int> (k);
      inst.width_units = units;
      finishInstance (inst);
      g.instances.push_back (inst);
      x += units;
    }
  }

  // Plate top minus the key footprints; footprints of row r lie in y ∈ (r, r + 1).
  std::vector<std::vector<Instance>> by_row (kRows);
  double plate_area = (kRowLength + 2.0 * kPlateMargin) * (kRows + 2.0 * kPlateMargin);
  for (const auto& k : g.instances) {
    by_row[k.row].push_back (k);
    plate_area -= k.key.width * k.key.depth;
  }
  const auto in_footprint = [by_row] (double x, double y) {
    const int r = static_cast<int> (std::floor (y));
    if (r < 0 || r >= kRows)
      return false;
    for (const auto& k : by_row[r])
      if (std::abs (x - k.origin.x ()) <= 0.5 * k.key.width && std::abs (y - k.origin.y ()) <= 0.5 * k.key.depth)
        return true;
    return false;
  };
  const Eigen::Vector3d corner (-kPlateMargin, -kPlateMargin, 0.0);
  g.patches.push_back (makePlanar (
      corner, kX, kY, kZ, kRowLength + 2.0 * kPlateMargin, kRows + 2.0 * kPlateMargin, plate_area, 0,
      [in_footprint, corner] (double u, double v) { return !in_footprint (u + corner.x (), v + corner.y ()); },
      nullptr));
  // Plate sides: the outline (counter-clockwise) extruded downwards, outward normals.
  {
    const double x0 = -kPlateMargin, x1 = kRowLength + kPlateMargin, y0 = -kPlateMargin, y1 = kRows + kPlateMargin;
    Path2D outline;
    outline.line (Eigen::Vector2d (x0, y0), Eigen::Vector2d (x1, y0));
    outline.line (Eigen::Vector2d (x1, y0), Eigen::Vector2d (x1, y1));
    outline.line (Eigen::Vector2d (x1, y1), Eigen::Vector2d (x0, y1));
    outline.line (Eigen::Vector2d (x0, y1), Eigen::Vector2d (x0, y0));
    g.patches.push_back (
        makeExtrusion (outline, false, Eigen::Vector3d::Zero (), kX, kY, -kZ, kPlateThickness, 0, nullptr));
  }

  // Key caps: top face and four trapezoid sides.
  for (const auto& k : g.instances) {
    const double W = k.key.width, D = k.key.depth, H = k.key.height, t = k.key.taper;
    const double a1 = 0.5 * W - t, b1 = 0.5 * D - t, L = std::sqrt (t * t + H * H);
    const Eigen::Vector3d o = k.origin;
    g.patches.push_back (makePlanar (
        o + Eigen::Vector3d (-a1, -b1, H), kX, kY, kZ, 2.0 * a1, 2.0 * b1, 4.0 * a1 * b1, k.id, nullptr,
        [a1, b1] (double u, double v) { return Eigen::Vector3d ((u - a1) / (2.0 * a1), (v - b1) / (2.0 * b1), 1.0); }));
    for (int sign = -1; sign <= 1; sign += 2) {
      const double sg = sign;
      // ±x side: x = ±(W/2 − t s), z = H s, y ∈ [−b(s), b(s)]
      g.patches.push_back (makePlanar (
          o + Eigen::Vector3d (sg * 0.5 * W, -0.5 * D, 0.0), Eigen::Vector3d (-sg * t, 0.0, H) / L, kY,
          Eigen::Vector3d (sg * H, 0.0, t) / L, L, D, L * (D - t), k.id,
          [L, D, t] (double u, double v) { return std::abs (v - 0.5 * D) <= 0.5 * D - t * (u / L); },
          [L, D, t, sg] (double u, double v) {
            const double s = u / L;
            return Eigen::Vector3d (0.5 * sg, (v - 0.5 * D) / (2.0 * (0.5 * D - t * s)), s);
          }));
      // ±y side: y = ±(D/2 − t s), z = H s, x ∈ [−a(s), a(s)]
      g.patches.push_back (makePlanar (
          o + Eigen::Vector3d (-0.5 * W, sg * 0.5 * D, 0.0), Eigen::Vector3d (0.0, -sg * t, H) / L, kX,
          Eigen::Vector3d (0.0, sg * H, t) / L, L, W, L * (W - t), k.id,
          [L, W, t] (double u, double v) { return std::abs (v - 0.5 * W) <= 0.5 * W - t * (u / L); },
          [L, W, t, sg] (double u, double v) {
            const double s = u / L;
            return Eigen::Vector3d ((v - 0.5 * W) / (2.0 * (0.5 * W - t * s)), 0.5 * sg, s);
          }));
    }
  }
  double h_max = 0.0;
  for (const auto& k : g.instances)
    h_max = std::max (h_max, k.key.height);
  g.bbox_min = Eigen::Vector3d (-kPlateMargin, -kPlateMargin, -kPlateThickness);
  g.bbox_max = Eigen::Vector3d (kRowLength + kPlateMargin, kRows + kPlateMargin, h_max);
  g.station = Eigen::Vector3d (7.1, -12.0, 8.5);
  g.up = kZ;
  return g;
}

// Mullions layout (units: metres).
constexpr double kMWallWidth = 16.0, kMWallTop = 8.0;
constexpr double kPlinthTop = 0.5, kPlinthOut = 0.12;
constexpr double kSignX0 = 6.5, kSignX1 = 9.5, kSignY0 = 3.8, kSignY1 = 4.3, kSignOut = 0.1;
constexpr int kMFloors = 2, kMColumns = 5;
constexpr double kMColumnX0 = 1.6, kMColumnStep = 3.2;
const double kMSillY[kMFloors] = {1.1, 4.6};

/** A rectangle: corner o, unit edge directions e1, e2 with lengths l1, l2, unit normal n. */
struct Rect
{
  Eigen::Vector3d o, e1, e2, n;
  double l1, l2;
};

/** The 27 rectangles of a mullion window in its local frame (see scenes.h). */
std::vector<Rect>
mullionFaces (const MullionShape& s)
{
  const double w2 = 0.5 * s.width, h = s.height, d = s.depth, xb = 0.5 * s.bar_width;
  const double yt0 = s.transom * h - xb, yt1 = s.transom * h + xb, zf = s.bar_depth - d;
  std::vector<Rect> r;
  // x0..x1 × y0..y1 at depth z, normal ±z
  const auto xy = [&r] (double x0, double x1, double y0, double y1, double z, double sign) {
    r.push_back ({Eigen::Vector3d (x0, y0, z), kX, kY, sign * kZ, x1 - x0, y1 - y0});
  };
  // x0..x1 × z0..z1 at height y, normal ±y
  const auto xz = [&r] (double x0, double x1, double z0, double z1, double y, double sign) {
    r.push_back ({Eigen::Vector3d (x0, y, z0), kX, kZ, sign * kY, x1 - x0, z1 - z0});
  };
  // y0..y1 × z0..z1 at x, normal ±x
  const auto yz = [&r] (double y0, double y1, double z0, double z1, double x, double sign) {
    r.push_back ({Eigen::Vector3d (x, y0, z0), kY, kZ, sign * kX, y1 - y0, z1 - z0});
  };
  // Reveal: sill (faces up) and head (faces down), minus where the mullion abuts them.
  for (const auto& [y, sign] : {std::pair<double, double> (0.0, 1.0), std::pair<double, double> (h, -1.0)}) {
    xz (-w2, -xb, -d, 0.0, y, sign);
    xz (xb, w2, -d, 0.0, y, sign);
    xz (-xb, xb, zf, 0.0, y, sign);
  }
  // Reveal: left side (faces +x) and right side (faces −x), minus the transom's ends.
  for (const auto& [x, sign] : {std::pair<double, double> (-w2, 1.0), std::pair<double, double> (w2, -1.0)}) {
    yz (0.0, yt0, -d, 0.0, x, sign);
    yz (yt1, h, -d, 0.0, x, sign);
    yz (yt0, yt1, zf, 0.0, x, sign);
  }
  // Glass: four panes.
  xy (-w2, -xb, 0.0, yt0, -d, 1.0);
  xy (xb, w2, 0.0, yt0, -d, 1.0);
  xy (-w2, -xb, yt1, h, -d, 1.0);
  xy (xb, w2, yt1, h, -d, 1.0);
  // Front faces of the cross: the mullion and the transom's two arms.
  xy (-xb, xb, 0.0, h, zf, 1.0);
  xy (-w2, -xb, yt0, yt1, zf, 1.0);
  xy (xb, w2, yt0, yt1, zf, 1.0);
  // Side faces of the bars.
  for (const auto& [y0, y1] : {std::pair<double, double> (0.0, yt0), std::pair<double, double> (yt1, h)}) {
    yz (y0, y1, -d, zf, -xb, -1.0);
    yz (y0, y1, -d, zf, xb, 1.0);
  }
  for (const auto& [x0, x1] : {std::pair<double, double> (-w2, -xb), std::pair<double, double> (xb, w2)}) {
    xz (x0, x1, -d, zf, yt0, -1.0);
    xz (x0, x1, -d, zf, yt1, 1.0);
  }
  return r;
}

double
rectDistance (const Rect& r, const Eigen::Vector3d& q)
{
  return convexPolygonDistance (q, {r.o, r.o + r.l1 * r.e1, r.o + r.l1 * r.e1 + r.l2 * r.e2, r.o + r.l2 * r.e2});
}

/** A planar rectangle piece (world corner o), template coordinates by a function of the
  * world position. */
Patch
makeRect (const Rect& r, const Eigen::Vector3d& offset, int instance,
          std::function<Eigen::Vector3d (const Eigen::Vector3d&)> tmpl,
          std::function<bool (double, double)> inside = nullptr, double area = -1.0)
{
  const Eigen::Vector3d o = offset + r.o, e1 = r.e1, e2 = r.e2;
  TemplateFn2 t2 = nullptr;
  if (tmpl)
    t2 = [tmpl, o, e1, e2] (double u, double v) { return tmpl (o + u * e1 + v * e2); };
  return makePlanar (o, e1, e2, r.n, r.l1, r.l2, area >= 0.0 ? area : r.l1 * r.l2, instance, std::move (inside), t2);
}

Geometry
buildMullions (std::uint64_t seed)
{
  Geometry g;
  Random latent (streamSeed (seed, kLatentStream));
  for (int f = 0; f < kMFloors; ++f)
    for (int c = 0; c < kMColumns; ++c) {
      Instance inst;
      inst.id = static_cast<int> (g.instances.size ()) + 1;
      inst.kind = InstanceKind::MullionWindow;
      inst.class_name = "mullion_window";
      inst.mullion.width = latent.uniform (1.2, 1.7);
      inst.mullion.height = latent.uniform (1.8, 2.5);
      inst.latent = {inst.mullion.width, inst.mullion.height};
      inst.origin = Eigen::Vector3d ((10.0 * kMColumnX0 + 10.0 * kMColumnStep * c) / 10.0, kMSillY[f], 0.0);
      inst.bbox_min = inst.origin + Eigen::Vector3d (-0.5 * inst.mullion.width, 0.0, -inst.mullion.depth);
      inst.bbox_max = inst.origin + Eigen::Vector3d (0.5 * inst.mullion.width, inst.mullion.height, 0.0);
      inst.row = f;
      inst.column = c;
      finishInstance (inst);
      g.instances.push_back (inst);
    }
  const std::vector<Instance> windows = g.instances;

  // Wall front face above the plinth, minus the openings and the sign's footprint.
  double wall_area = kMWallWidth * (kMWallTop - kPlinthTop) - (kSignX1 - kSignX0) * (kSignY1 - kSignY0);
  for (const auto& w : windows)
    wall_area -= w.mullion.width * w.mullion.height;
  const auto on_wall = [windows] (double u, double v) {
    const double x = u, y = v + kPlinthTop;
    if (x >= kSignX0 && x <= kSignX1 && y >= kSignY0 && y <= kSignY1)
      return false;
    for (const auto& w : windows)
      if (std::abs (x - w.origin.x ()) <= 0.5 * w.mullion.width && y >= w.origin.y () &&
          y <= w.origin.y () + w.mullion.height)
        return false;
    return true;
  };
  g.patches.push_back (makePlanar (Eigen::Vector3d (0.0, kPlinthTop, 0.0), kX, kY, kZ, kMWallWidth,
                                   kMWallTop - kPlinthTop, wall_area, 0, on_wall, nullptr));
  // Plinth: front, top, end faces.
  g.patches.push_back (makePlanar (Eigen::Vector3d (0.0, 0.0, kPlinthOut), kX, kY, kZ, kMWallWidth, kPlinthTop,
                                   kMWallWidth * kPlinthTop, 0, nullptr, nullptr));
  g.patches.push_back (makePlanar (Eigen::Vector3d (0.0, kPlinthTop, 0.0), kX, kZ, kY, kMWallWidth, kPlinthOut,
                                   kMWallWidth * kPlinthOut, 0, nullptr, nullptr));
  for (int side = 0; side < 2; ++side)
    g.patches.push_back (makePlanar (Eigen::Vector3d (side ? kMWallWidth : 0.0, 0.0, 0.0), kY, kZ,
                                     side ? kX : Eigen::Vector3d (-kX), kPlinthTop, kPlinthOut, kPlinthTop * kPlinthOut,
                                     0, nullptr, nullptr));
  // Sign panel: front, bottom, top, left, right.
  {
    const double W = kSignX1 - kSignX0, H = kSignY1 - kSignY0;
    g.patches.push_back (
        makePlanar (Eigen::Vector3d (kSignX0, kSignY0, kSignOut), kX, kY, kZ, W, H, W * H, 0, nullptr, nullptr));
    g.patches.push_back (makePlanar (Eigen::Vector3d (kSignX0, kSignY0, 0.0), kX, kZ, -kY, W, kSignOut, W * kSignOut, 0,
                                     nullptr, nullptr));
    g.patches.push_back (makePlanar (Eigen::Vector3d (kSignX0, kSignY1, 0.0), kX, kZ, kY, W, kSignOut, W * kSignOut, 0,
                                     nullptr, nullptr));
    g.patches.push_back (makePlanar (Eigen::Vector3d (kSignX0, kSignY0, 0.0), kY, kZ, -kX, H, kSignOut, H * kSignOut, 0,
                                     nullptr, nullptr));
    g.patches.push_back (makePlanar (Eigen::Vector3d (kSignX1, kSignY0, 0.0), kY, kZ, kX, H, kSignOut, H * kSignOut, 0,
                                     nullptr, nullptr));
  }
  // Windows.
  for (const auto& w : windows) {
    const MullionShape shape = w.mullion;
    const Eigen::Vector3d origin = w.origin;
    const auto tmpl = [shape, origin] (const Eigen::Vector3d& p) { return shape.localToTemplate (p - origin); };
    for (const auto& r : mullionFaces (shape))
      g.patches.push_back (makeRect (r, origin, w.id, tmpl));
  }
  g.bbox_min = Eigen::Vector3d (0.0, 0.0, -MullionShape ().depth);
  g.bbox_max = Eigen::Vector3d (kMWallWidth, kMWallTop, kPlinthOut);
  g.station = Eigen::Vector3d (7.2, 1.6, 20.0);
  g.up = kY;
  return g;
}

// Ornaments layout (units: metres).
constexpr double kDomeRadius = 4.0; // R, of the drum and of the semi-dome
constexpr double kDomeBase = 3.5;   // y of the dome's centre C = (0, kDomeBase, 0)
constexpr double kBandHeight = 0.25, kBandOut = 0.15;
constexpr double kApseWallHalf = 6.5, kApseWallTop = 8.5;
constexpr double kTileRelief = 0.14, kTileBevel = 0.12;
/** Rings of tiles: latitude (degrees) and the longitudes of its tiles (degrees). */
const std::vector<std::pair<double, std::vector<double>>>&
ornamentRings ()
{
  static const std::vector<std::pair<double, std::vector<double>>> rings = {
      {14.0, {-72.0, -36.0, 0.0, 36.0, 72.0}}, {40.0, {-67.5, -22.5, 22.5, 67.5}}, {66.0, {-45.0, 45.0}}};
  return rings;
}

/** Gauss–Legendre nodes and weights on [0, 1]. */
void
gaussLegendre01 (int n, std::vector<double>& x, std::vector<double>& w)
{
  x.assign (n, 0.0);
  w.assign (n, 0.0);
  for (int i = 0; i < n; ++i) {
    double z = std::cos (kPi * (i + 0.75) / (n + 0.5)), pp = 1.0;
    for (int it = 0; it < 100; ++it) {
      double p1 = 1.0, p2 = 0.0;
      for (int j = 1; j <= n; ++j) {
        const double p3 = p2;
        p2 = p1;
        p1 = ((2.0 * j - 1.0) * z * p2 - (j - 1.0) * p3) / j;
      }
      pp = n * (z * p1 - p2) / (z * z - 1.0);
      const double dz = p1 / pp;
      z -= dz;
      if (std::abs (dz) < 1e-16)
        break;
    }
    x[i] = 0.5 * (1.0 - z);
    w[i] = 1.0 / ((1.0 - z * z) * pp * pp);
  }
}

bool
insideConvex (const std::vector<Eigen::Vector2d>& poly, const Eigen::Vector2d& q)
{
  for (std::size_t i = 0; i < poly.size (); ++i) {
    const Eigen::Vector2d e = poly[(i + 1) % poly.size ()] - poly[i], d = q - poly[i];
    if (e.x () * d.y () - e.y () * d.x () < 0.0)
      return false;
  }
  return true;
}

/** A planar convex polygon of a tile's flat local frame: P (α, β) = p0 + α e1 + β e2,
  * e1 × e2 the outward normal, poly counter-clockwise in (α, β). */
struct FlatFace
{
  Eigen::Vector3d p0, e1, e2;
  std::vector<Eigen::Vector2d> poly;

  Eigen::Vector3d
  local (const Eigen::Vector2d& q) const
  {
    return p0 + q.x () * e1 + q.y () * e2;
  }
};

/** The top face and the four bevels of a tile (flat local frame). */
std::vector<FlatFace>
ornamentFaces (const OrnamentShape& s)
{
  const double k = 1.0 - s.bevel / s.inradius (), H = s.relief;
  const Eigen::Vector3d V[4] = {{s.a, 0, 0}, {0, s.b, 0}, {-s.a, 0, 0}, {0, -s.b, 0}};
  Eigen::Vector3d T[4];
  for (int i = 0; i < 4; ++i)
    T[i] = k * V[i] + Eigen::Vector3d (0, 0, H);
  std::vector<FlatFace> faces;
  FlatFace top;
  top.p0 = Eigen::Vector3d (0, 0, H);
  top.e1 = kX;
  top.e2 = kY;
  for (int i = 0; i < 4; ++i)
    top.poly.emplace_back (T[i].x (), T[i].y ());
  faces.push_back (top);
  for (int i = 0; i < 4; ++i) {
    const int j = (i + 1) % 4;
    FlatFace f;
    f.p0 = V[i];
    f.e1 = (V[j] - V[i]).normalized ();
    Eigen::Vector3d n = (V[j] - V[i]).cross (T[i] - V[i]).normalized ();
    if (n.z () < 0.0)
      n = -n;
    f.e2 = n.cross (f.e1);
    for (const auto& q : {V[i], V[j], T[j], T[i]})
      f.poly.emplace_back ((q - f.p0).dot (f.e1), (q - f.p0).dot (f.e2));
    double area2 = 0.0;
    for (std::size_t a = 0; a < f.poly.size (); ++a) {
      const auto& p = f.poly[a];
      const auto& q = f.poly[(a + 1) % f.poly.size ()];
      area2 += p.x () * q.y () - p.y () * q.x ();
    }
    if (area2 < 0.0)
      std::reverse (f.poly.begin (), f.poly.end ());
    faces.push_back (f);
  }
  return faces;
}

/** Area element of a bent flat face at (α, β): |J e1 × J e2|. */
double
bentAreaElement (const FlatFace& f, const SphereBend& bend, const Eigen::Vector2d& q)
{
  const Eigen::Matrix3d J = bend.jacobian (f.local (q));
  return (J * f.e1).cross (J * f.e2).norm ();
}

/** Exact area of a bent flat face: Gauss–Legendre on the fan triangles of its polygon
  * (Duffy's square-to-triangle map; the integrand is smooth, so 16 × 16 nodes reach
  * machine precision). */
double
bentArea (const FlatFace& f, const SphereBend& bend)
{
  std::vector<double> x, w;
  gaussLegendre01 (16, x, w);
  double area = 0.0;
  const Eigen::Vector2d& v0 = f.poly[0];
  for (std::size_t k = 1; k + 1 < f.poly.size (); ++k) {
    const Eigen::Vector2d a = f.poly[k] - v0, b = f.poly[k + 1] - f.poly[k];
    const double det = std::abs (a.x () * (f.poly[k + 1] - v0).y () - a.y () * (f.poly[k + 1] - v0).x ());
    for (std::size_t i = 0; i < x.size (); ++i)
      for (std::size_t j = 0; j < x.size (); ++j) {
        const Eigen::Vector2d q = v0 + x[i] * a + x[i] * x[j] * b;
        area += w[i] * w[j] * x[i] * det * bentAreaElement (f, bend, q);
      }
  }
  return area;
}

/** Distance from q to a bent flat face: the minimum of |q − F (α, β)|² over the polygon, a
  * smooth problem that is convex for q within the sphere's radius. Gauss–Newton from the
  * unbent projection; if it ends outside the polygon, the minimum is on the boundary:
  * golden section along each edge. */
double
bentFaceDistance (const FlatFace& f, const SphereBend& bend, const Eigen::Vector3d& q)
{
  const auto cost = [&] (const Eigen::Vector2d& x) { return (bend.localToWorld (f.local (x)) - q).squaredNorm (); };
  const Eigen::Vector3d l = bend.worldToLocal (q);
  Eigen::Vector2d x = Eigen::Vector2d::Zero ();
  if (l.allFinite ())
    x = Eigen::Vector2d ((l - f.p0).dot (f.e1), (l - f.p0).dot (f.e2));
  else {
    for (const auto& v : f.poly)
      x += v / static_cast<double> (f.poly.size ());
  }
  double c = cost (x);
  for (int it = 0; it < 50; ++it) {
    const Eigen::Matrix3d J3 = bend.jacobian (f.local (x));
    Eigen::Matrix<double, 3, 2> J;
    J.col (0) = J3 * f.e1;
    J.col (1) = J3 * f.e2;
    const Eigen::Vector3d r = bend.localToWorld (f.local (x)) - q;
    Eigen::Vector2d step = -(J.transpose () * J).ldlt ().solve (J.transpose () * r);
    double c_new = cost (x + step);
    for (int k = 0; k < 40 && c_new > c; ++k) {
      step *= 0.5;
      c_new = cost (x + step);
    }
    if (c_new > c)
      break;
    x += step;
    c = c_new;
    if (step.norm () < 1e-15)
      break;
  }
  if (insideConvex (f.poly, x))
    return std::sqrt (c);
  double best = std::numeric_limits<double>::infinity ();
  const double g = 0.5 * (std::sqrt (5.0) - 1.0);
  for (std::size_t k = 0; k < f.poly.size (); ++k) {
    const Eigen::Vector2d a = f.poly[k], b = f.poly[(k + 1) % f.poly.size ()];
    const auto along = [&] (double s) { return cost (a + s * (b - a)); };
    double lo = 0.0, hi = 1.0, m1 = hi - g * (hi - lo), m2 = lo + g * (hi - lo);
    double f1 = along (m1), f2 = along (m2);
    for (int it = 0; it < 80; ++it) {
      if (f1 <= f2) {
        hi = m2;
        m2 = m1;
        f2 = f1;
        m1 = hi - g * (hi - lo);
        f1 = along (m1);
      }
      else {
        lo = m1;
        m1 = m2;
        f1 = f2;
        m2 = lo + g * (hi - lo);
        f2 = along (m2);
      }
    }
    best = std::min ({best, f1, f2, along (0.0), along (1.0)});
  }
  return std::sqrt (best);
}

/** Solid angle of the spherical triangle of unit vectors a, b, c (Van Oosterom–Strackee). */
double
solidAngle (const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c)
{
  return 2.0 * std::atan2 (std::abs (a.dot (b.cross (c))), 1.0 + a.dot (b) + b.dot (c) + c.dot (a));
}

/** A bent face of a tile as a weighted patch over the bounding rectangle of its polygon. */
Patch
makeBentFace (const FlatFace& f, const OrnamentShape& shape, const SphereBend& bend, int instance)
{
  double a0 = 1e30, a1 = -1e30, b0 = 1e30, b1 = -1e30;
  for (const auto& v : f.poly) {
    a0 = std::min (a0, v.x ());
    a1 = std::max (a1, v.x ());
    b0 = std::min (b0, v.y ());
    b1 = std::max (b1, v.y ());
  }
  Patch p;
  p.U = a1 - a0;
  p.V = b1 - b0;
  p.area = bentArea (f, bend);
  p.instance = instance;
  const Eigen::Vector2d lo (a0, b0);
  p.inside = [f, lo] (double u, double v) { return insideConvex (f.poly, lo + Eigen::Vector2d (u, v)); };
  p.eval = [f, lo, shape, bend, instance] (double u, double v, Sample& s) {
    const Eigen::Vector3d l = f.local (lo + Eigen::Vector2d (u, v));
    const Eigen::Matrix3d J = bend.jacobian (l);
    s.p = bend.localToWorld (l);
    s.n = (J * f.e1).cross (J * f.e2).normalized ();
    s.instance = instance;
    s.t = shape.localToTemplate (l);
  };
  p.density = [f, lo, bend] (double u, double v) { return bentAreaElement (f, bend, lo + Eigen::Vector2d (u, v)); };
  double g_max = 0.0;
  for (const auto& v : f.poly)
    g_max = std::max (g_max, bentAreaElement (f, bend, v));
  constexpr int kLattice = 48;
  for (int i = 0; i <= kLattice; ++i)
    for (int j = 0; j <= kLattice; ++j) {
      const Eigen::Vector2d q = lo + Eigen::Vector2d (p.U * i / kLattice, p.V * j / kLattice);
      if (insideConvex (f.poly, q))
        g_max = std::max (g_max, bentAreaElement (f, bend, q));
    }
  p.density_max = 1.002 * g_max; // the area element varies smoothly by a few per cent
  constexpr int kKnots = 24;
  for (int i = 0; i <= kKnots; ++i) {
    p.u_knots.push_back (p.U * i / kKnots);
    p.v_knots.push_back (p.V * i / kKnots);
  }
  return p;
}

/** A piece of a vertical cylinder about the y axis (x = r sin φ, z = r cos φ, outward
  * normal), φ ∈ [−π/2, π/2], y ∈ [y0, y1]; u = r (φ + π/2) is area-preserving. */
Patch
makeHalfCylinder (double r, double y0, double y1)
{
  Patch p;
  p.U = kPi * r;
  p.V = y1 - y0;
  p.area = p.U * p.V;
  p.instance = 0;
  p.eval = [r, y0] (double u, double v, Sample& s) {
    const double phi = u / r - 0.5 * kPi;
    s.n = Eigen::Vector3d (std::sin (phi), 0.0, std::cos (phi));
    s.p = Eigen::Vector3d (r * s.n.x (), y0 + v, r * s.n.z ());
    s.instance = 0;
    s.t = Eigen::Vector3d (kNaN, kNaN, kNaN);
  };
  const int m = static_cast<int> (std::ceil (kPi / kChordAngle));
  for (int i = 0; i <= m; ++i)
    p.u_knots.push_back (p.U * i / m);
  p.v_knots = {0.0, p.V};
  return p;
}

Geometry
buildOrnaments (std::uint64_t seed)
{
  Geometry g;
  Random latent (streamSeed (seed, kLatentStream));
  const double R = kDomeRadius;
  const Eigen::Vector3d C (0.0, kDomeBase, 0.0);
  const auto& rings = ornamentRings ();
  for (std::size_t ring = 0; ring < rings.size (); ++ring)
    for (std::size_t k = 0; k < rings[ring].second.size (); ++k) {
      Instance inst;
      inst.id = static_cast<int> (g.instances.size ()) + 1;
      inst.kind = InstanceKind::Ornament;
      inst.class_name = "ornament";
      inst.ornament.a = latent.uniform (0.5, 0.8);
      inst.ornament.b = latent.uniform (0.32, 0.5);
      inst.ornament.relief = kTileRelief;
      inst.ornament.bevel = kTileBevel;
      inst.turn = latent.uniform (0.0, kPi);
      inst.latent = {inst.ornament.a, inst.ornament.b};
      inst.latitude = rings[ring].first * kPi / 180.0;
      inst.longitude = rings[ring].second[k] * kPi / 180.0;
      const double cl = std::cos (inst.latitude), sl = std::sin (inst.latitude);
      const double cp = std::cos (inst.longitude), sp = std::sin (inst.longitude);
      const Eigen::Vector3d n (cl * sp, sl, cl * cp), east (cp, 0.0, -sp), north (-sl * sp, cl, -sl * cp);
      const double ct = std::cos (inst.turn), st = std::sin (inst.turn);
      inst.bend.centre = C;
      inst.bend.radius = R;
      inst.bend.frame.col (0) = ct * east + st * north;
      inst.bend.frame.col (1) = -st * east + ct * north;
      inst.bend.frame.col (2) = n;
      inst.axes = inst.bend.frame;
      inst.origin = C + R * n;
      inst.row = static_cast<int> (ring);
      inst.column = static_cast<int> (k);
      // Bounding box: the bent faces, densely (boundaries and interiors).
      Eigen::Vector3d lo = Eigen::Vector3d::Constant (1e30), hi = Eigen::Vector3d::Constant (-1e30);
      for (const auto& f : ornamentFaces (inst.ornament)) {
        constexpr int m = 64;
        for (std::size_t e = 0; e < f.poly.size (); ++e)
          for (int i = 0; i <= 4 * m; ++i) {
            const Eigen::Vector2d q =
                f.poly[e] + (f.poly[(e + 1) % f.poly.size ()] - f.poly[e]) * (double (i) / (4 * m));
            const Eigen::Vector3d w = inst.bend.localToWorld (f.local (q));
            lo = lo.cwiseMin (w);
            hi = hi.cwiseMax (w);
          }
        for (int i = 1; i < m; ++i)
          for (int j = 1; j < m; ++j) {
            Eigen::Vector2d q = Eigen::Vector2d::Zero ();
            const double wi = double (i) / m, wj = double (j) / m; // bilinear over the (quad or rhombus) polygon
            q = (1 - wi) * (1 - wj) * f.poly[0] + wi * (1 - wj) * f.poly[1] + wi * wj * f.poly[2] +
                (1 - wi) * wj * f.poly[3];
            const Eigen::Vector3d w = inst.bend.localToWorld (f.local (q));
            lo = lo.cwiseMin (w);
            hi = hi.cwiseMax (w);
          }
      }
      inst.bbox_min = lo;
      inst.bbox_max = hi;
      finishInstance (inst);
      g.instances.push_back (inst);
    }
  const std::vector<Instance> tiles = g.instances;

  // Wall z = 0 minus the apse's silhouette (drum, band, semi-dome).
  const double yb = kDomeBase - kBandHeight, Rb = R + kBandOut;
  const double wall_area =
      2.0 * kApseWallHalf * kApseWallTop - 2.0 * R * yb - 2.0 * Rb * kBandHeight - 0.5 * kPi * R * R;
  g.patches.push_back (makePlanar (
      Eigen::Vector3d (-kApseWallHalf, 0.0, 0.0), kX, kY, kZ, 2.0 * kApseWallHalf, kApseWallTop, wall_area, 0,
      [R, yb, Rb] (double u, double v) {
        const double x = u - kApseWallHalf, y = v;
        if (y <= yb)
          return std::abs (x) >= R;
        if (y <= kDomeBase)
          return std::abs (x) >= Rb;
        return x * x + (y - kDomeBase) * (y - kDomeBase) >= R * R;
      },
      nullptr));
  // Drum and band (cylinders), the band's top and bottom (half annuli).
  g.patches.push_back (makeHalfCylinder (R, 0.0, yb));
  g.patches.push_back (makeHalfCylinder (Rb, yb, kDomeBase));
  const double annulus = 0.5 * kPi * (Rb * Rb - R * R);
  const auto in_annulus = [R, Rb] (double u, double v) {
    const double rr = std::hypot (u - Rb, v);
    return rr >= R && rr <= Rb;
  };
  g.patches.push_back (
      makePlanar (Eigen::Vector3d (-Rb, kDomeBase, 0.0), kX, kZ, kY, 2.0 * Rb, Rb, annulus, 0, in_annulus, nullptr));
  g.patches.push_back (
      makePlanar (Eigen::Vector3d (-Rb, yb, 0.0), kX, kZ, -kY, 2.0 * Rb, Rb, annulus, 0, in_annulus, nullptr));
  // Semi-dome minus the tiles' footprints. Archimedes' map (u = R (φ + π/2), v = height
  // above C) is area-preserving; a footprint is the central projection of a rhombus, a
  // spherical quadrilateral of area R² × its solid angle.
  {
    double dome_area = kPi * R * R;
    for (const auto& t : tiles) {
      const Eigen::Matrix3d& Q = t.bend.frame;
      const Eigen::Vector3d c[4] = {(Q * Eigen::Vector3d (t.ornament.a, 0, R)).normalized (),
                                    (Q * Eigen::Vector3d (0, t.ornament.b, R)).normalized (),
                                    (Q * Eigen::Vector3d (-t.ornament.a, 0, R)).normalized (),
                                    (Q * Eigen::Vector3d (0, -t.ornament.b, R)).normalized ()};
      dome_area -= R * R * (solidAngle (c[0], c[1], c[2]) + solidAngle (c[0], c[2], c[3]));
    }
    Patch p;
    p.U = kPi * R;
    p.V = R;
    p.area = dome_area;
    p.instance = 0;
    const auto point = [C, R] (double u, double v) {
      const double phi = u / R - 0.5 * kPi, rho = std::sqrt (std::max (0.0, R * R - v * v));
      return Eigen::Vector3d (rho * std::sin (phi), v, rho * std::cos (phi));
    };
    p.inside = [tiles, point, R] (double u, double v) {
      const Eigen::Vector3d d = point (u, v);
      for (const auto& t : tiles) {
        const Eigen::Vector3d l = t.bend.frame.transpose () * d;
        if (l.z () > 0.0 &&
            std::abs (R * l.x () / l.z ()) / t.ornament.a + std::abs (R * l.y () / l.z ()) / t.ornament.b < 1.0)
          return false;
      }
      return true;
    };
    p.eval = [C, R, point] (double u, double v, Sample& s) {
      const Eigen::Vector3d d = point (u, v);
      s.p = C + d;
      s.n = d / R;
      s.instance = 0;
      s.t = Eigen::Vector3d (kNaN, kNaN, kNaN);
    };
    const int m = static_cast<int> (std::ceil (kPi / kChordAngle));
    for (int i = 0; i <= m; ++i)
      p.u_knots.push_back (p.U * i / m);
    const int mv = m / 2;
    for (int j = 0; j <= mv; ++j)
      p.v_knots.push_back (j == mv ? R : R * std::sin (0.5 * kPi * j / mv));
    g.patches.push_back (p);
  }
  // Tiles: top face and four bevels, bent onto the dome.
  for (const auto& t : tiles)
    for (const auto& f : ornamentFaces (t.ornament))
      g.patches.push_back (makeBentFace (f, t.ornament, t.bend, t.id));
  g.bbox_min = Eigen::Vector3d (-kApseWallHalf, 0.0, 0.0);
  g.bbox_max = Eigen::Vector3d (kApseWallHalf, kApseWallTop, R + std::max (kBandOut, kTileRelief));
  g.station = Eigen::Vector3d (1.2, 1.6, 20.0);
  g.up = kY;
  return g;
}

Geometry
buildGeometry (const std::string& name, std::uint64_t seed)
{
  if (name == "facade")
    return buildFacade (seed);
  if (name == "keyboard")
    return buildKeyboard (seed);
  if (name == "mullions")
    return buildMullions (seed);
  if (name == "ornaments")
    return buildOrnaments (seed);
  if (name == "street")
    return buildStreet (seed);
  throw ParameterError ("unknown scene '" + name + "'");
}

/** Counts per patch proportional to area, summing to exactly n (largest remainder). */
std::vector<std::size_t>
allocate (const std::vector<Patch>& patches, std::size_t n)
{
  double total = 0.0;
  for (const auto& p : patches)
    total += p.area;
  std::vector<std::size_t> count (patches.size (), 0);
  std::vector<std::pair<double, std::size_t>> rest;
  std::size_t used = 0;
  for (std::size_t i = 0; i < patches.size (); ++i) {
    const double exact = static_cast<double> (n) * patches[i].area / total;
    count[i] = static_cast<std::size_t> (std::floor (exact));
    used += count[i];
    rest.emplace_back (exact - std::floor (exact), i);
  }
  std::stable_sort (rest.begin (), rest.end (), [] (const auto& a, const auto& b) { return a.first > b.first; });
  for (std::size_t k = 0; used < n; ++k, ++used)
    ++count[rest[k % rest.size ()].second];
  return count;
}

/** Counts per patch of N i.i.d. points uniform by area: each point picks its patch with
  * probability area / total (a multinomial draw, by binary search in the area CDF). */
std::vector<std::size_t>
drawCounts (const std::vector<Patch>& patches, std::size_t n, Random& rng)
{
  std::vector<double> cdf;
  double total = 0.0;
  for (const auto& p : patches)
    cdf.push_back (total += p.area);
  std::vector<std::size_t> count (patches.size (), 0);
  for (std::size_t k = 0; k < n; ++k) {
    const double x = rng.uniform () * total;
    const auto it = std::upper_bound (cdf.begin (), cdf.end (), x);
    ++count[std::min<std::size_t> (static_cast<std::size_t> (it - cdf.begin ()), patches.size () - 1)];
  }
  return count;
}

/** Indices (into `points`) of the m points geodesically closest to points[seed], by
  * Dijkstra on the k-nearest-neighbour graph; if the graph does not reach m points, the
  * rest are the Euclidean nearest of the unreached ones. */
std::vector<std::size_t>
growHole (const std::vector<Eigen::Vector3d>& points, std::size_t seed, std::size_t m)
{
  const std::size_t n = points.size ();
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud (new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize (n);
  for (std::size_t i = 0; i < n; ++i)
    (*cloud)[i].getVector3fMap () = points[i].cast<float> ();
  pcl_subsym::KdTree<pcl::PointXYZ> tree;
  tree.setInputCloud (cloud);
  const int k = static_cast<int> (std::min<std::size_t> (11, n)); // self + 10
  std::vector<double> dist (n, std::numeric_limits<double>::infinity ());
  std::vector<char> done (n, 0);
  using Item = std::pair<double, std::size_t>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  dist[seed] = 0.0;
  queue.emplace (0.0, seed);
  std::vector<std::size_t> out;
  pcl::Indices nn;
  std::vector<float> d2;
  while (!queue.empty () && out.size () < m) {
    const auto [d, i] = queue.top ();
    queue.pop ();
    if (done[i])
      continue;
    done[i] = 1;
    out.push_back (i);
    tree.nearestKSearch ((*cloud)[i], k, nn, d2);
    for (const auto j : nn) {
      const std::size_t jj = static_cast<std::size_t> (j);
      const double dj = d + (points[jj] - points[i]).norm ();
      if (!done[jj] && dj < dist[jj]) {
        dist[jj] = dj;
        queue.emplace (dj, jj);
      }
    }
  }
  if (out.size () < m) {
    std::vector<Item> rest;
    for (std::size_t i = 0; i < n; ++i)
      if (!done[i])
        rest.emplace_back ((points[i] - points[seed]).norm (), i);
    std::sort (rest.begin (), rest.end ());
    for (std::size_t i = 0; out.size () < m && i < rest.size (); ++i)
      out.push_back (rest[i].second);
  }
  return out;
}

ordered_json
vec3 (const Eigen::Vector3d& v)
{
  return ordered_json (std::vector<double>{v.x (), v.y (), v.z ()});
}

PointSynthTruth
truthPoint (const Sample& s)
{
  PointSynthTruth t;
  t.x = static_cast<float> (s.p.x ());
  t.y = static_cast<float> (s.p.y ());
  t.z = static_cast<float> (s.p.z ());
  t.data[3] = 1.0f;
  t.instance = s.instance;
  t.tu = static_cast<float> (s.t.x ());
  t.tv = static_cast<float> (s.t.y ());
  t.tw = static_cast<float> (s.t.z ());
  return t;
}

// ------------------------------------------------------------------ scanline sampling

/** A triangle of a piece's tessellation: position a + s e1 + t e2 and parameters
  * uv + s du1 + t du2 for barycentric (s, t). */
struct Triangle
{
  Eigen::Vector3d a, e1, e2;
  Eigen::Vector2d uv, du1, du2;
  int patch = 0;
};

/** Every piece cut along its knots into cells of two triangles each (over the whole
  * parameter rectangle: the exact domain test is made at the hit). */
std::vector<Triangle>
tessellate (const std::vector<Patch>& patches)
{
  std::vector<Triangle> tris;
  for (std::size_t k = 0; k < patches.size (); ++k) {
    const Patch& p = patches[k];
    const std::vector<double> us = p.u_knots.empty () ? std::vector<double>{0.0, p.U} : p.u_knots;
    const std::vector<double> vs = p.v_knots.empty () ? std::vector<double>{0.0, p.V} : p.v_knots;
    std::vector<Eigen::Vector3d> x (us.size () * vs.size ());
    for (std::size_t j = 0; j < vs.size (); ++j)
      for (std::size_t i = 0; i < us.size (); ++i) {
        Sample s;
        p.eval (us[i], vs[j], s);
        x[j * us.size () + i] = s.p;
      }
    const auto add = [&] (std::size_t ia, std::size_t ib, std::size_t ic, const Eigen::Vector2d& qa,
                          const Eigen::Vector2d& qb, const Eigen::Vector2d& qc) {
      Triangle t;
      t.a = x[ia];
      t.e1 = x[ib] - x[ia];
      t.e2 = x[ic] - x[ia];
      if (t.e1.cross (t.e2).squaredNorm () <= 0.0)
        return; // degenerate (a pole of the dome)
      t.uv = qa;
      t.du1 = qb - qa;
      t.du2 = qc - qa;
      t.patch = static_cast<int> (k);
      tris.push_back (t);
    };
    for (std::size_t j = 0; j + 1 < vs.size (); ++j)
      for (std::size_t i = 0; i + 1 < us.size (); ++i) {
        const std::size_t i00 = j * us.size () + i, i10 = i00 + 1, i01 = i00 + us.size (), i11 = i01 + 1;
        const Eigen::Vector2d q00 (us[i], vs[j]), q10 (us[i + 1], vs[j]), q01 (us[i], vs[j + 1]),
            q11 (us[i + 1], vs[j + 1]);
        add (i00, i10, i11, q00, q10, q11);
        add (i00, i11, i01, q00, q11, q01);
      }
  }
  return tris;
}

/** A first hit: ray parameter, piece and its parameters. */
struct RayHit
{
  double t = std::numeric_limits<double>::infinity ();
  int patch = -1;
  double u = 0.0, v = 0.0;
  Eigen::Vector3d dir = Eigen::Vector3d::Zero (); // the ray's direction
};

/** On a curved piece, moves a hit from the tessellation onto the exact surface along its
  * ray: Newton on eval (u, v) = o + t d (finite-difference derivatives); kept only if it
  * converges inside the domain. Planar pieces are exact already. */
void
refineHit (const Patch& p, const Eigen::Vector3d& o, RayHit& h)
{
  if (p.u_knots.empty () && p.v_knots.empty ())
    return;
  double u = h.u, v = h.v, t = h.t;
  Sample s0, su, sv;
  for (int it = 0; it < 6; ++it) {
    const double du = (u + 1e-7 * p.U <= p.U ? 1.0 : -1.0) * 1e-7 * p.U;
    const double dv = (v + 1e-7 * p.V <= p.V ? 1.0 : -1.0) * 1e-7 * p.V;
    p.eval (u, v, s0);
    p.eval (u + du, v, su);
    p.eval (u, v + dv, sv);
    Eigen::Matrix3d J;
    J.col (0) = (su.p - s0.p) / du;
    J.col (1) = (sv.p - s0.p) / dv;
    J.col (2) = -h.dir;
    const Eigen::Vector3d delta = J.colPivHouseholderQr ().solve (-(s0.p - (o + t * h.dir)));
    if (!delta.allFinite ())
      return;
    u += delta.x ();
    v += delta.y ();
    t += delta.z ();
    if (delta.norm () < 1e-13 * (1.0 + std::abs (t)))
      break;
  }
  if (!(u >= 0.0 && u <= p.U && v >= 0.0 && v <= p.V) || (p.inside && !p.inside (u, v)))
    return;
  p.eval (u, v, s0);
  if ((s0.p - (o + t * h.dir)).norm () > 1e-9 * (1.0 + std::abs (t)) || std::abs (t - h.t) > 1e-3 * h.t)
    return;
  h.u = u;
  h.v = v;
  h.t = t;
}

/** A bounding volume hierarchy over triangles (median split on the longest axis, leaves
  * of at most 4). Holds its triangles; const queries are thread-safe. */
class TriangleBvh
{
public:
  TriangleBvh (std::vector<Triangle> tris, const std::vector<Patch>& patches)
    : tris_ (std::move (tris)), patches_ (patches)
  {
    order_.resize (tris_.size ());
    std::iota (order_.begin (), order_.end (), 0);
    centroids_.resize (tris_.size ());
    for (std::size_t i = 0; i < tris_.size (); ++i)
      centroids_[i] = tris_[i].a + (tris_[i].e1 + tris_[i].e2) / 3.0;
    if (!tris_.empty ())
      build (0, tris_.size ());
  }

  /** The nearest hit of o + t d (t > 0) whose parameters are inside their piece's domain. */
  bool
  firstHit (const Eigen::Vector3d& o, const Eigen::Vector3d& d, RayHit& hit) const
  {
    hit = RayHit ();
    if (nodes_.empty ())
      return false;
    const Eigen::Vector3d inv (1.0 / d.x (), 1.0 / d.y (), 1.0 / d.z ());
    int stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& n = nodes_[stack[--top]];
      if (!boxHit (n, o, inv, hit.t))
        continue;
      if (n.count > 0) {
        for (int k = n.first; k < n.first + n.count; ++k)
          triangleHit (tris_[order_[k]], o, d, hit);
        continue;
      }
      stack[top++] = n.left;
      stack[top++] = n.right;
    }
    return hit.patch >= 0;
  }

private:
  struct Node
  {
    Eigen::Vector3d lo, hi;
    int left = -1, right = -1, first = 0, count = 0;
  };

  int
  build (std::size_t begin, std::size_t end)
  {
    const int index = static_cast<int> (nodes_.size ());
    nodes_.emplace_back ();
    Eigen::Vector3d lo = Eigen::Vector3d::Constant (std::numeric_limits<double>::infinity ()), hi = -lo;
    Eigen::Vector3d clo = lo, chi = hi;
    for (std::size_t k = begin; k < end; ++k) {
      const Triangle& t = tris_[order_[k]];
      for (const Eigen::Vector3d& v : {t.a, Eigen::Vector3d (t.a + t.e1), Eigen::Vector3d (t.a + t.e2)}) {
        lo = lo.cwiseMin (v);
        hi = hi.cwiseMax (v);
      }
      clo = clo.cwiseMin (centroids_[order_[k]]);
      chi = chi.cwiseMax (centroids_[order_[k]]);
    }
    const double pad = 1e-9 * (1.0 + (hi - lo).norm ());
    nodes_[index].lo = lo - Eigen::Vector3d::Constant (pad);
    nodes_[index].hi = hi + Eigen::Vector3d::Constant (pad);
    if (end - begin <= 4) {
      nodes_[index].first = static_cast<int> (begin);
      nodes_[index].count = static_cast<int> (end - begin);
      return index;
    }
    int axis = 0;
    (chi - clo).maxCoeff (&axis);
    const std::size_t mid = (begin + end) / 2;
    std::nth_element (order_.begin () + begin, order_.begin () + mid, order_.begin () + end,
                      [this, axis] (int a, int b) { return centroids_[a][axis] < centroids_[b][axis]; });
    const int left = build (begin, mid);
    const int right = build (mid, end);
    nodes_[index].left = left;
    nodes_[index].right = right;
    return index;
  }

  static bool
  boxHit (const Node& n, const Eigen::Vector3d& o, const Eigen::Vector3d& inv, double t_max)
  {
    double t0 = 0.0, t1 = t_max;
    for (int k = 0; k < 3; ++k) {
      double a = (n.lo[k] - o[k]) * inv[k], b = (n.hi[k] - o[k]) * inv[k];
      if (std::isnan (a) || std::isnan (b))
        continue; // the ray runs in a slab's plane: keep the box (conservative)
      if (a > b)
        std::swap (a, b);
      t0 = std::max (t0, a);
      t1 = std::min (t1, b);
      if (t0 > t1)
        return false;
    }
    return true;
  }

  /** Möller–Trumbore, both sides, with a small tolerance on the edges; the hit counts if
    * its interpolated parameters are inside the piece. */
  void
  triangleHit (const Triangle& tr, const Eigen::Vector3d& o, const Eigen::Vector3d& d, RayHit& hit) const
  {
    constexpr double eps = 1e-10;
    const Eigen::Vector3d pv = d.cross (tr.e2);
    const double det = tr.e1.dot (pv);
    if (det == 0.0)
      return;
    const double inv = 1.0 / det;
    const Eigen::Vector3d sv = o - tr.a;
    double b1 = sv.dot (pv) * inv;
    if (b1 < -eps || b1 > 1.0 + eps)
      return;
    const Eigen::Vector3d qv = sv.cross (tr.e1);
    double b2 = d.dot (qv) * inv;
    if (b2 < -eps || b1 + b2 > 1.0 + eps)
      return;
    const double t = tr.e2.dot (qv) * inv;
    if (!(t > 1e-9) || t >= hit.t)
      return;
    b1 = std::clamp (b1, 0.0, 1.0);
    b2 = std::clamp (b2, 0.0, 1.0 - b1);
    const Patch& p = patches_[tr.patch];
    const Eigen::Vector2d q = tr.uv + b1 * tr.du1 + b2 * tr.du2;
    const double u = std::clamp (q.x (), 0.0, p.U), v = std::clamp (q.y (), 0.0, p.V);
    if (p.inside && !p.inside (u, v))
      return;
    hit.t = t;
    hit.patch = tr.patch;
    hit.u = u;
    hit.v = v;
  }

  std::vector<Triangle> tris_;
  const std::vector<Patch>& patches_;
  std::vector<int> order_;
  std::vector<Eigen::Vector3d> centroids_;
  std::vector<Node> nodes_;
};

/** Azimuth and elevation of a direction in the station's frame. */
Eigen::Vector2d
stationAngles (const ScanStation& st, const Eigen::Vector3d& d)
{
  const double f = d.dot (st.forward), r = d.dot (st.right), u = d.dot (st.up);
  return Eigen::Vector2d (std::atan2 (r, f), std::atan2 (u, std::hypot (f, r)));
}

Eigen::Vector3d
stationRay (const ScanStation& st, double phi, double theta)
{
  return std::cos (theta) * (std::cos (phi) * st.forward + std::sin (phi) * st.right) + std::sin (theta) * st.up;
}

/** Exactly n samples as a terrestrial laser station at g.station sees the scene (see
  * scenes.h): a regular azimuth × elevation grid of jittered rays, first hits only, the
  * step chosen for ≥ n hits and then n of them kept at random, in scan order. */
std::vector<Sample>
scanlineSample (const Geometry& g, std::size_t n, Random& rng, ScanStation& st)
{
  st = ScanStation ();
  st.position = g.station;
  st.up = g.up.normalized ();
  const Eigen::Vector3d centre = 0.5 * (g.bbox_min + g.bbox_max) - st.position;
  st.forward = (centre - centre.dot (st.up) * st.up).normalized ();
  st.right = st.forward.cross (st.up);
  st.jitter = kScanJitter;

  std::vector<Triangle> tris = tessellate (g.patches);
  // Angular window: the angles of every piece, densely (an edge's extreme elevation can
  // be inside it), with a margin.
  double phi0 = 1e30, phi1 = -1e30, th0 = 1e30, th1 = -1e30;
  {
    const double diag = (g.bbox_max - g.bbox_min).norm ();
    for (const auto& tr : tris) {
      const double len = std::max ({tr.e1.norm (), tr.e2.norm (), (tr.e2 - tr.e1).norm ()});
      const int m = std::clamp (static_cast<int> (std::ceil (len / (0.01 * diag))), 1, 100);
      for (int i = 0; i <= m; ++i)
        for (int j = 0; i + j <= m; ++j) {
          const Eigen::Vector3d x = tr.a + (double (i) / m) * tr.e1 + (double (j) / m) * tr.e2;
          const Eigen::Vector2d a = stationAngles (st, (x - st.position).normalized ());
          phi0 = std::min (phi0, a.x ());
          phi1 = std::max (phi1, a.x ());
          th0 = std::min (th0, a.y ());
          th1 = std::max (th1, a.y ());
        }
    }
    const double mp = 0.01 * (phi1 - phi0) + 1e-4, mt = 0.01 * (th1 - th0) + 1e-4;
    phi0 -= mp;
    phi1 += mp;
    th0 -= mt;
    th1 += mt;
  }
  const TriangleBvh bvh (std::move (tris), g.patches);
  // Pilot: the fraction of the window that hits the scene.
  double fraction = 0.0;
  {
    constexpr int m = 160;
    std::size_t hits = 0;
    RayHit h;
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < m; ++i)
        hits += bvh.firstHit (
            st.position, stationRay (st, phi0 + (i + 0.5) * (phi1 - phi0) / m, th0 + (j + 0.5) * (th1 - th0) / m), h);
    fraction = static_cast<double> (hits) / (m * m);
    if (hits == 0)
      throw StageError ("synth: the scan station sees nothing of the scene");
  }
  double step = std::sqrt (fraction * (phi1 - phi0) * (th1 - th0) / (kScanOversample * static_cast<double> (n)));
  std::vector<RayHit> hits;
  for (int attempt = 0;; ++attempt) {
    if (attempt == 60 || step < 1e-9 * (phi1 - phi0))
      throw StageError ("synth: the scan grid cannot reach the requested number of points");
    st.step = step;
    st.azimuth0 = phi0 - rng.uniform () * step;
    st.elevation0 = th0 - rng.uniform () * step;
    st.columns = static_cast<long long> (std::floor ((phi1 - st.azimuth0) / step)) + 1;
    st.rows = static_cast<long long> (std::floor ((th1 - st.elevation0) / step)) + 1;
    const long long rays = st.columns * st.rows;
    if (rays > 40 * static_cast<long long> (SceneOptions::kMaxPoints))
      throw StageError ("synth: the scan grid would need too many rays");
    std::vector<double> jitter (2 * static_cast<std::size_t> (rays));
    for (auto& x : jitter)
      x = (2.0 * rng.uniform () - 1.0) * kScanJitter * step;
    std::vector<RayHit> all (static_cast<std::size_t> (rays));
    const ScanStation& cst = st;
    const std::vector<Patch>& patches = g.patches;
#pragma omp parallel for schedule(dynamic, 1024) default(none) shared(all, jitter, cst, bvh, rays, patches)
    for (long long r = 0; r < rays; ++r) {
      const long long row = r / cst.columns, col = r % cst.columns;
      const double phi = cst.azimuth0 + col * cst.step + jitter[2 * r];
      const double theta = cst.elevation0 + row * cst.step + jitter[2 * r + 1];
      const Eigen::Vector3d dir = stationRay (cst, phi, theta);
      if (!bvh.firstHit (cst.position, dir, all[r]))
        continue;
      all[r].dir = dir;
      // Every surface is the boundary of a solid, so a first hit from behind means the ray
      // slipped through a crack of the tessellation where two pieces meet: no return.
      Sample s;
      patches[all[r].patch].eval (all[r].u, all[r].v, s);
      if (s.n.dot (dir) >= 0.0)
        all[r].patch = -1;
    }
    hits.clear ();
    for (const auto& h : all)
      if (h.patch >= 0)
        hits.push_back (h);
    st.num_hits = hits.size ();
    if (hits.size () >= n)
      break;
    step *= hits.empty () ? 0.5 : 0.995 * std::sqrt (static_cast<double> (hits.size ()) / (kScanOversample * n));
  }
  // Keep n of the hits: drop a random subset, keep the scan order of the rest.
  std::vector<char> drop (hits.size (), 0);
  {
    std::vector<std::size_t> idx (hits.size ());
    std::iota (idx.begin (), idx.end (), std::size_t (0));
    for (std::size_t i = 0; i < hits.size () - n; ++i) {
      std::swap (idx[i], idx[i + rng.index (idx.size () - i)]);
      drop[idx[i]] = 1;
    }
  }
  std::vector<Sample> out;
  out.reserve (n);
  for (std::size_t i = 0; i < hits.size (); ++i)
    if (!drop[i]) {
      const Patch& p = g.patches[hits[i].patch];
      refineHit (p, st.position, hits[i]);
      Sample s;
      p.eval (hits[i].u, hits[i].v, s);
      out.push_back (s);
    }
  return out;
}

} // namespace

// ------------------------------------------------------------------ shapes

Eigen::Vector3d
WindowShape::templateToLocal (const Eigen::Vector3d& t) const
{
  const double hs = straightHeight ();
  const double y = t.y () <= 1.0 ? t.y () * hs : hs + (t.y () - 1.0) * width;
  return Eigen::Vector3d (t.x () * width, y, -t.z () * depth);
}

Eigen::Vector3d
WindowShape::localToTemplate (const Eigen::Vector3d& p) const
{
  const double hs = straightHeight ();
  const double tv = p.y () <= hs ? p.y () / hs : 1.0 + (p.y () - hs) / width;
  return Eigen::Vector3d (p.x () / width, tv, -p.z () / depth);
}

double
WindowShape::distance (const Eigen::Vector3d& p) const
{
  const double r = 0.5 * width, hs = straightHeight ();
  const Eigen::Vector2d q (p.x (), p.y ());
  const bool inside = (std::abs (q.x ()) <= r && q.y () >= 0.0 && q.y () <= hs) ||
                      (q.y () > hs && q.x () * q.x () + (q.y () - hs) * (q.y () - hs) <= r * r);
  double d_outline = std::min ({segmentDistance<2> (q, Eigen::Vector2d (-r, 0.0), Eigen::Vector2d (r, 0.0)),
                                segmentDistance<2> (q, Eigen::Vector2d (r, 0.0), Eigen::Vector2d (r, hs)),
                                segmentDistance<2> (q, Eigen::Vector2d (-r, hs), Eigen::Vector2d (-r, 0.0))});
  const Eigen::Vector2d v = q - Eigen::Vector2d (0.0, hs);
  if (v.y () >= 0.0)
    d_outline = std::min (d_outline, std::abs (v.norm () - r));
  const double dz_reveal = p.z () > 0.0 ? p.z () : (p.z () < -depth ? -depth - p.z () : 0.0);
  const double d_reveal = std::hypot (d_outline, dz_reveal);
  const double d_glass = inside ? std::abs (p.z () + depth) : std::hypot (d_outline, p.z () + depth);
  return std::min (d_reveal, d_glass);
}

Eigen::Vector3d
KeyShape::templateToLocal (const Eigen::Vector3d& t) const
{
  const double s = t.z ();
  return Eigen::Vector3d (t.x () * 2.0 * (0.5 * width - taper * s), t.y () * 2.0 * (0.5 * depth - taper * s),
                          s * height);
}

Eigen::Vector3d
KeyShape::localToTemplate (const Eigen::Vector3d& p) const
{
  const double s = p.z () / height;
  return Eigen::Vector3d (p.x () / (2.0 * (0.5 * width - taper * s)), p.y () / (2.0 * (0.5 * depth - taper * s)), s);
}

double
KeyShape::distance (const Eigen::Vector3d& p) const
{
  const double a0 = 0.5 * width, b0 = 0.5 * depth, a1 = a0 - taper, b1 = b0 - taper, H = height;
  const Eigen::Vector3d B[4] = {{-a0, -b0, 0}, {a0, -b0, 0}, {a0, b0, 0}, {-a0, b0, 0}};
  const Eigen::Vector3d T[4] = {{-a1, -b1, H}, {a1, -b1, H}, {a1, b1, H}, {-a1, b1, H}};
  double d = convexPolygonDistance (p, {T[0], T[1], T[2], T[3]});
  for (int i = 0; i < 4; ++i) {
    const int j = (i + 1) % 4;
    d = std::min (d, convexPolygonDistance (p, {B[i], B[j], T[j], T[i]}));
  }
  return d;
}

namespace
{

/** The piecewise-linear map through (X[k], T[k]), k = 0..3 (X increasing), extended
  * linearly beyond the ends. */
double
piecewise (double x, const double (&X)[4], const double (&T)[4])
{
  const int k = x < X[1] ? 0 : (x < X[2] ? 1 : 2);
  return T[k] + (x - X[k]) * (T[k + 1] - T[k]) / (X[k + 1] - X[k]);
}

void
mullionKnots (const MullionShape& s, double (&X)[4], double (&TU)[4], double (&Y)[4], double (&TV)[4])
{
  const double w2 = 0.5 * s.width, xb = 0.5 * s.bar_width, yt = s.transom * s.height;
  const double x[4] = {-w2, -xb, xb, w2}, tu[4] = {-0.5, -MullionShape::kBarU, MullionShape::kBarU, 0.5};
  const double y[4] = {0.0, yt - xb, yt + xb, s.height};
  const double tv[4] = {0.0, s.transom - MullionShape::kBarV, s.transom + MullionShape::kBarV, 1.0};
  std::copy (x, x + 4, X);
  std::copy (tu, tu + 4, TU);
  std::copy (y, y + 4, Y);
  std::copy (tv, tv + 4, TV);
}

} // namespace

Eigen::Vector3d
MullionShape::templateToLocal (const Eigen::Vector3d& t) const
{
  double X[4], TU[4], Y[4], TV[4];
  mullionKnots (*this, X, TU, Y, TV);
  return Eigen::Vector3d (piecewise (t.x (), TU, X), piecewise (t.y (), TV, Y), -t.z () * depth);
}

Eigen::Vector3d
MullionShape::localToTemplate (const Eigen::Vector3d& p) const
{
  double X[4], TU[4], Y[4], TV[4];
  mullionKnots (*this, X, TU, Y, TV);
  return Eigen::Vector3d (piecewise (p.x (), X, TU), piecewise (p.y (), Y, TV), -p.z () / depth);
}

double
MullionShape::distance (const Eigen::Vector3d& p) const
{
  double d = std::numeric_limits<double>::infinity ();
  for (const auto& r : mullionFaces (*this))
    d = std::min (d, rectDistance (r, p));
  return d;
}

double
OrnamentShape::inradius () const
{
  return a * b / std::hypot (a, b);
}

Eigen::Vector3d
OrnamentShape::templateToLocal (const Eigen::Vector3d& t) const
{
  const double k = 1.0 - t.z () * bevel / inradius ();
  return Eigen::Vector3d (2.0 * a * k * t.x (), 2.0 * b * k * t.y (), t.z () * relief);
}

Eigen::Vector3d
OrnamentShape::localToTemplate (const Eigen::Vector3d& p) const
{
  const double s = p.z () / relief, k = 1.0 - s * bevel / inradius ();
  return Eigen::Vector3d (p.x () / (2.0 * a * k), p.y () / (2.0 * b * k), s);
}

Eigen::Vector3d
SphereBend::localToWorld (const Eigen::Vector3d& l) const
{
  return centre + (radius + l.z ()) * (frame * Eigen::Vector3d (l.x (), l.y (), radius).normalized ());
}

Eigen::Vector3d
SphereBend::worldToLocal (const Eigen::Vector3d& p) const
{
  const Eigen::Vector3d v = frame.transpose () * (p - centre);
  if (!(v.z () > 0.0))
    return Eigen::Vector3d (kNaN, kNaN, kNaN);
  return Eigen::Vector3d (radius * v.x () / v.z (), radius * v.y () / v.z (), v.norm () - radius);
}

Eigen::Matrix3d
SphereBend::jacobian (const Eigen::Vector3d& l) const
{
  const Eigen::Vector3d w (l.x (), l.y (), radius);
  const double len = w.norm ();
  const Eigen::Vector3d n = w / len;
  const Eigen::Matrix3d P = (Eigen::Matrix3d::Identity () - n * n.transpose ()) * ((radius + l.z ()) / len);
  Eigen::Matrix3d J;
  J.col (0) = P.col (0);
  J.col (1) = P.col (1);
  J.col (2) = n;
  return frame * J;
}

// ------------------------------------------------------------------ Instance

Eigen::Vector3d
Instance::templateToWorld (const Eigen::Vector3d& t) const
{
  switch (kind) {
  case InstanceKind::Window:
    return origin + window.templateToLocal (t);
  case InstanceKind::Key:
    return origin + key.templateToLocal (t);
  case InstanceKind::MullionWindow:
    return origin + mullion.templateToLocal (t);
  case InstanceKind::Ornament:
    return bend.localToWorld (ornament.templateToLocal (t));
  }
  return Eigen::Vector3d (kNaN, kNaN, kNaN);
}

Eigen::Vector3d
Instance::worldToTemplate (const Eigen::Vector3d& p) const
{
  switch (kind) {
  case InstanceKind::Window:
    return window.localToTemplate (p - origin);
  case InstanceKind::Key:
    return key.localToTemplate (p - origin);
  case InstanceKind::MullionWindow:
    return mullion.localToTemplate (p - origin);
  case InstanceKind::Ornament:
    return ornament.localToTemplate (bend.worldToLocal (p));
  }
  return Eigen::Vector3d (kNaN, kNaN, kNaN);
}

double
Instance::distanceToSurface (const Eigen::Vector3d& p) const
{
  switch (kind) {
  case InstanceKind::Window:
    return window.distance (p - origin);
  case InstanceKind::Key:
    return key.distance (p - origin);
  case InstanceKind::MullionWindow:
    return mullion.distance (p - origin);
  case InstanceKind::Ornament: {
    double d = std::numeric_limits<double>::infinity ();
    for (const auto& f : ornamentFaces (ornament))
      d = std::min (d, bentFaceDistance (f, bend, p));
    return d;
  }
  }
  return kNaN;
}

ordered_json
Instance::toJson () const
{
  ordered_json v = ordered_json::object ();
  v["id"] = id;
  v["class"] = class_name;
  v["group"] = group;
  v["latent"] = ordered_json (latent);
  v["diagonal"] = diagonal;
  v["num_points"] = num_points;
  v["num_hole_points"] = num_hole_points;
  ordered_json T = ordered_json::array ();
  for (int r = 0; r < 4; ++r) {
    std::vector<double> row (4, 0.0);
    if (r < 3) {
      for (int c = 0; c < 3; ++c)
        row[c] = axes (r, c);
      row[3] = origin[r];
    }
    else
      row[3] = 1.0;
    T.push_back (ordered_json (row));
  }
  v["transform"] = T;
  v["bbox_min"] = vec3 (bbox_min);
  v["bbox_max"] = vec3 (bbox_max);
  ordered_json shape = ordered_json::object ();
  if (kind == InstanceKind::Window) {
    shape["width"] = window.width;
    shape["height"] = window.height;
    shape["depth"] = window.depth;
    shape["straight_height"] = window.straightHeight ();
    v["shape"] = shape;
    v["floor"] = row;
    v["column"] = column;
    if (facade >= 0)
      v["facade"] = facade;
  }
  else if (kind == InstanceKind::Key) {
    shape["width"] = key.width;
    shape["depth"] = key.depth;
    shape["height"] = key.height;
    shape["taper"] = key.taper;
    v["shape"] = shape;
    v["row"] = row;
    v["column"] = column;
    v["width_units"] = width_units;
  }
  else if (kind == InstanceKind::MullionWindow) {
    shape["width"] = mullion.width;
    shape["height"] = mullion.height;
    shape["depth"] = mullion.depth;
    shape["bar_width"] = mullion.bar_width;
    shape["bar_depth"] = mullion.bar_depth;
    shape["transom"] = mullion.transom;
    v["shape"] = shape;
    v["floor"] = row;
    v["column"] = column;
  }
  else {
    shape["a"] = ornament.a;
    shape["b"] = ornament.b;
    shape["relief"] = ornament.relief;
    shape["bevel"] = ornament.bevel;
    shape["dome_centre"] = vec3 (bend.centre);
    shape["dome_radius"] = bend.radius;
    v["shape"] = shape;
    v["ring"] = row;
    v["column"] = column;
    v["turn"] = turn;
    v["latitude"] = latitude;
    v["longitude"] = longitude;
  }
  return v;
}

// ------------------------------------------------------------------ options, scenes

std::vector<std::string>
samplingNames ()
{
  return {"random", "grid", "scanline"};
}

std::vector<std::string>
sceneNames ()
{
  return {"facade", "keyboard", "mullions", "ornaments", "street"};
}

std::string
sceneDescription (const std::string& name)
{
  if (name == "facade")
    return "22 x 13 wall, 3 x 5 recessed arched windows (latent: width, height), a door and a cornice";
  if (name == "keyboard")
    return "15.8 x 5.8 plate with 62 tapered keys of 5 widths and 2 cap heights (latent: width, height)";
  if (name == "mullions")
    return "16 x 8 wall on a plinth, 2 x 5 recessed rectangular windows with a raised mullion-and-transom cross "
           "(latent: width, height) and a sign panel";
  if (name == "ornaments")
    return "apse (drum, band, semi-dome of radius 4) against a 13 x 8.5 wall, 11 bevelled rhombus tiles bent onto "
           "the dome, each turned its own way (latent: half-diagonals a, b)";
  if (name == "street")
    return "264 x 13 street of 12 facades side by side, each with its own 3 x 5 recessed arched windows (latent: "
           "width, height), door and cornice";
  return "";
}

int
sceneInstanceCount (const std::string& name)
{
  if (name == "facade")
    return kFloors * kColumns;
  if (name == "keyboard") {
    int n = 0;
    for (const auto& r : keyboardRows ())
      n += static_cast<int> (r.size ());
    return n;
  }
  if (name == "mullions")
    return kMFloors * kMColumns;
  if (name == "ornaments") {
    int n = 0;
    for (const auto& r : ornamentRings ())
      n += static_cast<int> (r.second.size ());
    return n;
  }
  if (name == "street")
    return kFacades * kFacadeWindows;
  return 0;
}

std::string
SceneOptions::check () const
{
  const auto names = sceneNames ();
  if (std::find (names.begin (), names.end (), scene) == names.end ()) {
    std::string known;
    for (const auto& n : names)
      known += (known.empty () ? "" : ", ") + n;
    return "unknown scene '" + scene + "' (known: " + known + ")";
  }
  const auto samplings = samplingNames ();
  if (std::find (samplings.begin (), samplings.end (), sampling) == samplings.end ()) {
    std::string known;
    for (const auto& n : samplings)
      known += (known.empty () ? "" : ", ") + n;
    return "unknown sampling '" + sampling + "' (known: " + known + ")";
  }
  if (num_points <= 0)
    return "--points must be positive (got " + std::to_string (num_points) + ")";
  if (num_points > kMaxPoints)
    return "--points must be at most " + std::to_string (kMaxPoints) + " (got " + std::to_string (num_points) + ")";
  if (!std::isfinite (noise) || noise < 0.0 || noise >= 1.0)
    return "--noise must be in [0, 1) (a fraction of the longest bounding-box side; got " + json::formatNumber (noise) +
           ")";
  if (!std::isfinite (hole) || hole < 0.0 || hole >= 1.0)
    return "--hole must be in [0, 1) (got " + json::formatNumber (hole) + ")";
  if (seed > (std::uint64_t (1) << 53))
    return "--seed must be in [0, 2^53]";
  const int k = sceneInstanceCount (scene);
  if (hole_instance < 0 || hole_instance > k)
    return "--hole-instance must be in [1, " + std::to_string (k) + "] for scene '" + scene + "' (got " +
           std::to_string (hole_instance) + ")";
  return "";
}

Scene
generateScene (const SceneOptions& options)
{
  const std::string problem = options.check ();
  if (!problem.empty ())
    throw ParameterError (problem);

  Geometry g = buildGeometry (options.scene, options.seed);
  const std::size_t N = static_cast<std::size_t> (options.num_points);

  // Clean samples.
  std::vector<Sample> samples;
  samples.reserve (N);
  Scene scene;
  {
    Random rng (streamSeed (options.seed, kSamplingStream));
    if (options.sampling == "scanline")
      samples = scanlineSample (g, N, rng, scene.scanner);
    else {
      const bool grid = options.sampling == "grid";
      const auto counts = grid ? allocate (g.patches, N) : drawCounts (g.patches, N, rng);
      for (std::size_t i = 0; i < g.patches.size (); ++i) {
        const Patch& p = g.patches[i];
        if (grid)
          (p.density ? samplePatchGridWeighted : samplePatch) (p, counts[i], rng, samples);
        else
          samplePatchRandom (p, counts[i], rng, samples);
      }
    }
  }

  scene.options = options;
  scene.bbox_min = g.bbox_min;
  scene.bbox_max = g.bbox_max;
  scene.bbox_diagonal = (g.bbox_max - g.bbox_min).norm ();
  scene.longest_side = (g.bbox_max - g.bbox_min).maxCoeff ();
  scene.noise_sigma = options.noise * scene.longest_side;

  // Noise, one Gaussian triple per sample in sample order (whether kept or not).
  std::vector<Eigen::Vector3d> noisy (samples.size ());
  {
    Random rng (streamSeed (options.seed, kNoiseStream));
    for (std::size_t i = 0; i < samples.size (); ++i) {
      noisy[i] = samples[i].p;
      if (scene.noise_sigma > 0.0) {
        const double gx = rng.gaussian (), gy = rng.gaussian (), gz = rng.gaussian ();
        noisy[i] += scene.noise_sigma * Eigen::Vector3d (gx, gy, gz);
      }
    }
  }

  // Hole: a geodesic disc on one instance.
  std::vector<char> removed (samples.size (), 0);
  if (options.hole > 0.0 && !g.instances.empty ()) {
    Random rng (streamSeed (options.seed, kHoleStream));
    const int target =
        options.hole_instance > 0 ? options.hole_instance : 1 + static_cast<int> (rng.index (g.instances.size ()));
    std::vector<std::size_t> members;
    std::vector<Eigen::Vector3d> pts;
    for (std::size_t i = 0; i < samples.size (); ++i)
      if (samples[i].instance == target) {
        members.push_back (i);
        pts.push_back (samples[i].p);
      }
    scene.hole_instance = target;
    if (members.size () >= 2) {
      auto m = static_cast<std::size_t> (std::llround (options.hole * static_cast<double> (members.size ())));
      m = std::clamp<std::size_t> (m, 1, members.size () - 1);
      const std::size_t seed_index = rng.index (members.size ());
      scene.hole_seed = pts[seed_index];
      for (const auto i : growHole (pts, seed_index, m))
        removed[members[i]] = 1;
    }
  }

  // Output clouds.
  scene.instances = g.instances;
  for (auto& inst : scene.instances)
    inst.num_points = inst.num_hole_points = 0;
  scene.cloud.reserve (samples.size ());
  scene.truth.reserve (samples.size ());
  for (std::size_t i = 0; i < samples.size (); ++i) {
    const Sample& s = samples[i];
    if (removed[i]) {
      scene.hole.push_back (truthPoint (s));
      ++scene.instances[s.instance - 1].num_hole_points;
      continue;
    }
    pcl::PointNormal p;
    p.x = static_cast<float> (noisy[i].x ());
    p.y = static_cast<float> (noisy[i].y ());
    p.z = static_cast<float> (noisy[i].z ());
    p.data[3] = 1.0f;
    p.normal_x = static_cast<float> (s.n.x ());
    p.normal_y = static_cast<float> (s.n.y ());
    p.normal_z = static_cast<float> (s.n.z ());
    p.data_n[3] = 0.0f;
    p.curvature = 0.0f;
    scene.cloud.push_back (p);
    scene.truth.push_back (truthPoint (s));
    if (s.instance > 0)
      ++scene.instances[s.instance - 1].num_points;
    else
      ++scene.num_background_points;
  }
  for (auto* c : {&scene.truth, &scene.hole}) {
    c->width = static_cast<std::uint32_t> (c->size ());
    c->height = 1;
    c->is_dense = false; // template coordinates are NaN on the background
  }
  scene.cloud.width = static_cast<std::uint32_t> (scene.cloud.size ());
  scene.cloud.height = 1;
  scene.cloud.is_dense = true;
  return scene;
}

ordered_json
Scene::toJson () const
{
  ordered_json v = ordered_json::object ();
  v["scene"] = options.scene;
  v["description"] = sceneDescription (options.scene);
  ordered_json opt = ordered_json::object ();
  opt["points"] = options.num_points;
  opt["noise"] = options.noise;
  opt["hole"] = options.hole;
  opt["seed"] = static_cast<unsigned long long> (options.seed);
  opt["sampling"] = options.sampling;
  opt["hole_instance"] = options.hole_instance > 0 ? ordered_json (options.hole_instance) : ordered_json ();
  v["options"] = opt;
  v["num_points"] = cloud.size ();
  v["num_background_points"] = num_background_points;
  v["num_hole_points"] = hole.size ();
  v["bbox_min"] = vec3 (bbox_min);
  v["bbox_max"] = vec3 (bbox_max);
  v["bbox_diagonal"] = bbox_diagonal;
  v["longest_side"] = longest_side;
  v["noise_sigma"] = noise_sigma;

  ordered_json group = ordered_json::object ();
  group["id"] = 0;
  ordered_json names = ordered_json::array ();
  if (options.scene == "facade" || options.scene == "street") {
    group["class"] = "window";
    names.push_back ("width");
    names.push_back ("height");
    group["template"] = "window local frame: origin bottom centre of the opening on the wall plane, x right, y up, "
                        "z out of the wall; h_s = h - w/2; tu = x/w; tv = y/h_s if y <= h_s else 1 + (y - h_s)/w; "
                        "tw = -z/d";
  }
  else if (options.scene == "mullions") {
    group["class"] = "mullion_window";
    names.push_back ("width");
    names.push_back ("height");
    group["template"] = "window local frame: origin bottom centre of the opening on the wall plane, x right, y up, "
                        "z out of the wall; piecewise linear: tu(x) through (-w/2, -1/2), (-b/2, -0.055), "
                        "(b/2, 0.055), (w/2, 1/2); tv(y) through (0, 0), (0.62 h - b/2, 0.58), "
                        "(0.62 h + b/2, 0.66), (h, 1); tw = -z/d";
  }
  else if (options.scene == "ornaments") {
    group["class"] = "ornament";
    names.push_back ("a");
    names.push_back ("b");
    group["template"] = "tile local frame: origin footprint centre on the dome, x and y the tile's axes in the "
                        "tangent plane, z the height above the dome; world = C + (R + z) Q (x, y, R)/|(x, y, R)| "
                        "(Q = transform's rotation); r = ab/sqrt(a^2 + b^2), k = 1 - tw t/r; tw = z/H; "
                        "tu = x/(2 a k); tv = y/(2 b k)";
  }
  else {
    group["class"] = "key";
    names.push_back ("width");
    names.push_back ("height");
    group["template"] = "key local frame: origin footprint centre on the plate, x across the width, y across the "
                        "depth, z up; a(s) = W/2 - t s, b(s) = D/2 - t s; tw = z/H; tu = x/(2 a(tw)); "
                        "tv = y/(2 b(tw))";
  }
  group["dimension"] = 2;
  group["latent_names"] = names;
  group["num_instances"] = instances.size ();
  ordered_json groups = ordered_json::array ();
  groups.push_back (group);
  v["groups"] = groups;

  ordered_json insts = ordered_json::array ();
  for (const auto& inst : instances)
    insts.push_back (inst.toJson ());
  v["instances"] = insts;

  if (hole_instance > 0) {
    ordered_json h = ordered_json::object ();
    h["instance"] = hole_instance;
    h["fraction"] = options.hole;
    h["num_points"] = hole.size ();
    h["seed_point"] = vec3 (hole_seed);
    v["hole"] = h;
  }
  else
    v["hole"] = ordered_json ();
  if (options.sampling == "scanline") {
    ordered_json st = ordered_json::object ();
    st["position"] = vec3 (scanner.position);
    st["up"] = vec3 (scanner.up);
    st["forward"] = vec3 (scanner.forward);
    st["right"] = vec3 (scanner.right);
    st["step"] = scanner.step;
    st["azimuth0"] = scanner.azimuth0;
    st["elevation0"] = scanner.elevation0;
    st["jitter"] = scanner.jitter;
    st["columns"] = scanner.columns;
    st["rows"] = scanner.rows;
    st["num_hits"] = scanner.num_hits;
    v["scanner"] = st;
  }
  return v;
}

} // namespace synth
} // namespace pcl_subsym
