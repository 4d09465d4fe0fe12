/*
 * Synthetic scenes (pcl_subsym::synth): exact surfaces, normals and template
 * coordinates, counts, density, determinism, noise and holes, checked against formulas
 * written out here independently of the generator, on every scene and every sampling
 * (random, grid, scanline); the scanline's rows, shadows and fall-off with range; the
 * street's facades, their placement and its 180 windows.
 */
#include <gtest/gtest.h>

#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/synth/scenes.h>

#include <nlohmann/json.hpp>

#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <set>
#include <stdexcept>
#include <tuple>

using namespace pcl_subsym;
using namespace pcl_subsym::synth;

namespace
{

constexpr double kPi = M_PI;

Scene
make (const std::string& name, long long n = 20000, double noise = 0.0, double hole = 0.0, std::uint64_t seed = 1,
      const std::string& sampling = "random")
{
  SceneOptions o;
  o.scene = name;
  o.num_points = n;
  o.noise = noise;
  o.hole = hole;
  o.seed = seed;
  o.sampling = sampling;
  return generateScene (o);
}

Eigen::Vector3d
pos (const PointSynthTruth& p)
{
  return Eigen::Vector3d (p.x, p.y, p.z);
}

Eigen::Vector3d
tmpl (const PointSynthTruth& p)
{
  return Eigen::Vector3d (p.tu, p.tv, p.tw);
}

/** What float32 storage of a position can be off by, for a scene of this extent. */
double
floatTolerance (const Scene& s)
{
  return 4.0 * FLT_EPSILON * std::max (s.bbox_min.cwiseAbs ().maxCoeff (), s.bbox_max.cwiseAbs ().maxCoeff ());
}

/** Unit normal of the surface templateToWorld (t + a d1 + b d2) at (a, b) = 0, by central
  * differences (the sign is left to the caller). */
Eigen::Vector3d
templateNormal (const Instance& inst, const Eigen::Vector3d& t, const Eigen::Vector3d& d1, const Eigen::Vector3d& d2)
{
  const double h = 1e-6;
  const Eigen::Vector3d a = inst.templateToWorld (t + h * d1) - inst.templateToWorld (t - h * d1);
  const Eigen::Vector3d b = inst.templateToWorld (t + h * d2) - inst.templateToWorld (t - h * d2);
  return a.cross (b).normalized ();
}

/** The normals a surface point may have, from its template coordinates alone (several at
  * edges), written out from the shape definitions. */
std::vector<Eigen::Vector3d>
expectedNormals (const Instance& inst, const Eigen::Vector3d& t, const Eigen::Vector3d& p_world)
{
  const double e = 1e-5;
  std::vector<Eigen::Vector3d> n;
  const Eigen::Vector3d l = p_world - inst.origin;
  if (inst.kind == InstanceKind::Window) {
    const double w = inst.window.width, hs = inst.window.height - 0.5 * w;
    if (std::abs (t.z () - 1.0) < e)
      n.emplace_back (0, 0, 1); // glass faces out of the wall
    if (std::abs (t.y ()) < e)
      n.emplace_back (0, 1, 0); // sill faces up
    if (t.y () <= 1.0 + e && std::abs (t.x () - 0.5) < e)
      n.emplace_back (-1, 0, 0); // right side faces into the opening
    if (t.y () <= 1.0 + e && std::abs (t.x () + 0.5) < e)
      n.emplace_back (1, 0, 0);
    if (t.y () >= 1.0 - e && std::abs (std::hypot (t.x (), t.y () - 1.0) - 0.5) < e)
      n.push_back (-Eigen::Vector3d (l.x (), l.y () - hs, 0.0).normalized ()); // arch: towards its axis
  }
  else if (inst.kind == InstanceKind::Key) {
    const double H = inst.key.height, t_ = inst.key.taper, L = std::hypot (H, t_);
    if (std::abs (t.z () - 1.0) < e)
      n.emplace_back (0, 0, 1);
    for (int s = -1; s <= 1; s += 2) {
      if (std::abs (t.x () - 0.5 * s) < e)
        n.push_back (Eigen::Vector3d (s * H, 0, t_) / L);
      if (std::abs (t.y () - 0.5 * s) < e)
        n.push_back (Eigen::Vector3d (0, s * H, t_) / L);
    }
  }
  else if (inst.kind == InstanceKind::MullionWindow) {
    // Bars: |tu| ≤ 0.055 (mullion), |tv − 0.62| ≤ 0.04 (transom), front at tw = 1 − e/d.
    const double front = 1.0 - inst.mullion.bar_depth / inst.mullion.depth;
    const bool on_bar_depth = t.z () >= front - e && t.z () <= 1.0 + e;
    if (std::abs (t.z () - 1.0) < e || std::abs (t.z () - front) < e)
      n.emplace_back (0, 0, 1); // glass and bar fronts face out of the wall
    if (on_bar_depth && std::abs (std::abs (t.x ()) - 0.055) < e)
      n.emplace_back (t.x () > 0 ? 1 : -1, 0, 0); // mullion sides face away from its axis
    if (on_bar_depth && std::abs (std::abs (t.y () - 0.62) - 0.04) < e)
      n.emplace_back (0, t.y () > 0.62 ? 1 : -1, 0); // transom sides
    if (std::abs (t.x () + 0.5) < e)
      n.emplace_back (1, 0, 0); // left reveal faces into the opening
    if (std::abs (t.x () - 0.5) < e)
      n.emplace_back (-1, 0, 0);
    if (std::abs (t.y ()) < e)
      n.emplace_back (0, 1, 0); // sill
    if (std::abs (t.y () - 1.0) < e)
      n.emplace_back (0, -1, 0); // head
  }
  else {
    // Tile: top face tw = 1 (tangents tu, tv); bevel of the quadrant (su, sv) where
    // su tu + sv tv = ½ (tangents along the edge and tw). Outward: away from the dome centre.
    const Eigen::Vector3d out = p_world - inst.bend.centre;
    const auto add = [&] (Eigen::Vector3d v) { n.push_back (v.dot (out) < 0 ? -v : v); };
    if (std::abs (t.z () - 1.0) < e)
      add (templateNormal (inst, t, Eigen::Vector3d::UnitX (), Eigen::Vector3d::UnitY ()));
    for (int su = -1; su <= 1; su += 2)
      for (int sv = -1; sv <= 1; sv += 2)
        if (su * t.x () >= -e && sv * t.y () >= -e && std::abs (su * t.x () + sv * t.y () - 0.5) < e)
          add (templateNormal (inst, t, Eigen::Vector3d (sv, -su, 0.0), Eigen::Vector3d::UnitZ ()));
  }
  return n;
}

/** Area of the surface templateToWorld maps the template polygon (p0, p1, p2, p3) × {tw}
  * or the template quad of an edge × tw ∈ [0, 1] onto: a fine mesh of the map. */
double
meshArea (const Instance& inst, const std::function<Eigen::Vector3d (double, double)>& t, int m = 128)
{
  std::vector<Eigen::Vector3d> x ((m + 1) * (m + 1));
  for (int j = 0; j <= m; ++j)
    for (int i = 0; i <= m; ++i)
      x[j * (m + 1) + i] = inst.templateToWorld (t (double (i) / m, double (j) / m));
  double a = 0.0;
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < m; ++i) {
      const Eigen::Vector3d& p00 = x[j * (m + 1) + i];
      const Eigen::Vector3d& p10 = x[j * (m + 1) + i + 1];
      const Eigen::Vector3d& p01 = x[(j + 1) * (m + 1) + i];
      const Eigen::Vector3d& p11 = x[(j + 1) * (m + 1) + i + 1];
      a += 0.5 * (p10 - p00).cross (p11 - p00).norm () + 0.5 * (p11 - p00).cross (p01 - p00).norm ();
    }
  return a;
}

/** Surface area of one instance, from its latent parameters (tiles: a fine mesh of the
  * exact template map, which is smooth on every face). */
double
instanceArea (const Instance& inst)
{
  if (inst.kind == InstanceKind::Window) {
    const double w = inst.latent[0], h = inst.latent[1], r = 0.5 * w, hs = h - r, d = inst.window.depth;
    return (w * hs + 0.5 * kPi * r * r) + (w + 2.0 * hs + kPi * r) * d;
  }
  if (inst.kind == InstanceKind::Key) {
    const double W = inst.latent[0], H = inst.latent[1], D = inst.key.depth, t = inst.key.taper;
    const double L = std::hypot (H, t);
    return (W - 2 * t) * (D - 2 * t) + 2.0 * L * (D - t) + 2.0 * L * (W - t);
  }
  if (inst.kind == InstanceKind::MullionWindow) {
    // glass + bar fronts = the opening; reveal minus 4 bar ends; 8 bar sides.
    const double w = inst.latent[0], h = inst.latent[1], d = inst.mullion.depth, b = inst.mullion.bar_width,
                 e = inst.mullion.bar_depth;
    return w * h + 2.0 * d * (w + h) - 4.0 * b * e + 2.0 * e * (h - b) + 2.0 * e * (w - b);
  }
  const Eigen::Vector2d P[4] = {{0.5, 0.0}, {0.0, 0.5}, {-0.5, 0.0}, {0.0, -0.5}};
  double a = meshArea (inst, [&P] (double s, double r) {
    const Eigen::Vector2d q = (1 - s) * (1 - r) * P[0] + s * (1 - r) * P[1] + s * r * P[2] + (1 - s) * r * P[3];
    return Eigen::Vector3d (q.x (), q.y (), 1.0);
  });
  for (int k = 0; k < 4; ++k)
    a += meshArea (inst, [&P, k] (double s, double r) {
      const Eigen::Vector2d q = (1 - s) * P[k] + s * P[(k + 1) % 4];
      return Eigen::Vector3d (q.x (), q.y (), r);
    });
  return a;
}

std::vector<double>
nearestNeighbourDistances (const pcl::PointCloud<PointSynthTruth>& truth)
{
  pcl::PointCloud<pcl::PointXYZ>::Ptr xyz (new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : truth)
    xyz->push_back (pcl::PointXYZ (p.x, p.y, p.z));
  pcl::KdTreeFLANN<pcl::PointXYZ> tree;
  tree.setInputCloud (xyz);
  std::vector<double> d;
  pcl::Indices idx;
  std::vector<float> d2;
  for (const auto& p : *xyz) {
    tree.nearestKSearch (p, 2, idx, d2);
    d.push_back (std::sqrt (d2[1]));
  }
  return d;
}

