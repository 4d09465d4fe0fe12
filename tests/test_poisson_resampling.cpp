/*
 * Stage 1: PoissonResampling and poissonResample.
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/surface/poisson_resampling.h>
#include <pcl_subsym/synth/scenes.h>

#include <pcl/common/io.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <cmath>
#include <iostream>
#include <limits>
#include <memory>

using pcl_subsym::loadCloud;
using pcl_subsym::LoadedCloud;
using pcl_subsym::PoissonOptions;
using pcl_subsym::poissonResample;
namespace synth = pcl_subsym::synth;
using Resampler = pcl_subsym::PoissonResampling;
using pcl_subsym::test::ScratchDir;

namespace
{
using Cloud = pcl::PointCloud<pcl::PointNormal>;

/** RMS and maximum distance of `query` points to their nearest point of `ref`. */
std::pair<double, double>
distanceTo (const Cloud& query, const Cloud::ConstPtr& ref)
{
  pcl::KdTreeFLANN<pcl::PointNormal> tree;
  tree.setInputCloud (ref);
  std::vector<int> idx (1);
  std::vector<float> d2 (1);
  double sum = 0.0, mx = 0.0;
  for (const auto& p : query) {
    tree.nearestKSearch (p, 1, idx, d2);
    sum += d2[0];
    mx = std::max (mx, std::sqrt (static_cast<double> (d2[0])));
  }
  return {std::sqrt (sum / std::max<std::size_t> (query.size (), 1)), mx};
}

Cloud::Ptr
cloudOf (const synth::Scene& s)
{
  return Cloud::Ptr (new Cloud (s.cloud));
}

/** The fixture of every PoissonResampling test. facade () is the noisy facade of the
  * brief (60k points, noise 0.2 % of the longest side, exact normals), its resampling
  * with the defaults, and a dense clean reference of the same surface (same seed: the
  * geometry depends on the seed only), computed once, on first use. */
class PoissonResampling : public ::testing::Test
{
protected:
  struct Facade
  {
    synth::Scene scene;
    Cloud::Ptr clean, input;
    Resampler poisson;
    Cloud vertices;
    std::vector<pcl::Vertices> polygons;
    std::vector<int> nearest;
  };
  static const Facade&
  facade ()
  {
    static const std::unique_ptr<Facade> f = [] {
      auto f = std::make_unique<Facade> ();
      synth::SceneOptions o;
      o.scene = "facade";
      o.num_points = 60000;
      o.noise = 0.002;
      o.seed = 7;
      f->scene = synth::generateScene (o);
      o.num_points = 600000;
      o.noise = 0.0;
      f->clean.reset (new Cloud (synth::generateScene (o).cloud));
      f->input = cloudOf (f->scene);
      f->poisson.setInputCloud (f->input);
      f->poisson.compute (f->vertices, f->polygons, f->nearest);
      return f;
    }();
    return *f;
  }
};
} // namespace

TEST_F (PoissonResampling, EveryInputPointMapsToANearbyVertex)
{
  const Facade& F = facade ();
  ASSERT_FALSE (F.vertices.empty ());
  ASSERT_EQ (F.nearest.size (), F.input->size ());
  const double spacing = F.poisson.getUsedSpacing ();
  double worst = 0.0, sum = 0.0;
  std::size_t beyond3 = 0;
  for (std::size_t i = 0; i < F.nearest.size (); ++i) {
    const int v = F.nearest[i];
    ASSERT_GE (v, 0);
    ASSERT_LT (static_cast<std::size_t> (v), F.vertices.size ());
    const double d = (F.vertices[v].getVector3fMap () - (*F.input)[i].getVector3fMap ()).norm ();
    worst = std::max (worst, d);
    sum += d;
    beyond3 += d > 3.0 * spacing;
  }
  const double mean = sum / F.nearest.size ();
  std::cout << "[ measured ] spacing " << spacing << ", noise sigma " << F.scene.noise_sigma << ", depth "
            << F.poisson.getUsedDepth () << ", " << F.poisson.getNumPoissonVertices () << " Poisson vertices, "
            << F.vertices.size () << " kept, " << F.polygons.size () << " faces; input→vertex mean " << mean << ", max "
            << worst << ", beyond 3 spacings " << beyond3 << std::endl;
  EXPECT_EQ (F.poisson.getUsedDepth (), 8); // the documented example of depthForSpacing
  // The noise (σ = 0.75 spacing here) dominates: measured mean 0.88, max 3.6 spacings
  // (a 4.8 σ outlier); beyond 3 spacings (4 σ) only a handful.
  EXPECT_LT (mean, 1.25 * spacing);
  EXPECT_LT (worst, 5.0 * spacing);
  EXPECT_LE (beyond3, F.nearest.size () / 1000);
}

