/*
 * pcl_subsym — synthetic scenes with ground truth (see include/pcl_subsym/synth/scenes.h).
 */
#include <pcl_subsym/synth/scenes.h>

#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <queue>
#include <random>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace pcl_subsym
{
namespace synth
{

namespace
{

constexpr double kPi = 3.14159265358979323846;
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

/** Deterministic random numbers: std::mt19937_64 (bit-exact by the standard) with our
  * own transforms (std::*_distribution differ between standard libraries). */
class Random
{
public:
  explicit Random (std::uint64_t seed) : engine_ (seed) {}

  /** Uniform in [0, 1). */
  double
  uniform () { return static_cast<double> (engine_ () >> 11) * 0x1.0p-53; }

  double
  uniform (double a, double b) { return a + (b - a) * uniform (); }

  /** Standard normal, Box–Muller, both values used. */
  double
  gaussian ()
  {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = uniform ();
    while (u1 <= 0.0)
      u1 = uniform ();
    const double u2 = uniform ();
    const double mag = std::sqrt (-2.0 * std::log (u1));
    spare_ = mag * std::sin (2.0 * kPi * u2);
    has_spare_ = true;
    return mag * std::cos (2.0 * kPi * u2);
  }

  /** Uniform integer in [0, n), n ≥ 1, without modulo bias. */
  std::size_t
  index (std::size_t n)
  {
    const std::uint64_t range = static_cast<std::uint64_t> (n);
    const std::uint64_t limit = std::numeric_limits<std::uint64_t>::max () -
                                std::numeric_limits<std::uint64_t>::max () % range;
    std::uint64_t x = engine_ ();
    while (x >= limit)
      x = engine_ ();
    return static_cast<std::size_t> (x % range);
  }

private:
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

// ------------------------------------------------------------------ geometry helpers

double
segmentDistance2D (const Eigen::Vector2d& q, const Eigen::Vector2d& a, const Eigen::Vector2d& b)
{
  const Eigen::Vector2d ab = b - a;
  const double len2 = ab.squaredNorm ();
  const double f = len2 > 0.0 ? std::clamp ((q - a).dot (ab) / len2, 0.0, 1.0) : 0.0;
  return (q - (a + f * ab)).norm ();
}

double
segmentDistance3D (const Eigen::Vector3d& q, const Eigen::Vector3d& a, const Eigen::Vector3d& b)
{
  const Eigen::Vector3d ab = b - a;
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
    d = std::min (d, segmentDistance3D (q, v[i], v[(i + 1) % v.size ()]));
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
  length () const { return length_; }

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
  * (restricted by `inside`): a uniform density in (u, v) is uniform on the surface. */
struct Patch
{
  double U = 0.0, V = 0.0;
  double area = 0.0;
  int instance = 0;
  std::function<bool (double, double)> inside; // empty: the whole rectangle
  std::function<void (double, double, Sample&)> eval;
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
  p.eval = [path, left_normal, o, A, B, E, instance, tmpl] (double u, double v, Sample& s) {
    Eigen::Vector2d q, tan;
    path.eval (u, q, tan);
    const Eigen::Vector2d n2 = left_normal ? Eigen::Vector2d (-tan.y (), tan.x ()) : Eigen::Vector2d (tan.y (), -tan.x ());
    s.p = o + q.x () * A + q.y () * B + v * E;
    s.n = (n2.x () * A + n2.y () * B).normalized ();
    s.instance = instance;
    s.t = tmpl ? tmpl (q, v) : Eigen::Vector3d (kNaN, kNaN, kNaN);
  };
  return p;
}

/** Exactly n samples on a patch: a jittered grid of cell area = area / n in the (u, v)
  * rectangle, clipped to the domain, then topped up or thinned at random to n. */
void
samplePatch (const Patch& patch, std::size_t n, Random& rng, std::vector<Sample>& out)
{
  if (n == 0)
    return;
  const double h = std::sqrt (patch.area / static_cast<double> (n));
  const double ox = rng.uniform () * h, oy = rng.uniform () * h;
  const long long nx = static_cast<long long> (std::ceil ((patch.U + ox) / h));
  const long long ny = static_cast<long long> (std::ceil ((patch.V + oy) / h));
  std::vector<Eigen::Vector2d> uv;
  uv.reserve (n + n / 8 + 16);
  const auto accept = [&] (double u, double v) {
    return u >= 0.0 && u <= patch.U && v >= 0.0 && v <= patch.V && (!patch.inside || patch.inside (u, v));
  };
  for (long long j = 0; j < ny; ++j)
    for (long long i = 0; i < nx; ++i) {
      const double u = (static_cast<double> (i) + 0.5 + kJitter * (rng.uniform () - 0.5)) * h - ox;
      const double v = (static_cast<double> (j) + 0.5 + kJitter * (rng.uniform () - 0.5)) * h - oy;
      if (accept (u, v))
        uv.emplace_back (u, v);
    }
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
  std::size_t attempts = 0;
  while (uv.size () < n) { // top up with uniform samples of the domain
    const double u = rng.uniform () * patch.U, v = rng.uniform () * patch.V;
    if (accept (u, v))
      uv.emplace_back (u, v);
    else if (++attempts > 1000000 + 1000 * n)
      throw std::runtime_error ("synth: cannot sample a surface piece (empty domain)");
  }
  for (const auto& q : uv) {
    Sample s;
    patch.eval (q.x (), q.y (), s);
    out.push_back (s);
  }
}

// ------------------------------------------------------------------ scene geometry

struct Geometry
{
  std::vector<Instance> instances;
  std::vector<Patch> patches;
  Eigen::Vector3d bbox_min, bbox_max;
};

const Eigen::Vector3d kX (1.0, 0.0, 0.0), kY (0.0, 1.0, 0.0), kZ (0.0, 0.0, 1.0);

void
finishInstance (Instance& inst)
{
  inst.diagonal = (inst.bbox_max - inst.bbox_min).norm ();
}

// Facade layout (units: metres, say).
constexpr double kWallWidth = 22.0;
constexpr double kWallTop = 12.2;      // the front face ends under the cornice
constexpr double kCoveRadius = 0.3;    // cornice: cove from the wall ...
constexpr double kSoffitZ0 = 0.3;      // ... soffit from z = 0.3 to the fascia
constexpr double kFasciaZ = 0.55;
constexpr double kSoffitY = kWallTop + kCoveRadius;
constexpr double kCorniceTop = 13.0;
constexpr double kWindowDepth = 0.3;
constexpr double kDoorX = 8.8, kDoorWidth = 1.4, kDoorHeight = 2.6, kDoorDepth = 0.4;
constexpr int kFloors = 3, kColumns = 5;
constexpr double kColumnX0 = 2.2, kColumnStep = 4.4;
const double kFloorY[kFloors] = {1.2, 5.0, 8.8};

Geometry
buildFacade (std::uint64_t seed)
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
  g.patches.push_back (makePlanar (Eigen::Vector3d::Zero (), kX, kY, kZ, kWallWidth, kWallTop, wall_area, 0,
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
      g.patches.push_back (makePlanar (Eigen::Vector3d (side ? kWallWidth : 0.0, kWallTop, 0.0), kZ, kY,
                                       side ? kX : Eigen::Vector3d (-kX), kFasciaZ, kCorniceTop - kWallTop, cap_area,
                                       0, cap_inside, nullptr));
  }
  g.bbox_min = Eigen::Vector3d (0.0, 0.0, -std::max (kDoorDepth, kWindowDepth));
  g.bbox_max = Eigen::Vector3d (kWallWidth, kCorniceTop, kFasciaZ);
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
  g.patches.push_back (makePlanar (corner, kX, kY, kZ, kRowLength + 2.0 * kPlateMargin, kRows + 2.0 * kPlateMargin,
                                   plate_area, 0,
                                   [in_footprint, corner] (double u, double v) {
                                     return !in_footprint (u + corner.x (), v + corner.y ());
                                   },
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
    g.patches.push_back (makePlanar (o + Eigen::Vector3d (-a1, -b1, H), kX, kY, kZ, 2.0 * a1, 2.0 * b1,
                                     4.0 * a1 * b1, k.id, nullptr, [a1, b1] (double u, double v) {
                                       return Eigen::Vector3d ((u - a1) / (2.0 * a1), (v - b1) / (2.0 * b1), 1.0);
                                     }));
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
  return g;
}

Geometry
buildGeometry (const std::string& name, std::uint64_t seed)
{
  if (name == "facade")
    return buildFacade (seed);
  if (name == "keyboard")
    return buildKeyboard (seed);
  throw std::invalid_argument ("unknown scene '" + name + "'");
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
  std::stable_sort (rest.begin (), rest.end (),
                    [] (const auto& a, const auto& b) { return a.first > b.first; });
  for (std::size_t k = 0; used < n; ++k, ++used)
    ++count[rest[k % rest.size ()].second];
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
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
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

json::Value
vec3 (const Eigen::Vector3d& v)
{
  return json::Value::numbers (std::vector<double>{v.x (), v.y (), v.z ()});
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
  const bool inside =
      (std::abs (q.x ()) <= r && q.y () >= 0.0 && q.y () <= hs) ||
      (q.y () > hs && q.x () * q.x () + (q.y () - hs) * (q.y () - hs) <= r * r);
  double d_outline = std::min ({segmentDistance2D (q, Eigen::Vector2d (-r, 0.0), Eigen::Vector2d (r, 0.0)),
                                segmentDistance2D (q, Eigen::Vector2d (r, 0.0), Eigen::Vector2d (r, hs)),
                                segmentDistance2D (q, Eigen::Vector2d (-r, hs), Eigen::Vector2d (-r, 0.0))});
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

// ------------------------------------------------------------------ Instance

Eigen::Vector3d
Instance::templateToWorld (const Eigen::Vector3d& t) const
{
  return origin + (kind == InstanceKind::Window ? window.templateToLocal (t) : key.templateToLocal (t));
}

Eigen::Vector3d
Instance::worldToTemplate (const Eigen::Vector3d& p) const
{
  const Eigen::Vector3d l = p - origin;
  return kind == InstanceKind::Window ? window.localToTemplate (l) : key.localToTemplate (l);
}

double
Instance::distanceToSurface (const Eigen::Vector3d& p) const
{
  const Eigen::Vector3d l = p - origin;
  return kind == InstanceKind::Window ? window.distance (l) : key.distance (l);
}

json::Value
Instance::toJson () const
{
  json::Value v = json::Value::object ();
  v["id"] = id;
  v["class"] = class_name;
  v["group"] = group;
  v["latent"] = json::Value::numbers (latent);
  v["diagonal"] = diagonal;
  v["num_points"] = num_points;
  v["num_hole_points"] = num_hole_points;
  json::Value T = json::Value::array ();
  for (int r = 0; r < 4; ++r) {
    std::vector<double> row (4, 0.0);
    if (r < 3) {
      row[r] = 1.0;
      row[3] = origin[r];
    }
    else
      row[3] = 1.0;
    T.push_back (json::Value::numbers (row));
  }
  v["transform"] = T;
  v["bbox_min"] = vec3 (bbox_min);
  v["bbox_max"] = vec3 (bbox_max);
  json::Value shape = json::Value::object ();
  if (kind == InstanceKind::Window) {
    shape["width"] = window.width;
    shape["height"] = window.height;
    shape["depth"] = window.depth;
    shape["straight_height"] = window.straightHeight ();
    v["shape"] = shape;
    v["floor"] = row;
    v["column"] = column;
  }
  else {
    shape["width"] = key.width;
    shape["depth"] = key.depth;
    shape["height"] = key.height;
    shape["taper"] = key.taper;
    v["shape"] = shape;
    v["row"] = row;
    v["column"] = column;
    v["width_units"] = width_units;
  }
  return v;
}

// ------------------------------------------------------------------ options, scenes

std::vector<std::string>
sceneNames ()
{
  return {"facade", "keyboard"};
}

std::string
sceneDescription (const std::string& name)
{
  if (name == "facade")
    return "22 x 13 wall, 3 x 5 recessed arched windows (latent: width, height), a door and a cornice";
  if (name == "keyboard")
    return "15.8 x 5.8 plate with 62 tapered keys of 5 widths and 2 cap heights (latent: width, height)";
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
    throw std::invalid_argument (problem);

  Geometry g = buildGeometry (options.scene, options.seed);
  const std::size_t N = static_cast<std::size_t> (options.num_points);

  // Clean samples.
  std::vector<Sample> samples;
  samples.reserve (N);
  {
    Random rng (streamSeed (options.seed, kSamplingStream));
    const auto counts = allocate (g.patches, N);
    for (std::size_t i = 0; i < g.patches.size (); ++i)
      samplePatch (g.patches[i], counts[i], rng, samples);
  }

  Scene scene;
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
    const int target = options.hole_instance > 0
                           ? options.hole_instance
                           : 1 + static_cast<int> (rng.index (g.instances.size ()));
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

json::Value
Scene::toJson () const
{
  json::Value v = json::Value::object ();
  v["scene"] = options.scene;
  v["description"] = sceneDescription (options.scene);
  json::Value opt = json::Value::object ();
  opt["points"] = options.num_points;
  opt["noise"] = options.noise;
  opt["hole"] = options.hole;
  opt["seed"] = static_cast<unsigned long long> (options.seed);
  opt["hole_instance"] = options.hole_instance > 0 ? json::Value (options.hole_instance) : json::Value ();
  v["options"] = opt;
  v["num_points"] = cloud.size ();
  v["num_background_points"] = num_background_points;
  v["num_hole_points"] = hole.size ();
  v["bbox_min"] = vec3 (bbox_min);
  v["bbox_max"] = vec3 (bbox_max);
  v["bbox_diagonal"] = bbox_diagonal;
  v["longest_side"] = longest_side;
  v["noise_sigma"] = noise_sigma;

  json::Value group = json::Value::object ();
  group["id"] = 0;
  json::Value names = json::Value::array ();
  if (options.scene == "facade") {
    group["class"] = "window";
    names.push_back ("width");
    names.push_back ("height");
    group["template"] = "window local frame: origin bottom centre of the opening on the wall plane, x right, y up, "
                        "z out of the wall; h_s = h - w/2; tu = x/w; tv = y/h_s if y <= h_s else 1 + (y - h_s)/w; "
                        "tw = -z/d";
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
  json::Value groups = json::Value::array ();
  groups.push_back (group);
  v["groups"] = groups;

  json::Value insts = json::Value::array ();
  for (const auto& inst : instances)
    insts.push_back (inst.toJson ());
  v["instances"] = insts;

  if (hole_instance > 0) {
    json::Value h = json::Value::object ();
    h["instance"] = hole_instance;
    h["fraction"] = options.hole;
    h["num_points"] = hole.size ();
    h["seed_point"] = vec3 (hole_seed);
    v["hole"] = h;
  }
  else
    v["hole"] = json::Value ();
  return v;
}

} // namespace synth
} // namespace pcl_subsym