/** N points i.i.d. uniform by area: the count on a piece of area A is binomial with mean λA
  * (λ = N / total area). λ is estimated from all instances together (area A_I); the
  * tolerance is 4 standard deviations of n − λ̂A, whose variance is at most λA (1 + A / A_I)
  * (the estimate's own error included). */
struct UniformByArea
{
  double lambda = 0.0, area = 0.0;

  double
  tolerance (double a) const
  {
    return 4.0 * std::sqrt (lambda * a * (1.0 + a / area)) + 1.0;
  }
};

/** λ estimated from the instances of s, each of which must get λ × its area. */
UniformByArea
expectInstancesUniformByArea (const Scene& s)
{
  UniformByArea u;
  std::size_t points = 0;
  for (const auto& inst : s.instances) {
    u.area += instanceArea (inst);
    points += inst.num_points;
  }
  u.lambda = points / u.area;
  for (const auto& inst : s.instances)
    EXPECT_NEAR (static_cast<double> (inst.num_points), u.lambda * instanceArea (inst),
                 u.tolerance (instanceArea (inst)))
        << "instance " << inst.id;
  return u;
}

double
coefficientOfVariation (const std::vector<double>& v)
{
  const double mean = std::accumulate (v.begin (), v.end (), 0.0) / v.size ();
  double var = 0.0;
  for (const auto d : v)
    var += (d - mean) * (d - mean);
  return std::sqrt (var / v.size ()) / mean;
}

double
median (std::vector<double> v)
{
  std::nth_element (v.begin (), v.begin () + v.size () / 2, v.end ());
  return v[v.size () / 2];
}

bool
sameBytes (const void* a, const void* b, std::size_t n)
{
  return std::memcmp (a, b, n) == 0;
}

template <typename PointT>
bool
sameCloud (const pcl::PointCloud<PointT>& a, const pcl::PointCloud<PointT>& b)
{
  if (a.size () != b.size ())
    return false;
  for (std::size_t i = 0; i < a.size (); ++i)
    if (!sameBytes (&a[i], &b[i], sizeof (PointT)))
      return false;
  return true;
}

/** A rectangle of background on a plane z = 0 (the plane of the wall or the plate top)
  * that no instance, opening or other part covers or overhangs. */
struct Strip
{
  double x0, x1, y0, y1;
};

/** One per scene: a free strip of the main background plane. */
Strip
freeStrip (const std::string& scene)
{
  if (scene == "facade")
    return {0.1, 1.2, 0.1, 12.1}; // left of the first column
  if (scene == "keyboard")
    return {0.5, 14.5, -0.35, -0.05}; // the front margin of the plate
  if (scene == "mullions")
    return {0.1, 0.7, 0.6, 7.9}; // left of the first column
  return {-6.4, -4.6, 0.1, 8.4}; // ornaments: the left wing of the wall
}

/** Area of the scene's main background plane z = 0 (the wall or the plate top), from the
  * layout and the latents: facade 22 × 12.2 minus the openings and the door; keyboard
  * 15.8 × 5.8 minus the key footprints; mullions 16 × 7.5 above the plinth minus the
  * openings and the sign; ornaments 13 × 8.5 minus the apse's silhouette. */
double
mainPlaneArea (const Scene& s)
{
  const std::string& scene = s.options.scene;
  double a = 0.0;
  if (scene == "facade") {
    a = 22.0 * 12.2 - 1.4 * 2.6;
    for (const auto& w : s.instances) {
      const double r = 0.5 * w.window.width;
      a -= w.window.width * (w.window.height - r) + 0.5 * kPi * r * r;
    }
  }
  else if (scene == "keyboard") {
    a = 15.8 * 5.8;
    for (const auto& k : s.instances)
      a -= k.key.width * k.key.depth;
  }
  else if (scene == "mullions") {
    a = 16.0 * 7.5 - 3.0 * 0.5;
    for (const auto& w : s.instances)
      a -= w.mullion.width * w.mullion.height;
  }
  else
    a = 13.0 * 8.5 - 8.0 * 3.25 - 8.3 * 0.25 - 0.5 * kPi * 16.0;
  return a;
}

std::size_t
countOnMainPlane (const Scene& s)
{
  std::size_t n = 0;
  for (const auto& t : s.truth)
    n += t.instance == 0 && std::abs (t.z) < 1e-6;
  return n;
}

/** Counts of the background points in a strip of the plane z = 0. */
std::size_t
countInStrip (const Scene& s, const Strip& r)
{
  std::size_t n = 0;
  for (const auto& t : s.truth)
    if (t.instance == 0 && t.x >= r.x0 && t.x <= r.x1 && t.y >= r.y0 && t.y <= r.y1 && std::abs (t.z) < 1e-6)
      ++n;
  return n;
}

/** The scenes the generic tests run on; the street (the facade repeated: 180 windows, too
  * few points on each at these sizes) has its own tests below. */
const std::vector<std::string> kScenes = {"facade", "keyboard", "mullions", "ornaments"};
const std::vector<std::string> kAllScenes = {"facade", "keyboard", "mullions", "ornaments", "street"};
const std::vector<std::string> kSamplings = {"random", "grid", "scanline"};

class SynthScenes : public ::testing::TestWithParam<std::string>
{};

class SynthSampling : public ::testing::TestWithParam<std::tuple<std::string, std::string>>
{
protected:
  std::string
  scene () const
  {
    return std::get<0> (GetParam ());
  }
  std::string
  sampling () const
  {
    return std::get<1> (GetParam ());
  }
};

std::string
samplingTestName (const ::testing::TestParamInfo<std::tuple<std::string, std::string>>& info)
{
  return std::get<0> (info.param) + "_" + std::get<1> (info.param);
}

} // namespace

// ------------------------------------------------------------------ every scene, every sampling

TEST_P (SynthSampling, ExactlyNPointsOnTheAnalyticSurfacesWithExactNormalsAndTemplates)
{
  const Scene s = make (scene (), 20000, 0.0, 0.0, 1, sampling ());
  ASSERT_EQ (s.cloud.size (), 20000u);
  ASSERT_EQ (s.truth.size (), s.cloud.size ());
  ASSERT_EQ (static_cast<int> (s.instances.size ()), sceneInstanceCount (scene ()));
  for (std::size_t i = 0; i < s.instances.size (); ++i)
    ASSERT_EQ (s.instances[i].id, static_cast<int> (i) + 1);
  // The positions are stored as float32: they are on the surface up to its rounding.
  const double tol = floatTolerance (s);
  std::size_t checked = 0;
  for (std::size_t i = 0; i < s.truth.size (); ++i) {
    const auto& t = s.truth[i];
    const auto& c = s.cloud[i];
    // Clean scene: the cloud is the truth.
    ASSERT_EQ (c.x, t.x);
    ASSERT_EQ (c.y, t.y);
    ASSERT_EQ (c.z, t.z);
    const Eigen::Vector3d n (c.normal_x, c.normal_y, c.normal_z);
    ASSERT_NEAR (n.norm (), 1.0, 1e-6) << i;
    const Eigen::Vector3d p = pos (t);
    for (int k = 0; k < 3; ++k) {
      ASSERT_GE (p[k], s.bbox_min[k] - 1e-5);
      ASSERT_LE (p[k], s.bbox_max[k] + 1e-5);
    }
    ASSERT_GE (t.instance, 0);
    ASSERT_LE (t.instance, static_cast<int> (s.instances.size ()));
    if (t.instance == 0) {
      ASSERT_TRUE (std::isnan (t.tu) && std::isnan (t.tv) && std::isnan (t.tw)) << i;
      continue;
    }
    const Instance& inst = s.instances[t.instance - 1];
    ASSERT_EQ (inst.id, t.instance);
    for (int k = 0; k < 3; ++k) {
      ASSERT_GE (p[k], inst.bbox_min[k] - 1e-5) << "point " << i << " outside instance " << inst.id << "'s box";
      ASSERT_LE (p[k], inst.bbox_max[k] + 1e-5) << "point " << i << " outside instance " << inst.id << "'s box";
    }
    EXPECT_LE (inst.distanceToSurface (p), tol) << "point " << i << " of instance " << inst.id;
    // Template coordinates: in range, and they reproduce the position exactly.
    const Eigen::Vector3d tc = tmpl (t);
    EXPECT_GE (tc.x (), -0.5 - 1e-6);
    EXPECT_LE (tc.x (), 0.5 + 1e-6);
    EXPECT_GE (tc.z (), -1e-6);
    EXPECT_LE (tc.z (), 1.0 + 1e-6);
    const bool from_zero = inst.kind == InstanceKind::Window || inst.kind == InstanceKind::MullionWindow;
    EXPECT_GE (tc.y (), from_zero ? -1e-6 : -0.5 - 1e-6);
    EXPECT_LE (tc.y (), inst.kind == InstanceKind::Window ? 1.5 + 1e-6 : (from_zero ? 1.0 + 1e-6 : 0.5 + 1e-6));
    EXPECT_LE ((inst.templateToWorld (tc) - p).norm (), tol + 1e-6 * inst.diagonal) << "point " << i;
    EXPECT_LE ((inst.worldToTemplate (p) - tc).norm (), 1e-4) << "point " << i;
    // The normal is the normal of the face the template coordinates say the point is on.
    const auto candidates = expectedNormals (inst, tc, p);
    ASSERT_FALSE (candidates.empty ()) << "point " << i << " template " << tc.transpose () << " is on no face";
    double best = 2.0;
    for (const auto& e : candidates)
      best = std::min (best, (e - n).norm ());
    EXPECT_LE (best, 1e-5) << "point " << i << " normal " << n.transpose ();
    ++checked;
  }
  // A fifth of the points lie on instances (the old floor), except on the ornaments scene
  // (its tiles are 5 % of it) and under the scan-line station, which sees part of each
  // window's reveal in shadow (facade: 18.6 %).
  EXPECT_GT (checked, s.truth.size () / (scene () == "ornaments" ? 40 : (sampling () == "scanline" ? 8 : 5)));
  // Every instance is sampled (the scanline station sees at least part of each).
  for (const auto& inst : s.instances)
    EXPECT_GT (inst.num_points, 0u) << "instance " << inst.id;
}