TEST_F (PoissonResampling, MeshIsCloserToTheCleanSurfaceThanTheNoisyInput)
{
  const Facade& F = facade ();
  const auto noisy = distanceTo (*F.input, F.clean);
  const auto mesh = distanceTo (F.vertices, F.clean);
  std::cout << "[ measured ] RMS distance to the clean surface: input " << noisy.first << " (noise sigma "
            << F.scene.noise_sigma << "), mesh vertices " << mesh.first << " (max " << mesh.second << ")" << std::endl;
  EXPECT_LT (mesh.first, noisy.first);
  // Measured 0.44 × the input's RMS (seed 7); the floor leaves room for other PCL builds.
  EXPECT_LT (mesh.first, 0.55 * noisy.first);
}

TEST_F (PoissonResampling, VertexNormalsAreUnitAndAgreeWithTheInput)
{
  const Facade& F = facade ();
  pcl::KdTreeFLANN<pcl::PointNormal> tree;
  tree.setInputCloud (F.input);
  std::vector<int> idx (1);
  std::vector<float> d2 (1);
  std::size_t agree = 0;
  for (const auto& v : F.vertices) {
    ASSERT_NEAR (v.getNormalVector3fMap ().norm (), 1.0f, 1e-4f);
    tree.nearestKSearch (v, 1, idx, d2);
    agree += v.getNormalVector3fMap ().dot ((*F.input)[idx[0]].getNormalVector3fMap ()) > 0.0f;
  }
  const double fraction = static_cast<double> (agree) / F.vertices.size ();
  std::cout << "[ measured ] vertex normals agreeing with the nearest input normal: " << fraction << std::endl;
  EXPECT_GT (fraction, 0.99); // measured 0.9993
  // Faces are wound with the normals: a face's normal agrees with its corners'.
  std::size_t wound = 0;
  for (const auto& f : F.polygons) {
    ASSERT_EQ (f.vertices.size (), 3u);
    const Eigen::Vector3f a = F.vertices[f.vertices[0]].getVector3fMap ();
    const Eigen::Vector3f n =
        (F.vertices[f.vertices[1]].getVector3fMap () - a).cross (F.vertices[f.vertices[2]].getVector3fMap () - a);
    wound += n.dot (F.vertices[f.vertices[0]].getNormalVector3fMap ()) > 0.0f;
  }
  EXPECT_GT (static_cast<double> (wound) / F.polygons.size (), 0.99);
}

namespace
{
/** Area of the faces whose centroid is farther than `far` from every point of `ref`,
  * and the total area. */
std::pair<double, double>
farArea (const Cloud& v, const std::vector<pcl::Vertices>& faces, const Cloud::ConstPtr& ref, double far)
{
  pcl::KdTreeFLANN<pcl::PointNormal> tree;
  tree.setInputCloud (ref);
  std::vector<int> idx (1);
  std::vector<float> d2 (1);
  double total = 0.0, away = 0.0;
  for (const auto& f : faces) {
    const Eigen::Vector3f a = v[f.vertices[0]].getVector3fMap (), b = v[f.vertices[1]].getVector3fMap (),
                          c = v[f.vertices[2]].getVector3fMap ();
    const double area = 0.5 * (b - a).cross (c - a).norm ();
    pcl::PointNormal m;
    m.getVector3fMap () = (a + b + c) / 3.0f;
    tree.nearestKSearch (m, 1, idx, d2);
    total += area;
    if (std::sqrt (d2[0]) > far)
      away += area;
  }
  return {away, total};
}
} // namespace

