/*
 * Synthetic scenes (pcl_subsym::synth): exact surfaces, normals and template
 * coordinates, counts, density, determinism, noise and holes, checked against formulas
 * written out here independently of the generator.
 */
#include <gtest/gtest.h>

#include <pcl_subsym/synth/scenes.h>

#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <numeric>
#include <stdexcept>

using namespace pcl_subsym;
using namespace pcl_subsym::synth;

namespace
{

constexpr double kPi = 3.14159265358979323846;

Scene
make (const std::string& name, long long n = 20000, double noise = 0.0, double hole = 0.0, std::uint64_t seed = 1)
{
  SceneOptions o;
  o.scene = name;
  o.num_points = n;
  o.noise = noise;
  o.hole = hole;
  o.seed = seed;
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

/** The normals a surface point may have, from its template coordinates alone (several at
  * edges): window faces and key faces written out from the shape definitions. */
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
  else {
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
  return n;
}

/** Surface area of one instance, from its latent parameters. */
double
instanceArea (const Instance& inst)
{
  if (inst.kind == InstanceKind::Window) {
    const double w = inst.latent[0], h = inst.latent[1], r = 0.5 * w, hs = h - r, d = inst.window.depth;
    return (w * hs + 0.5 * kPi * r * r) + (w + 2.0 * hs + kPi * r) * d;
  }
  const double W = inst.latent[0], H = inst.latent[1], D = inst.key.depth, t = inst.key.taper;
  const double L = std::hypot (H, t);
  return (W - 2 * t) * (D - 2 * t) + 2.0 * L * (D - t) + 2.0 * L * (W - t);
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

bool
sameBytes (const void* a, const void* b, std::size_t n)
{
  return std::memcmp (a, b, n) == 0;
}

template <typename PointT> bool
sameCloud (const pcl::PointCloud<PointT>& a, const pcl::PointCloud<PointT>& b)
{
  if (a.size () != b.size ())
    return false;
  for (std::size_t i = 0; i < a.size (); ++i)
    if (!sameBytes (&a[i], &b[i], sizeof (PointT)))
      return false;
  return true;
}

class SynthScenes : public ::testing::TestWithParam<std::string>
{};

} // namespace

TEST_P (SynthScenes, InstancePointsLieOnTheirAnalyticSurfaceWithExactNormalsAndTemplates)
{
  const Scene s = make (GetParam ());
  ASSERT_EQ (s.cloud.size (), 20000u);
  ASSERT_EQ (s.truth.size (), s.cloud.size ());
  ASSERT_EQ (static_cast<int> (s.instances.size ()), sceneInstanceCount (GetParam ()));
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
    const double tol = 1e-5 * inst.diagonal;
    EXPECT_LE (inst.distanceToSurface (p), tol) << "point " << i << " of instance " << inst.id;
    // Template coordinates: in range, and they reproduce the position exactly.
    const Eigen::Vector3d tc = tmpl (t);
    EXPECT_GE (tc.x (), -0.5 - 1e-6);
    EXPECT_LE (tc.x (), 0.5 + 1e-6);
    EXPECT_GE (tc.z (), -1e-6);
    EXPECT_LE (tc.z (), 1.0 + 1e-6);
    EXPECT_GE (tc.y (), inst.kind == InstanceKind::Window ? -1e-6 : -0.5 - 1e-6);
    EXPECT_LE (tc.y (), inst.kind == InstanceKind::Window ? 1.5 + 1e-6 : 0.5 + 1e-6);
    EXPECT_LE ((inst.templateToWorld (tc) - p).norm (), tol) << "point " << i;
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
  EXPECT_GT (checked, s.truth.size () / 5);
}

TEST_P (SynthScenes, TemplateCoordinatesMapInstancesOntoEachOther)
{
  const Scene s = make (GetParam ());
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
  ASSERT_GT (pa.size (), 100u);
  ASSERT_GT (pb.size (), 100u);
  // Lipschitz bound of B's template → world map: its largest scale factor.
  const double lip = A.kind == InstanceKind::Window
                         ? std::max ({B.window.width, B.window.straightHeight (), B.window.depth})
                         : std::max ({B.key.width, B.key.depth, B.key.height});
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
  // B's template coordinates cover A's: a mapped point of A is typically closer to a
  // point of B in template space than B's points are to each other.
  std::vector<double> own_gap;
  for (const auto i : pb) {
    double best = 1e30;
    for (const auto j : pb)
      if (j != i)
        best = std::min (best, (tmpl (s.truth[j]) - tmpl (s.truth[i])).norm ());
    own_gap.push_back (best);
  }
  const auto median = [] (std::vector<double> v) {
    std::nth_element (v.begin (), v.begin () + v.size () / 2, v.end ());
    return v[v.size () / 2];
  };
  EXPECT_LT (median (template_gap), median (own_gap));
}

TEST_P (SynthScenes, CountsAddUpAndDensityIsUniform)
{
  const Scene s = make (GetParam ());
  std::size_t sum = s.num_background_points;
  std::map<int, std::size_t> per;
  for (const auto& t : s.truth)
    ++per[t.instance];
  EXPECT_EQ (per[0], s.num_background_points);
  double density = 0.0;
  for (const auto& inst : s.instances) {
    sum += inst.num_points;
    EXPECT_EQ (per[inst.id], inst.num_points);
    EXPECT_EQ (inst.num_hole_points, 0u);
    density += inst.num_points / instanceArea (inst);
  }
  EXPECT_EQ (sum, 20000u);
  density /= static_cast<double> (s.instances.size ());
  // Every instance gets points in proportion to its area (±2 points of rounding).
  for (const auto& inst : s.instances)
    EXPECT_NEAR (static_cast<double> (inst.num_points), density * instanceArea (inst), 2.0 + 0.01 * inst.num_points)
        << "instance " << inst.id;
  // The background has the same density: count the points of a strip of it that is free
  // of openings and keys (facade: left of the first column; keyboard: the front margin).
  const bool facade = GetParam () == "facade";
  const double x0 = facade ? 0.1 : 0.5, x1 = facade ? 1.2 : 14.5, y0 = facade ? 0.1 : -0.35, y1 = facade ? 12.1 : -0.05;
  const double strip = (x1 - x0) * (y1 - y0);
  std::size_t in_strip = 0;
  for (const auto& t : s.truth)
    if (t.x >= x0 && t.x <= x1 && t.y >= y0 && t.y <= y1 && std::abs (t.z) < 1e-6)
      ++in_strip;
  EXPECT_NEAR (in_strip, density * strip, 0.05 * density * strip);
  // Near-uniform spacing: nearest-neighbour distances vary little (a uniform random
  // sample has a coefficient of variation ≈ 0.52; measured here 0.19 facade, 0.24 keyboard).
  const auto nn = nearestNeighbourDistances (s.truth);
  const double mean = std::accumulate (nn.begin (), nn.end (), 0.0) / nn.size ();
  double var = 0.0;
  for (const auto d : nn)
    var += (d - mean) * (d - mean);
  const double cv = std::sqrt (var / nn.size ()) / mean;
  EXPECT_LT (cv, 0.30) << "mean nn spacing " << mean;
  // In units of the cell size h = 1 / sqrt (density): measured 0.77 facade, 0.73 keyboard.
  EXPECT_NEAR (mean * std::sqrt (density), 0.75, 0.1);
}

TEST_P (SynthScenes, SameSeedSameScene)
{
  const Scene a = make (GetParam (), 5000, 0.002, 0.2, 7);
  const Scene b = make (GetParam (), 5000, 0.002, 0.2, 7);
  EXPECT_TRUE (sameCloud (a.cloud, b.cloud));
  EXPECT_TRUE (sameCloud (a.truth, b.truth));
  EXPECT_TRUE (sameCloud (a.hole, b.hole));
  EXPECT_EQ (a.toJson ().dump (), b.toJson ().dump ());
}

TEST_P (SynthScenes, LatentsDependOnTheSeedOnly)
{
  const Scene a = make (GetParam (), 2000, 0.0, 0.0, 1);
  const Scene a_dense = make (GetParam (), 30000, 0.005, 0.3, 1);
  const Scene b = make (GetParam (), 2000, 0.0, 0.0, 2);
  ASSERT_EQ (a.instances.size (), b.instances.size ());
  std::size_t differ = 0;
  for (std::size_t i = 0; i < a.instances.size (); ++i) {
    EXPECT_EQ (a.instances[i].latent, a_dense.instances[i].latent) << "N, noise or hole changed the geometry";
    EXPECT_EQ (a.instances[i].origin, a_dense.instances[i].origin);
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

TEST_P (SynthScenes, NoiseHasTheRequestedStandardDeviationAndKeepsTheTruth)
{
  const Scene clean = make (GetParam (), 20000, 0.0);
  const Scene noisy = make (GetParam (), 20000, 0.002);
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

TEST_P (SynthScenes, HoleRemovesAContiguousFractionOfOneInstance)
{
  const Scene full = make (GetParam (), 20000, 0.0, 0.0, 3);
  const Scene holed = make (GetParam (), 20000, 0.0, 0.25, 3);
  ASSERT_GT (holed.hole_instance, 0);
  const Instance& before = full.instances[holed.hole_instance - 1];
  const Instance& after = holed.instances[holed.hole_instance - 1];
  EXPECT_EQ (after.num_points + after.num_hole_points, before.num_points);
  EXPECT_EQ (after.num_hole_points, static_cast<std::size_t> (std::llround (0.25 * before.num_points)));
  EXPECT_EQ (holed.cloud.size () + holed.hole.size (), 20000u);
  EXPECT_EQ (holed.truth.size (), holed.cloud.size ());
  for (const auto& inst : holed.instances)
    if (inst.id != holed.hole_instance)
      EXPECT_EQ (inst.num_hole_points, 0u);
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
  // instance in its inner half, and the removed points form one connected piece.
  double radius = 0.0;
  for (const auto& p : holed.hole)
    radius = std::max (radius, (pos (p) - holed.hole_seed).norm ());
  for (const auto& p : holed.truth)
    if (p.instance == holed.hole_instance)
      EXPECT_GT ((pos (p) - holed.hole_seed).norm (), 0.5 * radius);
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

TEST_P (SynthScenes, AnalyticDistanceAgreesWithBruteForce)
{
  // A dense sampling of the instance surfaces: the analytic distance of a query point is
  // never more than the distance to the nearest sample, and not much less.
  const Scene s = make (GetParam (), 400000);
  const Instance& inst = s.instances[s.instances.size () / 2];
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

INSTANTIATE_TEST_SUITE_P (Scenes, SynthScenes, ::testing::Values ("facade", "keyboard"));

TEST (SynthScenesFacade, WallPointsAreOutsideEveryOpening)
{
  const Scene s = make ("facade");
  for (const auto& t : s.truth) {
    if (t.instance != 0 || std::abs (t.z) > 1e-6)
      continue;
    for (const auto& w : s.instances) {
      const double r = 0.5 * w.window.width, hs = w.window.height - r;
      const double x = t.x - w.origin.x (), y = t.y - w.origin.y ();
      const bool inside = std::abs (x) < r - 1e-5 && y > 1e-5 &&
                          (y < hs || std::hypot (x, y - hs) < r - 1e-5);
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

TEST (SynthScenesOptions, BadOptionsAreRejected)
{
  SceneOptions o;
  EXPECT_EQ (o.check (), "");
  const auto bad = [] (auto&& change) {
    SceneOptions x;
    change (x);
    EXPECT_NE (x.check (), "");
    EXPECT_THROW (generateScene (x), std::invalid_argument);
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
  EXPECT_NE (SceneOptions{"cathedral"}.check ().find ("facade, keyboard"), std::string::npos);
}

TEST (SynthScenesOptions, TinyScenesWork)
{
  for (const auto& name : sceneNames ()) {
    const Scene s = make (name, 1, 0.0, 0.5);
    EXPECT_EQ (s.cloud.size () + s.hole.size (), 1u);
    const Scene t = make (name, 50);
    EXPECT_EQ (t.cloud.size (), 50u);
  }
}