TEST_P (SynthSampling, CountsAddUp)
{
  const Scene s = make (scene (), 20000, 0.0, 0.0, 1, sampling ());
  std::size_t sum = s.num_background_points;
  std::map<int, std::size_t> per;
  for (const auto& t : s.truth)
    ++per[t.instance];
  EXPECT_EQ (per[0], s.num_background_points);
  for (const auto& inst : s.instances) {
    sum += inst.num_points;
    EXPECT_EQ (per[inst.id], inst.num_points);
    EXPECT_EQ (inst.num_hole_points, 0u);
  }
  EXPECT_EQ (sum, 20000u);
}

TEST_P (SynthSampling, SameSeedSameScene)
{
  const Scene a = make (scene (), 5000, 0.002, 0.2, 7, sampling ());
  const Scene b = make (scene (), 5000, 0.002, 0.2, 7, sampling ());
  EXPECT_TRUE (sameCloud (a.cloud, b.cloud));
  EXPECT_TRUE (sameCloud (a.truth, b.truth));
  EXPECT_TRUE (sameCloud (a.hole, b.hole));
  EXPECT_EQ (json::dump (a.toJson ()), json::dump (b.toJson ()));
  // Another seed samples elsewhere.
  const Scene c = make (scene (), 5000, 0.002, 0.2, 8, sampling ());
  EXPECT_FALSE (sameCloud (a.truth, c.truth));
}

TEST_P (SynthSampling, HoleRemovesAContiguousFractionOfOneInstance)
{
  const Scene full = make (scene (), 20000, 0.0, 0.0, 3, sampling ());
  const Scene holed = make (scene (), 20000, 0.0, 0.25, 3, sampling ());
  ASSERT_GT (holed.hole_instance, 0);
  const Instance& before = full.instances[holed.hole_instance - 1];
  const Instance& after = holed.instances[holed.hole_instance - 1];
  EXPECT_EQ (after.num_points + after.num_hole_points, before.num_points);
  EXPECT_EQ (after.num_hole_points, static_cast<std::size_t> (std::llround (0.25 * before.num_points)));
  EXPECT_EQ (holed.cloud.size () + holed.hole.size (), 20000u);
  EXPECT_EQ (holed.truth.size (), holed.cloud.size ());
  for (const auto& inst : holed.instances) {
    if (inst.id != holed.hole_instance) {
      EXPECT_EQ (inst.num_hole_points, 0u);
    }
  }
  // The kept and the removed points interleave back into the full scene, in order.
  std::size_t k = 0, h = 0;
  for (const auto& p : full.truth) {
    if (k < holed.truth.size () && sameBytes (&p, &holed.truth[k], sizeof (p)))
      ++k;
    else {
      ASSERT_LT (h, holed.hole.size ());
      ASSERT_TRUE (sameBytes (&p, &holed.hole[h], sizeof (p)));
      ASSERT_EQ (p.instance, holed.hole_instance);
      ++h;
    }
  }
  EXPECT_EQ (k, holed.truth.size ());
  EXPECT_EQ (h, holed.hole.size ());
  // Contiguous: the hole is a disc around its seed point, with no kept point of the
  // instance in its inner half, and the removed points form one connected piece (at the
  // scale of the instance's largest nearest-neighbour gap among the removed points'
  // neighbours: 3 mean spacings over the instance's area).
  double radius = 0.0;
  for (const auto& p : holed.hole)
    radius = std::max (radius, (pos (p) - holed.hole_seed).norm ());
  for (const auto& p : holed.truth) {
    if (p.instance == holed.hole_instance) {
      EXPECT_GT ((pos (p) - holed.hole_seed).norm (), 0.5 * radius);
    }
  }
  const double spacing = std::sqrt (instanceArea (after) / before.num_points);
  std::vector<char> seen (holed.hole.size (), 0);
  std::vector<std::size_t> stack{0};
  seen[0] = 1;
  std::size_t reached = 1;
  while (!stack.empty ()) {
    const std::size_t i = stack.back ();
    stack.pop_back ();
    for (std::size_t j = 0; j < holed.hole.size (); ++j)
      if (!seen[j] && (pos (holed.hole[i]) - pos (holed.hole[j])).norm () < 3.0 * spacing) {
        seen[j] = 1;
        ++reached;
        stack.push_back (j);
      }
  }
  EXPECT_EQ (reached, holed.hole.size ()) << "the hole is not one piece";
}

INSTANTIATE_TEST_SUITE_P (ScenesAndSamplings, SynthSampling,
                          ::testing::Combine (::testing::ValuesIn (kScenes), ::testing::ValuesIn (kSamplings)),
                          samplingTestName);

// ------------------------------------------------------------------ every scene

TEST_P (SynthScenes, TemplateCoordinatesMapInstancesOntoEachOther)
{
  for (const std::string sampling : {"random", "grid"}) {
    SCOPED_TRACE (sampling);
    const Scene s = make (GetParam (), 20000, 0.0, 0.0, 1, sampling);
    // The two instances with the most different latent parameters.
    std::size_t ia = 0, ib = 1;
    double far = -1.0;
    for (std::size_t a = 0; a < s.instances.size (); ++a)
      for (std::size_t b = a + 1; b < s.instances.size (); ++b) {
        const double d = std::hypot (s.instances[a].latent[0] - s.instances[b].latent[0],
                                     s.instances[a].latent[1] - s.instances[b].latent[1]);
        if (d > far) {
          far = d;
          ia = a;
          ib = b;
        }
      }
    const Instance& A = s.instances[ia];
    const Instance& B = s.instances[ib];
    ASSERT_GT (far, 0.1) << "instances are not deformed copies";
    std::vector<std::size_t> pa, pb;
    for (std::size_t i = 0; i < s.truth.size (); ++i) {
      if (s.truth[i].instance == A.id)
        pa.push_back (i);
      if (s.truth[i].instance == B.id)
        pb.push_back (i);
    }
    ASSERT_GT (pa.size (), 80u);
    ASSERT_GT (pb.size (), 80u);
    // Lipschitz bound of B's template → world map: its largest stretch along a template
    // axis at B's own points (finite differences), with a margin.
    double lip = 0.0;
    for (const auto j : pb)
      for (int k = 0; k < 3; ++k) {
        const Eigen::Vector3d t = tmpl (s.truth[j]), e = 1e-4 * Eigen::Vector3d::Unit (k);
        lip = std::max (lip, (B.templateToWorld (t + e) - B.templateToWorld (t - e)).norm () / 2e-4);
      }
    lip *= 1.5 * std::sqrt (3.0);
    std::vector<double> template_gap;
    for (const auto i : pa) {
      const Eigen::Vector3d ta = tmpl (s.truth[i]);
      const Eigen::Vector3d q = B.templateToWorld (ta);
      ASSERT_LE (B.distanceToSurface (q), 1e-5 * B.diagonal) << "A point " << i << " mapped off B";
      // B's truth point with the nearest template coordinates is where the map says.
      double best = 1e30;
      std::size_t bj = 0;
      for (const auto j : pb) {
        const double d = (tmpl (s.truth[j]) - ta).norm ();
        if (d < best) {
          best = d;
          bj = j;
        }
      }
      template_gap.push_back (best);
      EXPECT_LE ((pos (s.truth[bj]) - q).norm (), lip * best + 1e-5 * B.diagonal);
    }
    // B's template coordinates cover A's: a mapped point of A is about as close to a point
    // of B in template space as B's points are to each other. On the blue-noise grid it is
    // closer (B's points keep a minimum distance from each other); for i.i.d. points the
    // two medians are equal in expectation (a typical point of a Poisson process is as far
    // from its nearest neighbour as an arbitrary location is), so allow 25 %.
    std::vector<double> own_gap;
    for (const auto i : pb) {
      double best = 1e30;
      for (const auto j : pb)
        if (j != i)
          best = std::min (best, (tmpl (s.truth[j]) - tmpl (s.truth[i])).norm ());
      own_gap.push_back (best);
    }
    if (sampling == "grid")
      EXPECT_LT (median (template_gap), median (own_gap));
    else
      EXPECT_LT (median (template_gap), 1.25 * median (own_gap));
  }
}

TEST_P (SynthScenes, EqualTemplateCoordinatesAreOnEveryInstance)
{
  // A template point of one instance maps onto every other instance's surface.
  const Scene s = make (GetParam (), 4000);
  std::size_t checked = 0;
  for (std::size_t i = 0; i < s.truth.size (); i += 7) {
    if (s.truth[i].instance == 0)
      continue;
    const Eigen::Vector3d t = tmpl (s.truth[i]);
    for (const auto& inst : s.instances) {
      const Eigen::Vector3d q = inst.templateToWorld (t);
      ASSERT_LE (inst.distanceToSurface (q), 1e-6 * inst.diagonal) << "template " << t.transpose ();
      ASSERT_LE ((inst.worldToTemplate (q) - t).norm (), 1e-9) << "template " << t.transpose ();
    }
    ++checked;
  }
  EXPECT_GT (checked, 20u);
}

TEST_P (SynthScenes, GridDensityIsUniformWithBlueNoiseSpacing)
{
  const Scene s = make (GetParam (), 20000, 0.0, 0.0, 1, "grid");
  double density = 0.0;
  for (const auto& inst : s.instances)
    density += inst.num_points / instanceArea (inst);
  density /= static_cast<double> (s.instances.size ());
  // Every instance gets points in proportion to its area (±2 points of rounding).
  for (const auto& inst : s.instances)
    EXPECT_NEAR (static_cast<double> (inst.num_points), density * instanceArea (inst), 2.0 + 0.01 * inst.num_points)
        << "instance " << inst.id;
  // The background has the same density: the whole main plane (a narrow strip would see
  // whole columns of the grid more or fewer).
  const double plane = mainPlaneArea (s);
  EXPECT_NEAR (countOnMainPlane (s), density * plane, 0.02 * density * plane);
  // Near-uniform spacing: nearest-neighbour distances vary little (a uniform random
  // sample has a coefficient of variation ≈ 0.52; measured here 0.19 facade, 0.24 keyboard).
  const auto nn = nearestNeighbourDistances (s.truth);
  const double mean = std::accumulate (nn.begin (), nn.end (), 0.0) / nn.size ();
  EXPECT_LT (coefficientOfVariation (nn), 0.30) << "mean nn spacing " << mean;
  // In units of the cell size h = 1 / sqrt (density): measured 0.77 facade, 0.73 keyboard.
  EXPECT_NEAR (mean * std::sqrt (density), 0.75, 0.1);
}