TEST_F (PoissonResampling, TrimmingRemovesTheClosedSurfaceBehindTheWall)
{
  // The facade is a one-sided wall: Poisson closes it with a surface far behind it.
  synth::SceneOptions o;
  o.num_points = 20000;
  o.noise = 0.002;
  o.seed = 11;
  const Cloud::Ptr input = cloudOf (synth::generateScene (o));
  Resampler untrimmed, trimmed;
  untrimmed.setInputCloud (input);
  untrimmed.setTrimDistanceFactor (0.0);
  trimmed.setInputCloud (input);
  Cloud all, kept;
  std::vector<pcl::Vertices> all_faces, kept_faces;
  std::vector<int> nearest;
  untrimmed.compute (all, all_faces, nearest);
  trimmed.compute (kept, kept_faces, nearest);
  ASSERT_FALSE (all.empty ());
  ASSERT_FALSE (kept.empty ());
  EXPECT_EQ (untrimmed.getNumTrimmedVertices (), 0u);
  EXPECT_EQ (trimmed.getNumPoissonVertices (), all.size ());
  EXPECT_EQ (trimmed.getNumTrimmedVertices (), all.size () - kept.size ());
  const double spacing = trimmed.getUsedSpacing ();

  const auto before = farArea (all, all_faces, input, 5.0 * spacing);
  const auto after = farArea (kept, kept_faces, input, 5.0 * spacing);
  double area_behind = 0.0;
  for (const auto& f : all_faces) {
    float z = 0.0f;
    for (const auto v : f.vertices)
      z += all[v].z / 3.0f;
    if (z < -1.0f) {
      const Eigen::Vector3f a = all[f.vertices[0]].getVector3fMap ();
      area_behind +=
          0.5 * (all[f.vertices[1]].getVector3fMap () - a).cross (all[f.vertices[2]].getVector3fMap () - a).norm ();
    }
  }
  std::cout << "[ measured ] untrimmed: " << all.size () << " vertices, area " << before.second << " of which "
            << before.first << " farther than 5 spacings and " << area_behind
            << " more than 1 behind the wall; trimmed: " << kept.size () << " vertices, area " << after.second
            << ", far " << after.first << std::endl;
  // Untrimmed, a large part of the surface is nowhere near the data, most of it behind.
  EXPECT_GT (before.first, 0.3 * before.second);
  EXPECT_GT (area_behind, 0.2 * before.second);
  // Trimmed: every vertex within the trim distance, nothing behind the wall (the deepest
  // real surface is the door, 0.4 behind the front), no far area left.
  const auto kd = distanceTo (kept, input);
  EXPECT_LE (kd.second, trimmed.getUsedTrimDistance () + 1e-6);
  float zmin = std::numeric_limits<float>::infinity ();
  for (const auto& v : kept)
    zmin = std::min (zmin, v.z);
  EXPECT_GT (zmin, -0.4f - 3.0f * static_cast<float> (spacing));
  EXPECT_EQ (after.first, 0.0);
  EXPECT_LT (after.second, 0.7 * before.second);
}

TEST_F (PoissonResampling, DepthRuleOnCloudsOfKnownSpacing)
{
  // The rule itself: smallest d with 1.1 L / 2^d <= factor * spacing, clamped.
  EXPECT_EQ (Resampler::depthForSpacing (1.0, 1.1 / 256.0, 1.0), 8); // exactly 256 cells
  EXPECT_EQ (Resampler::depthForSpacing (1.0, 1.1 / 257.0, 1.0), 9);
  EXPECT_EQ (Resampler::depthForSpacing (1.0, 1.1 / 256.0, 2.0), 7);
  EXPECT_EQ (Resampler::depthForSpacing (1.0, 1e-9, 2.0), 12); // clamped
  EXPECT_EQ (Resampler::depthForSpacing (1.0, 0.5, 2.0), 6);
  EXPECT_EQ (Resampler::depthForSpacing (1.0, 0.0, 2.0), 6);
  EXPECT_EQ (Resampler::depthForSpacing (1.0, 1e-9, 2.0, 5, 10), 10);

  // On clouds: a gently curved sheet on a regular grid of spacing h = 1/100 (100 × 100
  // points): 1.1 · 0.99 / (2 h) = 54.5 → 6; unit-free (× 1000); factor 1 → 109 → 7.
  for (const float unit : {1.0f, 1000.0f}) {
    Cloud::Ptr sheet (new Cloud);
    const int n = 100;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        pcl::PointNormal p;
        p.x = unit * i / n;
        p.y = unit * j / n;
        p.z = unit * 0.02f * std::sin (3.0f * i / n);
        p.normal_x = p.normal_y = 0.0f;
        p.normal_z = 1.0f;
        sheet->push_back (p);
      }
    Resampler pr;
    pr.setInputCloud (sheet);
    Cloud v;
    std::vector<pcl::Vertices> f;
    std::vector<int> m;
    pr.compute (v, f, m);
    EXPECT_NEAR (pr.getUsedSpacing (), unit / n, 0.01 * unit / n) << unit;
    EXPECT_EQ (pr.getUsedDepth (), 6) << unit;
    EXPECT_FALSE (v.empty ());
    if (unit > 1.0f)
      continue;
    pr.setCellSpacingFactor (1.0);
    pr.compute (v, f, m);
    EXPECT_EQ (pr.getUsedDepth (), 7);
    pr.setDepth (6); // a given depth wins
    pr.compute (v, f, m);
    EXPECT_EQ (pr.getUsedDepth (), 6);
    EXPECT_FALSE (v.empty ());
  }
}