TEST_P (SynthScenes, RandomDensityIsUniformByArea)
{
  // N i.i.d. points uniform by area: each instance and background pieces get λ × their area.
  const Scene s = make (GetParam (), 40000);
  const UniformByArea u = expectInstancesUniformByArea (s);
  const double plane = mainPlaneArea (s);
  EXPECT_NEAR (static_cast<double> (countOnMainPlane (s)), u.lambda * plane, u.tolerance (plane));
  const Strip r = freeStrip (GetParam ());
  const double strip = (r.x1 - r.x0) * (r.y1 - r.y0), expected = u.lambda * strip;
  EXPECT_NEAR (static_cast<double> (countInStrip (s, r)), expected, u.tolerance (strip));
  // On the strip, the points are uniform: the four quarters along y get a quarter each.
  std::vector<double> quarter (4, 0.0);
  for (const auto& t : s.truth)
    if (t.instance == 0 && t.x >= r.x0 && t.x <= r.x1 && t.y >= r.y0 && t.y <= r.y1 && std::abs (t.z) < 1e-6)
      quarter[std::min (3, static_cast<int> (4.0 * (t.y - r.y0) / (r.y1 - r.y0)))] += 1.0;
  for (int q = 0; q < 4; ++q)
    EXPECT_NEAR (quarter[q], 0.25 * expected, 4.0 * std::sqrt (0.25 * expected) + 1.0) << "quarter " << q;
}

TEST_P (SynthScenes, RandomIsClumpierThanTheGrid)
{
  // Nearest-neighbour distances: i.i.d. uniform points have a coefficient of variation
  // near 0.52 (Rayleigh), the half-jittered grid well under 0.30.
  const double cv_random = coefficientOfVariation (nearestNeighbourDistances (make (GetParam ()).truth));
  const double cv_grid =
      coefficientOfVariation (nearestNeighbourDistances (make (GetParam (), 20000, 0.0, 0.0, 1, "grid").truth));
  EXPECT_GT (cv_random, 0.45);
  EXPECT_LT (cv_grid, 0.30);
  EXPECT_GT (cv_random, 1.6 * cv_grid);
}

TEST_P (SynthScenes, LatentsDependOnTheSeedOnly)
{
  for (const std::string sampling : {"random", "grid", "scanline"}) {
    SCOPED_TRACE (sampling);
    const Scene a = make (GetParam (), 2000, 0.0, 0.0, 1, sampling);
    const Scene a_dense = make (GetParam (), 30000, 0.005, 0.3, 1, sampling == "random" ? "grid" : "random");
    const Scene b = make (GetParam (), 2000, 0.0, 0.0, 2, sampling);
    ASSERT_EQ (a.instances.size (), b.instances.size ());
    std::size_t differ = 0;
    for (std::size_t i = 0; i < a.instances.size (); ++i) {
      EXPECT_EQ (a.instances[i].latent, a_dense.instances[i].latent)
          << "N, noise, hole or sampling changed the geometry";
      EXPECT_EQ (a.instances[i].origin, a_dense.instances[i].origin);
      EXPECT_EQ (a.instances[i].diagonal, a_dense.instances[i].diagonal);
      differ += a.instances[i].latent != b.instances[i].latent;
    }
    EXPECT_EQ (differ, a.instances.size ()) << "another seed should give other latent parameters";
    EXPECT_EQ (a.bbox_min, a_dense.bbox_min);
    // Both latent dimensions vary over the instances (a 2D shape space).
    for (int k = 0; k < 2; ++k) {
      double lo = 1e30, hi = -1e30;
      for (const auto& inst : a.instances) {
        lo = std::min (lo, inst.latent[k]);
        hi = std::max (hi, inst.latent[k]);
      }
      EXPECT_GT (hi - lo, 0.05) << "latent " << k;
    }
  }
}

TEST_P (SynthScenes, NoiseHasTheRequestedStandardDeviationAndKeepsTheTruth)
{
  for (const std::string sampling : {"random", "scanline"}) {
    SCOPED_TRACE (sampling);
    const Scene clean = make (GetParam (), 20000, 0.0, 0.0, 1, sampling);
    const Scene noisy = make (GetParam (), 20000, 0.002, 0.0, 1, sampling);
    EXPECT_DOUBLE_EQ (noisy.noise_sigma, 0.002 * noisy.longest_side);
    EXPECT_DOUBLE_EQ (noisy.longest_side, (noisy.bbox_max - noisy.bbox_min).maxCoeff ());
    // Same seed: same clean points, same normals.
    ASSERT_TRUE (sameCloud (clean.truth, noisy.truth));
    double sum[3] = {0, 0, 0}, sum2[3] = {0, 0, 0};
    for (std::size_t i = 0; i < noisy.cloud.size (); ++i) {
      const auto& c = noisy.cloud[i];
      ASSERT_EQ (c.normal_x, clean.cloud[i].normal_x);
      ASSERT_EQ (c.normal_y, clean.cloud[i].normal_y);
      ASSERT_EQ (c.normal_z, clean.cloud[i].normal_z);
      const double d[3] = {c.x - noisy.truth[i].x, c.y - noisy.truth[i].y, c.z - noisy.truth[i].z};
      for (int k = 0; k < 3; ++k) {
        sum[k] += d[k];
        sum2[k] += d[k] * d[k];
      }
    }
    const double n = static_cast<double> (noisy.cloud.size ());
    for (int k = 0; k < 3; ++k) {
      const double mean = sum[k] / n, sd = std::sqrt (sum2[k] / n - mean * mean);
      EXPECT_NEAR (sd, noisy.noise_sigma, 0.03 * noisy.noise_sigma) << "axis " << k;
      EXPECT_LT (std::abs (mean), 0.03 * noisy.noise_sigma) << "axis " << k;
    }
  }
}

TEST_P (SynthScenes, AnalyticDistanceAgreesWithBruteForce)
{
  // A dense sampling of the instance surfaces: the analytic distance of a query point is
  // never more than the distance to the nearest sample, and not much less. The grid is
  // used because its gaps are bounded (every surface point within about one cell of a
  // sample), which the lower bound needs; i.i.d. points leave rare wider gaps.
  const Scene s = make (GetParam (), 400000, 0.0, 0.0, 1, "grid");
  for (const std::size_t which : {std::size_t (0), s.instances.size () / 2}) {
    const Instance& inst = s.instances[which];
    std::vector<Eigen::Vector3d> pts;
    for (const auto& t : s.truth)
      if (t.instance == inst.id)
        pts.push_back (pos (t));
    const double spacing = std::sqrt (instanceArea (inst) / pts.size ());
    std::uint64_t state = 12345;
    const auto rnd = [&state] () {
      state = state * 6364136223846793005ULL + 1442695040888963407ULL;
      return static_cast<double> (state >> 11) * 0x1.0p-53;
    };
    for (int q = 0; q < 300; ++q) {
      Eigen::Vector3d p;
      for (int k = 0; k < 3; ++k)
        p[k] = inst.bbox_min[k] - 0.3 + rnd () * (inst.bbox_max[k] - inst.bbox_min[k] + 0.6);
      double brute = 1e30;
      for (const auto& x : pts)
        brute = std::min (brute, (x - p).norm ());
      const double analytic = inst.distanceToSurface (p);
      EXPECT_LE (analytic, brute + 1e-6) << p.transpose ();
      EXPECT_GE (analytic, brute - 1.5 * spacing) << p.transpose ();
    }
  }
}

INSTANTIATE_TEST_SUITE_P (Scenes, SynthScenes, ::testing::ValuesIn (kScenes));

// ------------------------------------------------------------------ scanline