TEST_F (PoissonResampling, BadInputClearsTheOutput)
{
  const auto junk = [] (Cloud& v, std::vector<pcl::Vertices>& f, std::vector<int>& m) {
    v.resize (3);
    f.resize (2);
    m.assign (4, 1);
  };
  Cloud v;
  std::vector<pcl::Vertices> f;
  std::vector<int> m;
  Resampler pr;

  Cloud::Ptr empty (new Cloud);
  pr.setInputCloud (empty);
  junk (v, f, m);
  pr.compute (v, f, m);
  EXPECT_TRUE (v.empty () && f.empty () && m.empty ());

  // Points without normals (the zero normals of a PointNormal that nobody filled).
  Cloud::Ptr bare (new Cloud);
  for (int i = 0; i < 50; ++i)
    for (int j = 0; j < 50; ++j) {
      pcl::PointNormal p;
      p.x = i * 0.1f;
      p.y = j * 0.1f;
      p.z = 0.0f;
      p.normal_x = p.normal_y = p.normal_z = 0.0f;
      bare->push_back (p);
    }
  pr.setInputCloud (bare);
  junk (v, f, m);
  pr.compute (v, f, m);
  EXPECT_TRUE (v.empty () && f.empty () && m.empty ());

  // Only non-finite points.
  Cloud::Ptr nan (new Cloud);
  for (int i = 0; i < 50; ++i) {
    pcl::PointNormal p;
    p.x = p.y = p.z = std::numeric_limits<float>::quiet_NaN ();
    p.normal_z = 1.0f;
    nan->push_back (p);
  }
  pr.setInputCloud (nan);
  junk (v, f, m);
  pr.compute (v, f, m);
  EXPECT_TRUE (v.empty () && f.empty () && m.empty ());

  // All points in one place.
  Cloud::Ptr same (new Cloud);
  for (int i = 0; i < 50; ++i) {
    pcl::PointNormal p;
    p.x = p.y = p.z = 1.0f;
    p.normal_x = p.normal_y = 0.0f;
    p.normal_z = 1.0f;
    same->push_back (p);
  }
  pr.setInputCloud (same);
  junk (v, f, m);
  pr.compute (v, f, m);
  EXPECT_TRUE (v.empty () && f.empty () && m.empty ());

  // A valid cloud works; with invalid parameters it does not.
  for (auto& p : *bare)
    p.normal_z = 1.0f;
  pr.setInputCloud (bare);
  pr.compute (v, f, m);
  EXPECT_FALSE (v.empty ());
  EXPECT_EQ (m.size (), bare->size ());
  pr.setSamplesPerNode (-1.0f);
  junk (v, f, m);
  pr.compute (v, f, m);
  EXPECT_TRUE (v.empty () && f.empty () && m.empty ());
}

TEST_F (PoissonResampling, LoadedCloudRowsMapBackThroughTheMesh)
{
  ScratchDir dir ("poisson");
  synth::SceneOptions o;
  o.num_points = 20000;
  o.noise = 0.002;
  o.seed = 3;
  const synth::Scene s = synth::generateScene (o);
  // Rows every 97th are NaN: the loader drops them, the mapping must give −1 there.
  pcl::PointCloud<pcl::PointNormal> file = s.cloud;
  for (std::size_t i = 0; i < file.size (); i += 97)
    file[i].x = std::numeric_limits<float>::quiet_NaN ();
  file.is_dense = false;
  pcl::io::savePCDFileBinary (dir.file ("f.pcd"), file);
  const LoadedCloud in = loadCloud (dir.file ("f.pcd"));
  ASSERT_GT (in.num_dropped, 0u);

  std::vector<int> rows;
  const PoissonOptions opts;
  const LoadedCloud out = poissonResample (in, opts, rows);
  ASSERT_EQ (rows.size (), file.size ());
  EXPECT_EQ (out.row_to_analysis, rows);
  EXPECT_EQ (out.num_input_points, file.size ());
  EXPECT_EQ (out.num_dropped, in.num_dropped);
  EXPECT_FALSE (out.normals_from_file);
  ASSERT_FALSE (out.cloud->empty ());
  ASSERT_EQ (out.input_index.size (), out.cloud->size ());
  EXPECT_GT (out.scale.spacing, 0.0);
  EXPECT_NEAR (out.scale.diagonal, in.scale.diagonal, 0.02 * in.scale.diagonal);
  const double spacing = in.scale.spacing;
  for (std::size_t r = 0; r < rows.size (); ++r) {
    if (r % 97 == 0) {
      EXPECT_EQ (rows[r], -1) << r;
      continue;
    }
    ASSERT_GE (rows[r], 0) << r;
    ASSERT_LT (static_cast<std::size_t> (rows[r]), out.cloud->size ());
    const double d = ((*out.cloud)[rows[r]].getVector3fMap () - file[r].getVector3fMap ()).norm ();
    ASSERT_LT (d, 3.0 * spacing) << r;
  }
  // input_index: for each vertex a kept row, whose point is the vertex's nearest input.
  for (std::size_t v = 0; v < out.cloud->size (); ++v) {
    const std::size_t r = out.input_index[v];
    ASSERT_LT (r, file.size ());
    ASSERT_NE (r % 97, 0u);
    ASSERT_LT (((*out.cloud)[v].getVector3fMap () - file[r].getVector3fMap ()).norm (), 3.0 * spacing);
  }
  // Resampling a resampled cloud composes the maps (rows still reach vertices).
  std::vector<int> rows2;
  const LoadedCloud twice = poissonResample (out, opts, rows2);
  ASSERT_EQ (rows2.size (), file.size ());
  for (std::size_t r = 0; r < rows2.size (); ++r)
    EXPECT_EQ (rows2[r] < 0, r % 97 == 0) << r;
}