namespace
{

Eigen::Vector2d
anglesFrom (const ScanStation& st, const Eigen::Vector3d& p)
{
  const Eigen::Vector3d d = (p - st.position).normalized ();
  const double f = d.dot (st.forward), r = d.dot (st.right), u = d.dot (st.up);
  return Eigen::Vector2d (std::atan2 (r, f), std::atan2 (u, std::hypot (f, r)));
}

/** Parameter interval [t0, t1] of the ray S + t d inside the slab lo ≤ x_k ≤ hi. */
void
clipSlab (const Eigen::Vector3d& S, const Eigen::Vector3d& d, int k, double lo, double hi, double& t0, double& t1)
{
  if (std::abs (d[k]) < 1e-300) {
    if (S[k] < lo || S[k] > hi)
      t1 = -1.0;
    return;
  }
  double a = (lo - S[k]) / d[k], b = (hi - S[k]) / d[k];
  if (a > b)
    std::swap (a, b);
  t0 = std::max (t0, a);
  t1 = std::min (t1, b);
}

/** Parameter interval of the ray inside the vertical cylinder x² + z² ≤ r² (y axis). */
void
clipCylinder (const Eigen::Vector3d& S, const Eigen::Vector3d& d, double r, double& t0, double& t1)
{
  const double a = d.x () * d.x () + d.z () * d.z (), b = S.x () * d.x () + S.z () * d.z ();
  const double c = S.x () * S.x () + S.z () * S.z () - r * r, disc = b * b - a * c;
  if (a < 1e-300 || disc < 0.0) {
    if (c > 0.0)
      t1 = -1.0;
    return;
  }
  t0 = std::max (t0, (-b - std::sqrt (disc)) / a);
  t1 = std::min (t1, (-b + std::sqrt (disc)) / a);
}

/** Parameter interval of the ray inside the ball |x − C| ≤ r (|d| = 1). */
void
clipBall (const Eigen::Vector3d& S, const Eigen::Vector3d& d, const Eigen::Vector3d& C, double r, double& t0,
          double& t1)
{
  const double b = (S - C).dot (d), c = (S - C).squaredNorm () - r * r, disc = b * b - c;
  if (disc < 0.0) {
    t1 = -1.0;
    return;
  }
  t0 = std::max (t0, -b - std::sqrt (disc));
  t1 = std::min (t1, -b + std::sqrt (disc));
}

/** Whether the segment from the station S to a surface point p (but for its last
  * stretch, where the ray is within 1e-3 of p's own face) passes through the scene's
  * surface, judged exactly and independently of the generator's ray caster:
  *  - the instances, by sphere tracing with their analytic distance (bounding boxes as
  *    lower bounds far away), flagging an approach closer than 1e-6;
  *  - the main background solids of each scene, written out here: the building behind
  *    the facade / mullion wall (the half space z < 0 outside the window and door
  *    openings), the mullions' plinth and sign, the keyboard's plate, and the apse's drum,
  *    band and semi-dome.
  * The facade's door reveal and cornice are not modelled (they only shadow themselves and
  * the door), so a judge of "no point shadowed" is exact for the rest. */
bool
shadowed (const Scene& s, const Eigen::Vector3d& S, const Eigen::Vector3d& p, const Eigen::Vector3d& n_p)
{
  const Eigen::Vector3d d = (p - S).normalized ();
  const double tp = (p - S).norm ();
  const double t_end = tp - 1e-3 / std::max (std::abs (d.dot (n_p)), 1e-3);
  const std::string& scene = s.options.scene;
  const auto inside = [t_end] (double t0, double t1) { return t0 < t1 && t1 > 0.0 && t0 < t_end; };
  // Background solids.
  if (scene == "keyboard") {
    double t0 = 0.0, t1 = 1e30;
    clipSlab (S, d, 0, -0.4, 15.4, t0, t1);
    clipSlab (S, d, 1, -0.4, 5.4, t0, t1);
    clipSlab (S, d, 2, -0.6, 0.0, t0, t1);
    if (inside (t0, t1))
      return true;
  }
  if (scene == "facade" || scene == "mullions") {
    // Crossing z = 0 into the building outside every opening.
    if (d.z () < 0.0) {
      const double t = -S.z () / d.z ();
      const Eigen::Vector3d c = S + t * d;
      const double width = scene == "facade" ? 22.0 : 16.0, top = scene == "facade" ? 12.2 : 8.0;
      bool opening = false;
      for (const auto& w : s.instances) {
        const double x = c.x () - w.origin.x (), y = c.y () - w.origin.y ();
        if (scene == "facade") {
          const double r = 0.5 * w.window.width, hs = w.window.height - r;
          opening |= std::abs (x) < r && y > 0.0 && (y < hs || std::hypot (x, y - hs) < r);
        }
        else
          opening |= std::abs (x) < 0.5 * w.mullion.width && y > 0.0 && y < w.mullion.height;
      }
      if (scene == "facade")
        opening |= std::abs (c.x () - 8.8) < 0.7 && c.y () < 2.6; // the door
      if (!opening && c.x () > 0.0 && c.x () < width && c.y () > 0.0 && c.y () < top && t < t_end)
        return true;
    }
    if (scene == "mullions") {
      const double boxes[2][6] = {{0.0, 16.0, 0.0, 0.5, 0.0, 0.12}, {6.5, 9.5, 3.8, 4.3, 0.0, 0.1}}; // plinth, sign
      for (const auto& b : boxes) {
        double t0 = 0.0, t1 = 1e30;
        for (int k = 0; k < 3; ++k)
          clipSlab (S, d, k, b[2 * k], b[2 * k + 1], t0, t1);
        if (inside (t0, t1))
          return true;
      }
    }
  }
  if (scene == "ornaments") {
    // Drum (r 4, y ≤ 3.25), band (r 4.15, 3.25 ≤ y ≤ 3.5), semi-dome (ball of radius 4 about
    // (0, 3.5, 0), y ≥ 3.5), all for z ≥ 0.
    double t0 = 0.0, t1 = 1e30;
    clipSlab (S, d, 2, 0.0, 1e9, t0, t1);
    for (int piece = 0; piece < 3; ++piece) {
      double a = t0, b = t1;
      if (piece == 0) {
        clipCylinder (S, d, 4.0, a, b);
        clipSlab (S, d, 1, 0.0, 3.25, a, b);
      }
      else if (piece == 1) {
        clipCylinder (S, d, 4.15, a, b);
        clipSlab (S, d, 1, 3.25, 3.5, a, b);
      }
      else {
        clipBall (S, d, Eigen::Vector3d (0.0, 3.5, 0.0), 4.0, a, b);
        clipSlab (S, d, 1, 3.5, 1e9, a, b);
      }
      if (inside (a, b))
        return true;
    }
  }
  // Instances, by sphere tracing.
  double t = 0.0;
  for (int it = 0; it < 1000000 && t < t_end; ++it) {
    const Eigen::Vector3d x = S + t * d;
    double dist = 1e30;
    for (const auto& inst : s.instances) {
      const Eigen::Vector3d gap = (inst.bbox_min - x).cwiseMax (x - inst.bbox_max).cwiseMax (0.0);
      const double lb = gap.norm ();
      dist = std::min (dist, lb > 0.05 ? lb : inst.distanceToSurface (x));
    }
    if (dist < 1e-6)
      return true;
    t += dist;
  }
  return false;
}

} // namespace

TEST_P (SynthScenes, ScanlineRowsHaveConstantElevationAndColumnsConstantAzimuth)
{
  const Scene s = make (GetParam (), 20000, 0.0, 0.0, 1, "scanline");
  const ScanStation& st = s.scanner;
  ASSERT_GT (st.step, 0.0);
  EXPECT_EQ (st.jitter, 0.1);
  EXPECT_GE (st.num_hits, 20000u);
  EXPECT_LE (static_cast<double> (st.num_hits), 1.2 * 20000) << "the grid should aim close to N hits";
  EXPECT_NEAR (st.up.norm (), 1.0, 1e-12);
  EXPECT_NEAR (st.forward.dot (st.up), 0.0, 1e-12);
  EXPECT_NEAR ((st.forward.cross (st.up) - st.right).norm (), 0.0, 1e-12);
  // Every point's elevation is a row's (within the jitter), its azimuth a column's.
  const double slack = st.jitter + 1e-3;
  std::set<long long> rows, cols;
  std::vector<long long> row_of;
  for (const auto& t : s.truth) {
    const Eigen::Vector2d a = anglesFrom (st, pos (t));
    const double j = (a.y () - st.elevation0) / st.step, i = (a.x () - st.azimuth0) / st.step;
    ASSERT_LE (std::abs (j - std::round (j)), slack) << "elevation " << a.y () << " is between rows";
    ASSERT_LE (std::abs (i - std::round (i)), slack) << "azimuth " << a.x () << " is between columns";
    ASSERT_GE (std::llround (j), 0);
    ASSERT_LT (std::llround (j), st.rows);
    ASSERT_GE (std::llround (i), 0);
    ASSERT_LT (std::llround (i), st.columns);
    rows.insert (std::llround (j));
    cols.insert (std::llround (i));
    row_of.push_back (std::llround (j) * st.columns + std::llround (i));
  }
  // Many rows and columns, each ray at most one point, and the points in scan order.
  EXPECT_GT (rows.size (), 40u);
  EXPECT_GT (cols.size (), 40u);
  EXPECT_TRUE (std::is_sorted (row_of.begin (), row_of.end ()));
  EXPECT_EQ (std::adjacent_find (row_of.begin (), row_of.end ()), row_of.end ()) << "two points on one ray";
}

TEST_P (SynthScenes, ScanlineSeesNoBackFaceAndNoShadowedPoint)
{
  const Scene s = make (GetParam (), 30000, 0.0, 0.0, 1, "scanline");
  const Eigen::Vector3d S = s.scanner.position;
  // Every point faces the station.
  for (std::size_t i = 0; i < s.cloud.size (); ++i) {
    const auto& c = s.cloud[i];
    const Eigen::Vector3d n (c.normal_x, c.normal_y, c.normal_z);
    ASSERT_GT (n.dot (S - pos (s.truth[i])), 0.0) << "point " << i << " faces away from the station";
  }
  // No point is shadowed; the same judge finds many i.i.d. points of the same scene that a
  // station cannot see (so it would notice).
  const auto normal = [] (const pcl::PointNormal& c) { return Eigen::Vector3d (c.normal_x, c.normal_y, c.normal_z); };
  for (std::size_t i = 0; i < s.truth.size (); i += 20)
    EXPECT_FALSE (shadowed (s, S, pos (s.truth[i]), normal (s.cloud[i])))
        << "scan point " << i << " (instance " << s.truth[i].instance << ") at " << pos (s.truth[i]).transpose ()
        << " is behind a surface";
  const Scene r = make (GetParam (), 30000);
  std::size_t random_shadowed = 0, checked = 0;
  for (std::size_t i = 0; i < r.truth.size (); i += 5, ++checked) {
    const Eigen::Vector3d q = pos (r.truth[i]), nq = normal (r.cloud[i]);
    random_shadowed += nq.dot (S - q) > 0.0 && shadowed (r, S, q, nq); // facing the station, yet hidden
  }
  std::cout << GetParam () << ": " << random_shadowed << " of " << checked
            << " i.i.d. points face the station but are shadowed\n";
  EXPECT_GE (random_shadowed, checked / 500) << "the judge finds hardly any shadowed point among " << checked;
}

TEST_P (SynthScenes, ScanlineDensityFallsWithRange)
{
  // On a plane z = 0 of background, a regular angular grid puts cos (incidence) /
  // (range² cos (elevation)) points per unit area (per step²). Two free strips, one near
  // the station and one far: the ratio of their counts is the ratio of that density
  // integrated over them.
  const Scene s = make (GetParam (), 100000, 0.0, 0.0, 1, "scanline");
  const ScanStation& st = s.scanner;
  Strip near, far;
  if (GetParam () == "facade") {
    near = {12.0, 14.0, 0.1, 1.1};
    far = {20.8, 21.9, 8.9, 12.1};
  }
  else if (GetParam () == "keyboard") {
    near = {6.0, 8.0, -0.38, -0.02};
    far = {13.5, 15.3, -0.38, -0.02};
  }
  else if (GetParam () == "mullions") {
    near = {5.7, 6.4, 0.6, 3.7};
    far = {15.3, 15.9, 4.6, 7.9};
  }
  else {
    near = {4.6, 6.4, 0.2, 2.2};
    far = {-6.4, -4.6, 6.3, 8.3};
  }
  const auto predicted = [&st] (const Strip& r) {
    const int m = 200;
    double sum = 0.0;
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < m; ++j) {
        const Eigen::Vector3d p (r.x0 + (i + 0.5) * (r.x1 - r.x0) / m, r.y0 + (j + 0.5) * (r.y1 - r.y0) / m, 0.0);
        const Eigen::Vector3d d = p - st.position;
        const double range = d.norm (), cos_in = std::abs (d.z ()) / range;
        const double elevation = std::asin (std::clamp (d.dot (st.up) / range, -1.0, 1.0));
        sum += cos_in / (range * range * std::cos (elevation));
      }
    return sum * (r.x1 - r.x0) * (r.y1 - r.y0) / (m * m);
  };
  const auto area = [] (const Strip& r) { return (r.x1 - r.x0) * (r.y1 - r.y0); };
  const double n_near = countInStrip (s, near), n_far = countInStrip (s, far);
  ASSERT_GT (n_far, 100.0);
  // Per unit area, the near strip is denser, by the predicted factor.
  const double want = (predicted (near) / area (near)) / (predicted (far) / area (far));
  EXPECT_GT (want, 1.15) << "the strips are not far enough apart";
  const double got = (n_near / area (near)) / (n_far / area (far));
  EXPECT_GT (got, 1.1);
  EXPECT_NEAR (got, want, 0.08 * want) << n_near << " near, " << n_far << " far";
  // And the absolute counts: (rays per unit solid angle = 1 / step²) × the kept fraction.
  const double kept = 100000.0 / st.num_hits;
  EXPECT_NEAR (n_near, kept * predicted (near) / (st.step * st.step), 0.06 * n_near);
  EXPECT_NEAR (n_far, kept * predicted (far) / (st.step * st.step), 0.06 * n_far);
}

// ------------------------------------------------------------------ scene by scene

TEST (SynthScenesFacade, WallPointsAreOutsideEveryOpening)
{
  const Scene s = make ("facade");
  for (const auto& t : s.truth) {
    if (t.instance != 0 || std::abs (t.z) > 1e-6)
      continue;
    for (const auto& w : s.instances) {
      const double r = 0.5 * w.window.width, hs = w.window.height - r;
      const double x = t.x - w.origin.x (), y = t.y - w.origin.y ();
      const bool inside = std::abs (x) < r - 1e-5 && y > 1e-5 && (y < hs || std::hypot (x, y - hs) < r - 1e-5);
      EXPECT_FALSE (inside) << "wall point (" << t.x << ", " << t.y << ") inside window " << w.id;
    }
  }
}

TEST (SynthScenesFacade, WindowsAreNonUniformlyScaledAndTheArchMapsToTheArch)
{
  // An arch point (tv > 1) of every window maps onto every other window's arch, and a
  // point of the straight part stays on the straight part: the map is exact, not an
  // affine approximation.
  const Scene s = make ("facade", 1000);
  for (const auto& a : s.instances)
    for (const auto& b : s.instances) {
      for (double th = 0.0; th <= kPi + 1e-12; th += kPi / 16) {
        const Eigen::Vector3d t (0.5 * std::cos (th), 1.0 + 0.5 * std::sin (th), 0.37);
        const Eigen::Vector3d pa = a.templateToWorld (t), pb = b.templateToWorld (t);
        EXPECT_LE (a.distanceToSurface (pa), 1e-12);
        EXPECT_LE (b.distanceToSurface (pb), 1e-12);
        const double rb = 0.5 * b.window.width, hs = b.window.straightHeight ();
        EXPECT_NEAR (std::hypot (pb.x () - b.origin.x (), pb.y () - b.origin.y () - hs), rb, 1e-12);
        EXPECT_LE ((b.worldToTemplate (pb) - t).norm (), 1e-12);
      }
    }
  const Instance& a = s.instances[0];
  EXPECT_EQ (a.latent.size (), 2u);
  EXPECT_DOUBLE_EQ (a.latent[0], a.window.width);
  EXPECT_DOUBLE_EQ (a.latent[1], a.window.height);
  EXPECT_NEAR (a.diagonal, std::sqrt (a.latent[0] * a.latent[0] + a.latent[1] * a.latent[1] + 0.3 * 0.3), 1e-12);
}

TEST (SynthScenesKeyboard, KeysHaveFiveWidthsTwoHeightsAndAConstantTaper)
{
  const Scene s = make ("keyboard", 1000, 0.0, 0.0, 5);
  std::map<double, int> widths, heights;
  for (const auto& k : s.instances) {
    ++widths[k.width_units];
    ++heights[k.latent[1]];
    EXPECT_DOUBLE_EQ (k.latent[0], k.width_units - 0.18);
    EXPECT_DOUBLE_EQ (k.key.taper, 0.06);
    // The top face is inset by the taper, not scaled: the top of a wide key is relatively wider.
    const Eigen::Vector3d corner = k.templateToWorld (Eigen::Vector3d (0.5, 0.5, 1.0)) - k.origin;
    EXPECT_NEAR (corner.x (), 0.5 * k.latent[0] - 0.06, 1e-12);
    EXPECT_NEAR (corner.z (), k.latent[1], 1e-12);
  }
  EXPECT_EQ (widths.size (), 5u);
  EXPECT_EQ (heights.size (), 2u);
  EXPECT_EQ (widths[6.0], 1);
}

TEST (SynthScenesMullions, BarsKeepTheirWidthAndTheTemplateBandsLandOnThemExactly)
{
  const Scene s = make ("mullions", 1000, 0.0, 0.0, 9);
  ASSERT_EQ (s.instances.size (), 10u);
  for (const auto& w : s.instances) {
    EXPECT_EQ (w.class_name, "mullion_window");
    EXPECT_DOUBLE_EQ (w.latent[0], w.mullion.width);
    EXPECT_DOUBLE_EQ (w.latent[1], w.mullion.height);
    EXPECT_GE (w.latent[0], 1.2);
    EXPECT_LE (w.latent[0], 1.7);
    EXPECT_GE (w.latent[1], 1.8);
    EXPECT_LE (w.latent[1], 2.5);
    const double b = w.mullion.bar_width, e = w.mullion.bar_depth, d = w.mullion.depth, h = w.mullion.height;
    EXPECT_EQ (b, 0.16);
    EXPECT_EQ (e, 0.14);
    EXPECT_EQ (d, 0.32);
    EXPECT_NEAR (w.diagonal, std::sqrt (w.latent[0] * w.latent[0] + h * h + d * d), 1e-12);
    const Eigen::Vector3d o = w.origin;
    // The template bands' edges are the bars' sides, whatever the window's size: the
    // mullion is b wide, the transom b high around 0.62 h, the bar fronts e out of the glass.
    const double front = 1.0 - e / d;
    for (double tv : {0.1, 0.3, 0.8, 0.95}) {
      for (int sg = -1; sg <= 1; sg += 2) {
        const Eigen::Vector3d side = w.templateToWorld (Eigen::Vector3d (sg * 0.055, tv, 0.5 * (1.0 + front))) - o;
        EXPECT_NEAR (side.x (), sg * 0.5 * b, 1e-12);
        EXPECT_NEAR (side.z (), -d + 0.5 * e, 1e-12);
        EXPECT_LE (w.distanceToSurface (side + o), 1e-12);
      }
    }
    for (double tu : {-0.4, -0.2, 0.2, 0.45})
      for (int sg = -1; sg <= 1; sg += 2) {
        const Eigen::Vector3d side = w.templateToWorld (Eigen::Vector3d (tu, 0.62 + sg * 0.04, 0.9)) - o;
        EXPECT_NEAR (side.y (), 0.62 * h + sg * 0.5 * b, 1e-12);
        EXPECT_LE (w.distanceToSurface (side + o), 1e-12);
      }
    // Points of every face kind map onto every window exactly and back.
    const std::vector<Eigen::Vector3d> on_surface = {{0.25, 0.3, 1.0},   // lower right pane
                                                     {-0.3, 0.85, 1.0},  // upper left pane
                                                     {0.0, 0.5, front},  // mullion front
                                                     {0.3, 0.62, front}, // transom arm front
                                                     {0.055, 0.2, 0.93}, // mullion side
                                                     {-0.3, 0.58, 0.95}, // transom underside
                                                     {-0.5, 0.3, 0.4},   // left reveal
                                                     {0.2, 0.0, 0.7},    // sill
                                                     {0.0, 1.0, 0.3},    // head over the mullion, in front of it
                                                     {0.5, 0.62, 0.2}};  // right reveal over the transom's end
    for (const auto& t : on_surface)
      for (const auto& other : s.instances) {
        const Eigen::Vector3d p = other.templateToWorld (t);
        EXPECT_LE (other.distanceToSurface (p), 1e-12) << t.transpose ();
        EXPECT_LE ((other.worldToTemplate (p) - t).norm (), 1e-12);
      }
    // Where a bar abuts the reveal there is no surface: the sill under the mullion's foot.
    EXPECT_GT (
        w.distanceToSurface (w.templateToWorld (Eigen::Vector3d (0.0, 0.0, 1.0)) + Eigen::Vector3d (0, 0.05, 0.02)),
        0.01);
  }
  // Wall points are outside every opening.
  const Scene dense = make ("mullions", 20000);
  for (const auto& t : dense.truth) {
    if (t.instance != 0 || std::abs (t.z) > 1e-6)
      continue;
    for (const auto& w : dense.instances) {
      const double x = t.x - w.origin.x (), y = t.y - w.origin.y ();
      EXPECT_FALSE (std::abs (x) < 0.5 * w.mullion.width - 1e-5 && y > 1e-5 && y < w.mullion.height - 1e-5)
          << "wall point (" << t.x << ", " << t.y << ") inside window " << w.id;
    }
  }
}