TEST_F (PoissonResampling, ResultsDoNotDependOnTheThreadCount)
{
  // Our passes run on `threads`; pcl::Poisson on poisson_threads (1 by default, since
  // PCL's parallel sums change the last bits with the thread count).
  synth::SceneOptions o;
  o.num_points = 8000;
  o.noise = 0.002;
  o.seed = 5;
  const Cloud::Ptr input = cloudOf (synth::generateScene (o));
  Cloud v1, v2;
  std::vector<pcl::Vertices> f1, f2;
  std::vector<int> m1, m2;
  Resampler one, two;
  one.setInputCloud (input);
  one.setNumberOfThreads (1);
  one.compute (v1, f1, m1);
  two.setInputCloud (input);
  two.setNumberOfThreads (2);
  two.compute (v2, f2, m2);
  ASSERT_FALSE (v1.empty ());
  ASSERT_EQ (v1.size (), v2.size ());
  ASSERT_EQ (f1.size (), f2.size ());
  EXPECT_EQ (m1, m2);
  for (std::size_t i = 0; i < v1.size (); ++i) {
    ASSERT_EQ (v1[i].getVector3fMap (), v2[i].getVector3fMap ()) << i;
    ASSERT_EQ (v1[i].getNormalVector3fMap (), v2[i].getNormalVector3fMap ()) << i;
  }
  for (std::size_t i = 0; i < f1.size (); ++i)
    ASSERT_EQ (f1[i].vertices, f2[i].vertices) << i;
}

TEST_F (PoissonResampling, ReconstructGivesTheSameMeshAsAPolygonMesh)
{
  const Facade& f = facade ();
  Resampler pr;
  pr.setInputCloud (f.input);
  pcl::PolygonMesh mesh;
  pr.reconstruct (mesh);
  ASSERT_EQ (mesh.polygons.size (), f.polygons.size ());
  for (std::size_t i = 0; i < f.polygons.size (); ++i)
    ASSERT_EQ (mesh.polygons[i].vertices, f.polygons[i].vertices) << "triangle " << i;
  Cloud vertices;
  pcl::fromPCLPointCloud2 (mesh.cloud, vertices);
  ASSERT_EQ (vertices.size (), f.vertices.size ());
  for (std::size_t i = 0; i < vertices.size (); ++i) {
    ASSERT_EQ (vertices[i].getVector3fMap (), f.vertices[i].getVector3fMap ()) << "vertex " << i;
    ASSERT_EQ (vertices[i].getNormalVector3fMap (), f.vertices[i].getNormalVector3fMap ()) << "vertex " << i;
  }
  EXPECT_EQ (pr.getNearestVertices (), f.nearest);
  EXPECT_EQ (pcl::getFieldIndex (mesh.cloud, "normal_z") >= 0, true);

  // A failure leaves an empty mesh and an empty map.
  pr.setInputCloud (Cloud::Ptr (new Cloud));
  pr.reconstruct (mesh);
  EXPECT_TRUE (mesh.polygons.empty ());
  EXPECT_EQ (mesh.cloud.width * mesh.cloud.height, 0u);
  EXPECT_TRUE (pr.getNearestVertices ().empty ());
}