TEST (SynthScenesOrnaments, TilesAreRigidCopiesWhateverTheirTurnAndPlace)
{
  const Scene s = make ("ornaments", 1000, 0.0, 0.0, 4);
  ASSERT_EQ (s.instances.size (), 11u);
  std::uint64_t state = 99;
  const auto rnd = [&state] () {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return static_cast<double> (state >> 11) * 0x1.0p-53;
  };
  // Template points on the tile: top face |tu| + |tv| ≤ ½ at tw = 1, bevels |tu| + |tv| = ½.
  std::vector<Eigen::Vector3d> ts;
  for (int k = 0; k < 40; ++k) {
    const double a = rnd () - 0.5, b = (rnd () - 0.5) * (1.0 - 2.0 * std::abs (a)) * 0.999;
    ts.emplace_back (0.5 * a, b, 1.0);
    const double f = rnd (), su = rnd () < 0.5 ? -1.0 : 1.0, sv = rnd () < 0.5 ? -1.0 : 1.0;
    ts.emplace_back (su * 0.5 * f, sv * 0.5 * (1.0 - f), rnd ());
  }
  std::set<double> turns;
  for (const auto& A : s.instances) {
    EXPECT_EQ (A.class_name, "ornament");
    EXPECT_DOUBLE_EQ (A.latent[0], A.ornament.a);
    EXPECT_DOUBLE_EQ (A.latent[1], A.ornament.b);
    turns.insert (A.turn);
    // The frame is a rotation whose third axis is the dome's normal at the tile centre.
    EXPECT_NEAR ((A.bend.frame.transpose () * A.bend.frame - Eigen::Matrix3d::Identity ()).norm (), 0.0, 1e-12);
    EXPECT_NEAR (A.bend.frame.determinant (), 1.0, 1e-12);
    EXPECT_NEAR ((A.origin - A.bend.centre).norm (), A.bend.radius, 1e-12);
    EXPECT_NEAR ((A.bend.frame.col (2) - (A.origin - A.bend.centre) / A.bend.radius).norm (), 0.0, 1e-12);
    for (const auto& t : ts) {
      const Eigen::Vector3d p = A.templateToWorld (t);
      EXPECT_LE (A.distanceToSurface (p), 1e-12) << t.transpose ();
      EXPECT_LE ((A.worldToTemplate (p) - t).norm (), 1e-12);
      // Bent with the dome: the top face is at height H, the bevels' feet on the dome.
      if (t.z () == 1.0) {
        EXPECT_NEAR ((p - A.bend.centre).norm (), A.bend.radius + A.ornament.relief, 1e-12);
      }
    }
    EXPECT_NEAR ((A.templateToWorld (Eigen::Vector3d (0.5, 0.0, 0.0)) - A.bend.centre).norm (), A.bend.radius, 1e-12);
    // A copy of tile A's shape at every other tile's place and turn is a rigid copy of A:
    // all pairwise distances between its template points agree.
    for (const auto& B : s.instances) {
      Instance copy = B;
      copy.ornament = A.ornament;
      for (std::size_t i = 0; i + 1 < ts.size (); ++i) {
        const double da = (A.templateToWorld (ts[i]) - A.templateToWorld (ts[i + 1])).norm ();
        const double dc = (copy.templateToWorld (ts[i]) - copy.templateToWorld (ts[i + 1])).norm ();
        EXPECT_NEAR (da, dc, 1e-12);
      }
    }
  }
  EXPECT_EQ (turns.size (), s.instances.size ()) << "the tiles are turned each their own way";
  // Dome points are outside every tile's footprint.
  const Scene dense = make ("ornaments", 40000);
  for (const auto& t : dense.truth) {
    const Eigen::Vector3d p = pos (t);
    if (t.instance != 0 || std::abs ((p - dense.instances[0].bend.centre).norm () - 4.0) > 1e-5 || t.y < 3.5)
      continue;
    for (const auto& tile : dense.instances) {
      const Eigen::Vector3d l = tile.bend.worldToLocal (p);
      if (l.allFinite ()) {
        EXPECT_GE (std::abs (l.x ()) / tile.ornament.a + std::abs (l.y ()) / tile.ornament.b, 1.0 - 1e-5)
            << "dome point inside tile " << tile.id;
      }
    }
  }
}

// ------------------------------------------------------------------ street

namespace
{

// The facade's layout, written out: columns at x = 2.2 + 4.4 c, floors at y = 1.2, 5, 8.8,
// a 22 × 12.2 wall, the door (1.4 × 2.6, 0.4 deep) at x = 8.8.
const double kStreetColumnX[5] = {2.2, 6.6, 11.0, 15.4, 19.8};
const double kStreetFloorY[3] = {1.2, 5.0, 8.8};

/** Area of facade k's wall front (z = 0): 22 × 12.2 minus its door and its openings. */
double
streetWallArea (const Scene& s, int k)
{
  double a = 22.0 * 12.2 - 1.4 * 2.6;
  for (const auto& w : s.instances)
    if (w.facade == k) {
      const double r = 0.5 * w.window.width;
      a -= w.window.width * (w.window.height - r) + 0.5 * kPi * r * r;
    }
  return a;
}

} // namespace

TEST (SynthScenesStreet, TwelveFacadesOfFifteenWindowsSideBySide)
{
  const Scene s = make ("street", 20000);
  ASSERT_EQ (s.instances.size (), 180u);
  EXPECT_EQ (s.bbox_min, Eigen::Vector3d (0.0, 0.0, -0.4));
  EXPECT_EQ (s.bbox_max, Eigen::Vector3d (264.0, 13.0, 0.55));
  std::set<std::vector<double>> latents;
  for (int i = 0; i < 180; ++i) {
    const Instance& w = s.instances[i];
    const int k = i / 15, f = (i % 15) / 5, c = i % 5;
    SCOPED_TRACE ("instance " + std::to_string (i + 1));
    ASSERT_EQ (w.id, i + 1);
    EXPECT_EQ (w.kind, InstanceKind::Window);
    EXPECT_EQ (w.class_name, "window");
    EXPECT_EQ (w.group, 0);
    EXPECT_EQ (w.facade, k);
    EXPECT_EQ (w.row, f);
    EXPECT_EQ (w.column, 5 * k + c);
    // Window (f, c) of facade k sits where the facade has it, moved by 22 k.
    EXPECT_NEAR (w.origin.x (), 22.0 * k + kStreetColumnX[c], 1e-12);
    const double local_x = std::fmod (w.origin.x (), 22.0);
    EXPECT_TRUE (std::any_of (std::begin (kStreetColumnX), std::end (kStreetColumnX), [local_x] (double x) {
      return std::abs (local_x - x) < 1e-12;
    })) << local_x;
    EXPECT_EQ (w.origin.y (), kStreetFloorY[f]);
    EXPECT_EQ (w.origin.z (), 0.0);
    EXPECT_EQ (w.axes, Eigen::Matrix3d::Identity ());
    ASSERT_EQ (w.latent.size (), 2u);
    EXPECT_EQ (w.latent[0], w.window.width);
    EXPECT_EQ (w.latent[1], w.window.height);
    EXPECT_GE (w.latent[0], 1.2);
    EXPECT_LE (w.latent[0], 1.8);
    EXPECT_GE (w.latent[1], 2.0);
    EXPECT_LE (w.latent[1], 3.0);
    EXPECT_EQ (w.window.depth, 0.3);
    EXPECT_NEAR ((w.bbox_min - (w.origin + Eigen::Vector3d (-0.5 * w.latent[0], 0.0, -0.3))).norm (), 0.0, 1e-12);
    EXPECT_NEAR ((w.bbox_max - (w.origin + Eigen::Vector3d (0.5 * w.latent[0], w.latent[1], 0.0))).norm (), 0.0, 1e-12);
    latents.insert (w.latent);
  }
  // Each facade draws its own windows: no two windows of the street are alike.
  EXPECT_EQ (latents.size (), 180u);

  const nlohmann::ordered_json j = s.toJson ();
  EXPECT_EQ (json::asString (j.at ("scene")), "street");
  EXPECT_EQ (json::asString (j.at ("groups").at (0).at ("class")), "window");
  EXPECT_EQ (json::asInt (j.at ("groups").at (0).at ("num_instances")), 180);
  ASSERT_EQ (j.at ("instances").size (), 180u);
  for (int i = 0; i < 180; ++i) {
    const nlohmann::ordered_json& w = j.at ("instances").at (i);
    EXPECT_EQ (json::asInt (w.at ("id")), i + 1);
    EXPECT_EQ (json::asInt (w.at ("facade")), i / 15);
    EXPECT_EQ (json::asInt (w.at ("floor")), (i % 15) / 5);
    EXPECT_EQ (json::asInt (w.at ("column")), 5 * (i / 15) + i % 5);
  }
  EXPECT_FALSE (make ("facade", 1000).toJson ().at ("instances").at (0).contains ("facade"));
}

TEST (SynthScenesStreet, TemplatesAreExactOnEveryWindow)
{
  // In double precision: template points of every face map onto their window and back.
  const Scene s = make ("street", 1000, 0.0, 0.0, 2);
  std::vector<Eigen::Vector3d> ts = {
      {0.2, 0.7, 1.0}, {-0.35, 1.3, 1.0}, {0.1, 0.0, 0.6}, {0.5, 0.5, 0.2}, {-0.5, 0.9, 0.8}};
  for (double th = 0.0; th <= kPi + 1e-12; th += kPi / 8)
    ts.emplace_back (0.5 * std::cos (th), 1.0 + 0.5 * std::sin (th), 0.4);
  for (const auto& w : s.instances)
    for (const auto& t : ts) {
      const Eigen::Vector3d p = w.templateToWorld (t);
      EXPECT_LE (w.distanceToSurface (p), 1e-9) << w.id << ": " << t.transpose ();
      EXPECT_LE ((w.worldToTemplate (p) - t).norm (), 1e-9) << w.id << ": " << t.transpose ();
      EXPECT_GE (p.x (), 22.0 * w.facade);
      EXPECT_LE (p.x (), 22.0 * (w.facade + 1));
    }
}

TEST (SynthScenesStreet, PointsCoverTheWholeStreetByAreaOnTheExactSurface)
{
  const Scene s = make ("street", 120000);
  ASSERT_EQ (s.cloud.size (), 120000u);
  const double tol = floatTolerance (s);
  std::vector<std::size_t> wall (12, 0), door (12, 0);
  std::size_t cap_left = 0, cap_right = 0;
  for (std::size_t i = 0; i < s.truth.size (); ++i) {
    const auto& t = s.truth[i];
    const Eigen::Vector3d p = pos (t);
    const Eigen::Vector3d n (s.cloud[i].normal_x, s.cloud[i].normal_y, s.cloud[i].normal_z);
    ASSERT_GE (t.x, 0.0f);
    ASSERT_LE (t.x, 264.0f);
    const int k = std::min (11, static_cast<int> (std::floor (t.x / 22.0)));
    if (t.instance > 0) {
      const Instance& w = s.instances[t.instance - 1];
      ASSERT_GE (t.x, 22.0 * w.facade - 1e-5);
      ASSERT_LE (t.x, 22.0 * (w.facade + 1) + 1e-5);
      EXPECT_LE (w.distanceToSurface (p), tol) << "point " << i;
      EXPECT_LE ((w.templateToWorld (tmpl (t)) - p).norm (), tol + 1e-6 * w.diagonal) << "point " << i;
      EXPECT_LE ((w.worldToTemplate (p) - tmpl (t)).norm (), 1e-4) << "point " << i;
      continue;
    }
    if (std::abs (t.z) < 1e-6) { // the wall front: outside the door and every opening
      ++wall[k];
      const double dx = t.x - (22.0 * k + 8.8);
      EXPECT_FALSE (std::abs (dx) < 0.7 - 1e-5 && t.y < 2.6 - 1e-5) << "wall point in the door of facade " << k;
      for (const auto& w : s.instances) {
        const double r = 0.5 * w.window.width, hs = w.window.height - r;
        const double x = t.x - w.origin.x (), y = t.y - w.origin.y ();
        EXPECT_FALSE (std::abs (x) < r - 1e-5 && y > 1e-5 && (y < hs || std::hypot (x, y - hs) < r - 1e-5))
            << "wall point (" << t.x << ", " << t.y << ") inside window " << w.id;
      }
    }
    else if (std::abs (t.z + 0.4) < 1e-5) { // a door leaf, in a door of the street
      ++door[k];
      EXPECT_LE (std::abs (t.x - (22.0 * k + 8.8)), 0.7 + 1e-5);
      EXPECT_LE (t.y, 2.6 + 1e-5);
    }
    else if (t.y > 12.2 + 1e-4 && std::abs (std::abs (n.x ()) - 1.0) < 1e-12) { // a cornice end cap
      EXPECT_TRUE (t.x == 0.0f || t.x == 264.0f) << "an end cap inside the street at x = " << t.x;
      cap_left += t.x == 0.0f && n.x () < 0.0;
      cap_right += t.x == 264.0f && n.x () > 0.0;
    }
  }
  EXPECT_GT (cap_left, 0u);
  EXPECT_GT (cap_right, 0u);
  // Uniform by area over the whole street (see RandomDensityIsUniformByArea): every window
  // and every facade's wall gets λ × its area, λ estimated from all windows together.
  const UniformByArea u = expectInstancesUniformByArea (s);
  for (int k = 0; k < 12; ++k) {
    const double a = streetWallArea (s, k);
    EXPECT_NEAR (static_cast<double> (wall[k]), u.lambda * a, u.tolerance (a)) << "wall of facade " << k;
    EXPECT_NEAR (static_cast<double> (door[k]), u.lambda * 1.4 * 2.6, u.tolerance (1.4 * 2.6))
        << "door of facade " << k;
  }
}

TEST (SynthScenesStreet, SameSeedSameBytesAndTheGeometryDependsOnTheSeedOnly)
{
  for (const auto& sampling : samplingNames ()) {
    SCOPED_TRACE (sampling);
    const Scene a = make ("street", 20000, 0.002, 0.2, 7, sampling);
    const Scene b = make ("street", 20000, 0.002, 0.2, 7, sampling);
    EXPECT_TRUE (sameCloud (a.cloud, b.cloud));
    EXPECT_TRUE (sameCloud (a.truth, b.truth));
    EXPECT_TRUE (sameCloud (a.hole, b.hole));
    EXPECT_EQ (json::dump (a.toJson ()), json::dump (b.toJson ()));
    const Scene c = make ("street", 20000, 0.002, 0.2, 8, sampling);
    EXPECT_FALSE (sameCloud (a.truth, c.truth));
    // N, noise, hole and sampling do not move a window.
    const Scene d = make ("street", 3000, 0.0, 0.0, 7, sampling == "random" ? "grid" : "random");
    for (std::size_t i = 0; i < a.instances.size (); ++i) {
      EXPECT_EQ (a.instances[i].latent, d.instances[i].latent);
      EXPECT_EQ (a.instances[i].origin, d.instances[i].origin);
      EXPECT_NE (a.instances[i].latent, c.instances[i].latent);
    }
  }
}

TEST (SynthScenesStreet, HoleOnAnyOfThe180Windows)
{
  SceneOptions o;
  o.scene = "street";
  o.num_points = 40000;
  o.hole = 0.3;
  o.seed = 3;
  EXPECT_EQ (o.check (), "");
  o.hole_instance = 180;
  EXPECT_EQ (o.check (), "");
  const Scene holed = generateScene (o);
  o.hole = 0.0;
  o.hole_instance = 0;
  const Scene full = generateScene (o);
  ASSERT_EQ (holed.hole_instance, 180);
  const Instance& last = holed.instances[179];
  EXPECT_EQ (last.facade, 11);
  EXPECT_EQ (last.num_points + last.num_hole_points, full.instances[179].num_points);
  EXPECT_EQ (last.num_hole_points, static_cast<std::size_t> (std::llround (0.3 * full.instances[179].num_points)));
  EXPECT_EQ (holed.hole.size (), last.num_hole_points);
  for (const auto& p : holed.hole) {
    EXPECT_EQ (p.instance, 180);
    EXPECT_GE (p.x, 242.0f);
  }
  o.hole = 0.3;
  o.hole_instance = 181;
  EXPECT_NE (o.check ().find ("[1, 180]"), std::string::npos) << o.check ();
  EXPECT_THROW (generateScene (o), ParameterError);
  // A hole chosen from the seed is on one of the 180.
  o.hole_instance = 0;
  const Scene any = generateScene (o);
  EXPECT_GE (any.hole_instance, 1);
  EXPECT_LE (any.hole_instance, 180);
  EXPECT_GT (any.hole.size (), 0u);
}

TEST (SynthScenesStreet, ScanlineStationInFrontOfTheMiddleSeesTheWholeStreet)
{
  const Scene s = make ("street", 100000, 0.0, 0.0, 1, "scanline");
  EXPECT_EQ (s.scanner.position, Eigen::Vector3d (132.0, 1.6, 150.0));
  EXPECT_EQ (s.scanner.up, Eigen::Vector3d::UnitY ());
  EXPECT_NEAR ((s.scanner.forward + Eigen::Vector3d::UnitZ ()).norm (), 0.0, 1e-12);
  float x0 = 264.0f, x1 = 0.0f;
  for (std::size_t i = 0; i < s.truth.size (); ++i) {
    const Eigen::Vector3d n (s.cloud[i].normal_x, s.cloud[i].normal_y, s.cloud[i].normal_z);
    ASSERT_GT (n.dot (s.scanner.position - pos (s.truth[i])), 0.0) << "point " << i << " faces away";
    x0 = std::min (x0, s.truth[i].x);
    x1 = std::max (x1, s.truth[i].x);
  }
  EXPECT_LT (x0, 1.0f);
  EXPECT_GT (x1, 263.0f);
  for (const auto& w : s.instances)
    EXPECT_GT (w.num_points, 0u) << "instance " << w.id;
}

TEST (SynthScenesOptions, BadOptionsAreRejected)
{
  SceneOptions o;
  EXPECT_EQ (o.check (), "");
  const auto bad = [] (auto&& change) {
    SceneOptions x;
    change (x);
    EXPECT_NE (x.check (), "");
    EXPECT_THROW (generateScene (x), ParameterError);
  };
  bad ([] (SceneOptions& x) { x.scene = "cathedral"; });
  bad ([] (SceneOptions& x) { x.num_points = 0; });
  bad ([] (SceneOptions& x) { x.num_points = -3; });
  bad ([] (SceneOptions& x) { x.num_points = SceneOptions::kMaxPoints + 1; });
  bad ([] (SceneOptions& x) { x.noise = -0.001; });
  bad ([] (SceneOptions& x) { x.noise = std::nan (""); });
  bad ([] (SceneOptions& x) { x.hole = 1.0; });
  bad ([] (SceneOptions& x) { x.hole = -0.1; });
  bad ([] (SceneOptions& x) { x.hole_instance = 16; });
  bad ([] (SceneOptions& x) { x.seed = (std::uint64_t (1) << 53) + 1; });
  bad ([] (SceneOptions& x) { x.sampling = "bogus"; });
  bad ([] (SceneOptions& x) { x.sampling = ""; });
  bad ([] (SceneOptions& x) {
    x.scene = "ornaments";
    x.hole_instance = 12;
  });
  EXPECT_NE (SceneOptions{"cathedral"}.check ().find ("facade, keyboard, mullions, ornaments, street"),
             std::string::npos);
  SceneOptions b;
  b.sampling = "bogus";
  EXPECT_NE (b.check ().find ("random, grid, scanline"), std::string::npos);
  EXPECT_EQ (SceneOptions ().sampling, "random");
}

TEST (SynthScenesOptions, TinyScenesWork)
{
  for (const auto& name : sceneNames ())
    for (const auto& sampling : samplingNames ()) {
      SCOPED_TRACE (name + " " + sampling);
      const Scene s = make (name, 1, 0.0, 0.5, 1, sampling);
      EXPECT_EQ (s.cloud.size () + s.hole.size (), 1u);
      const Scene t = make (name, 50, 0.0, 0.0, 1, sampling);
      EXPECT_EQ (t.cloud.size (), 50u);
    }
}

TEST (SynthScenesOptions, NamesCountsAndDescriptions)
{
  EXPECT_EQ (sceneNames (), kAllScenes);
  EXPECT_EQ (samplingNames (), kSamplings);
  EXPECT_EQ (sceneInstanceCount ("facade"), 15);
  EXPECT_EQ (sceneInstanceCount ("keyboard"), 62);
  EXPECT_EQ (sceneInstanceCount ("mullions"), 10);
  EXPECT_EQ (sceneInstanceCount ("ornaments"), 11);
  EXPECT_EQ (sceneInstanceCount ("street"), 180);
  EXPECT_EQ (sceneInstanceCount ("cathedral"), 0);
  for (const auto& name : sceneNames ()) {
    EXPECT_FALSE (sceneDescription (name).empty ());
    const Scene s = make (name, 3000);
    const nlohmann::ordered_json j = s.toJson ();
    EXPECT_EQ (j.at ("groups").size (), 1u);
    EXPECT_EQ (json::asInt (j.at ("groups").at (0).at ("dimension")), 2);
    EXPECT_EQ (j.at ("groups").at (0).at ("latent_names").size (), 2u);
    EXPECT_EQ (json::asString (j.at ("groups").at (0).at ("class")), s.instances[0].class_name);
    EXPECT_EQ (json::asString (j.at ("options").at ("sampling")), "random");
    EXPECT_FALSE (j.contains ("scanner"));
    EXPECT_TRUE (make (name, 3000, 0.0, 0.0, 1, "scanline").toJson ().contains ("scanner"));
  }
}
