/*
 * The semi-supervised mode: the SEEDS.txt reader, the intrinsic descriptor on shapes
 * whose descriptor is known, the seeded graph and matching on a plate whose holes vary
 * in size (every hole must be found, its corners in the clicked order), and the tool on
 * a generated facade with clicks written from its truth, and on bad clicks.
 */
#include <gtest/gtest.h>

#include "scoring/scorer.h"
#include "scene_fixtures.h"
#include "tool_runner.h"

#include <pcl_subsym/features/intrinsic_descriptor.h>
#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/io/seeds_io.h>
#include <pcl_subsym/pipeline/pipeline.h>
#include <pcl_subsym/point_types.h>
#include <pcl_subsym/synth/scenes.h>

#include <nlohmann/json.hpp>

#include <pcl/io/pcd_io.h>
#include <pcl/search/kdtree.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <random>

using namespace pcl_subsym;
using namespace pcl_subsym::test;

namespace
{

std::string
problemOf (const std::string& text)
{
  try {
    parseSeeds (text, "SEEDS.txt");
  }
  catch (const InputError& e) {
    return e.what ();
  }
  return "";
}

/** The point (x, y, 0) with normal +z. */
pcl::PointNormal
planePoint (double x, double y)
{
  pcl::PointNormal p;
  p.x = static_cast<float> (x);
  p.y = static_cast<float> (y);
  p.z = 0.0f;
  p.normal_x = p.normal_y = 0.0f;
  p.normal_z = 1.0f;
  return p;
}

/** A grid of points with normal +z on the plane z = 0, kept where keep(x, y). */
template <typename Keep>
pcl::PointCloud<pcl::PointNormal>::Ptr
gridPlane (double half, double h, Keep keep)
{
  pcl::PointCloud<pcl::PointNormal>::Ptr c (new pcl::PointCloud<pcl::PointNormal>);
  const int n = static_cast<int> (std::lround (half / h));
  for (int i = -n; i <= n; ++i)
    for (int j = -n; j <= n; ++j) {
      const double x = i * h, y = j * h;
      if (!keep (x, y))
        continue;
      c->push_back (planePoint (x, y));
    }
  return c;
}

/** The descriptor of the point nearest to at (the origin by default). */
IntrinsicDescriptor
descriptorAtOrigin (const pcl::PointCloud<pcl::PointNormal>::Ptr& cloud, double radius,
                    const Eigen::Vector3f& at = Eigen::Vector3f::Zero ())
{
  pcl::search::KdTree<pcl::PointNormal>::Ptr tree (new pcl::search::KdTree<pcl::PointNormal>);
  tree->setInputCloud (cloud);
  pcl::PointNormal o;
  o.getVector3fMap () = at;
  pcl::Indices nn;
  std::vector<float> d2;
  tree->nearestKSearch (o, 1, nn, d2);
  IntrinsicDescriptorEstimation<pcl::PointNormal, pcl::PointNormal> est;
  est.setInputCloud (cloud);
  est.setInputNormals (cloud);
  est.setSearchMethod (tree);
  est.setRadiusSearch (radius);
  auto indices = std::make_shared<pcl::Indices> (nn);
  est.setIndices (indices);
  pcl::PointCloud<IntrinsicDescriptor> out;
  est.compute (out);
  EXPECT_EQ (out.size (), 1u);
  return out[0];
}

/** Clicks from a synthetic truth, as a user would make them: the four corners (in
  * template coordinates: lower left, lower right, upper right, upper left) of the two
  * instances whose point counts are nearest the median. */
std::string
seedsFromTruth (const pcl::PointCloud<PointSynthTruth>& truth)
{
  std::map<int, std::vector<int>> members;
  for (std::size_t i = 0; i < truth.size (); ++i)
    if (truth[i].instance > 0)
      members[truth[i].instance].push_back (static_cast<int> (i));
  std::vector<std::size_t> sizes;
  for (const auto& m : members)
    sizes.push_back (m.second.size ());
  std::sort (sizes.begin (), sizes.end ());
  const double median = static_cast<double> (sizes[sizes.size () / 2]);
  std::vector<int> ids;
  for (const auto& m : members)
    ids.push_back (m.first);
  std::stable_sort (ids.begin (), ids.end (), [&] (int a, int b) {
    return std::abs (members[a].size () - median) < std::abs (members[b].size () - median);
  });
  std::ostringstream out;
  out << "# x y z instance\n";
  for (int e = 0; e < 2; ++e) {
    const auto& idx = members[ids[e]];
    float u0 = INFINITY, u1 = -INFINITY, v0 = INFINITY, v1 = -INFINITY;
    for (const int i : idx) {
      u0 = std::min (u0, truth[i].tu);
      u1 = std::max (u1, truth[i].tu);
      v0 = std::min (v0, truth[i].tv);
      v1 = std::max (v1, truth[i].tv);
    }
    const int sign_u[4] = {-1, 1, 1, -1}, sign_v[4] = {-1, -1, 1, 1};
    for (int k = 0; k < 4; ++k) {
      int best = idx.front ();
      double best_score = -INFINITY;
      for (const int i : idx) {
        const double su = (truth[i].tu - u0) / (u1 - u0), sv = (truth[i].tv - v0) / (v1 - v0);
        const double score = sign_u[k] * su + sign_v[k] * sv;
        if (score > best_score) {
          best_score = score;
          best = i;
        }
      }
      out << truth[best].x << " " << truth[best].y << " " << truth[best].z << " " << ids[e] << "\n";
    }
  }
  return out.str ();
}

} // namespace

TEST (SeedsFile, ParsesExamplesInTheOrderTheirTagsAppear)
{
  const SeedExamples s = parseSeeds ("# clicks\n"
                                     "0 0 0 B\n1 0 0 A   # the other one\n\n"
                                     "0 1 0 B\n1 1 0 A\n0 2 0 B\n1 2 0 A\n",
                                     "SEEDS.txt");
  ASSERT_EQ (s.numExamples (), 2u);
  ASSERT_EQ (s.pointsPerExample (), 3u);
  EXPECT_EQ (s.tags[0], "B");
  EXPECT_EQ (s.tags[1], "A");
  EXPECT_EQ (s.points[1][2], Eigen::Vector3d (1, 2, 0));
  EXPECT_EQ (s.lines[0][0], 2);
  EXPECT_EQ (s.lines[1][2], 8);
}

TEST (SeedsFile, RejectsBadFilesNamingTheProblem)
{
  EXPECT_NE (problemOf ("0 0 0 A\n1 0 0 A\n2 0 0 A\n").find ("at least 2 examples"), std::string::npos);
  EXPECT_NE (
      problemOf ("0 0 0 A\n1 0 0 A\n2 0 0 A\n0 0 1 B\n1 0 1 B\n2 0 1 B\n3 0 1 B\n").find ("different point counts"),
      std::string::npos);
  EXPECT_NE (problemOf ("0 0 0 A\n1 0 0 A\n0 0 1 B\n1 0 1 B\n").find ("at least 3"), std::string::npos);
  const std::string nan = problemOf ("0 0 0 A\n1 x 0 A\n");
  EXPECT_NE (nan.find ("SEEDS.txt: line 2: field 2 ('x') is not a finite number"), std::string::npos) << nan;
  EXPECT_NE (problemOf ("0 0 0 A\n1 0 A\n").find ("line 2: expected 4 fields"), std::string::npos);
  EXPECT_NE (problemOf ("0 0 inf A\n").find ("line 1"), std::string::npos);
}

TEST (IntrinsicDescriptor, FlatDiscHasTheDiscProfile)
{
  // A disc of radius R: the fraction of its area at distance in [a, b) R is b² − a². The
  // geodesics run on the 10-nearest-neighbour graph of the grid, whose paths are up to
  // ~8 % longer than the chords in the directions between its edges: some mass lands
  // beyond R and the excess is a few percent.
  const double R = 0.1;
  const auto plane = gridPlane (0.3, 0.005, [] (double, double) { return true; });
  const IntrinsicDescriptor d = descriptorAtOrigin (plane, R);
  for (int b = 0; b < 4; ++b)
    EXPECT_NEAR (d.descriptor[b], (b + 1) * (b + 1) / 16.0 - b * b / 16.0, 0.04) << "bin " << b;
  EXPECT_LT (d.descriptor[4] + d.descriptor[5] + d.descriptor[6] + d.descriptor[7], 0.1);
  EXPECT_EQ (d.descriptor[6] + d.descriptor[7], 0.0f);
  for (int s = 1; s < 4; ++s)
    EXPECT_LT (d.descriptor[8 + s], 0.07) << "excess of shell " << s;
  EXPECT_NEAR (d.descriptor[12], 0.0, 1e-3);
  EXPECT_NEAR (d.descriptor[13], 0.0, 1e-6);
  EXPECT_NEAR (d.descriptor[14], 0.0, 1e-6);
  EXPECT_NEAR (d.descriptor[15], 0.5, 0.01);
  EXPECT_NEAR (d.descriptor[16], 0.5, 0.01);
  EXPECT_EQ (d.descriptor[17], 0.0f);
  EXPECT_LT (d.descriptor[18], 0.02);
}

TEST (IntrinsicDescriptor, HalfPlaneBorderShowsItsEmptyHalf)
{
  // On the straight border of a hole the ball is a half disc: centroid 4/(3π) R from
  // the centre, half the sectors empty, the largest empty angle π; its distance
  // histogram is the full disc's.
  const double R = 0.1;
  const auto half = gridPlane (0.3, 0.005, [] (double x, double) { return x >= -1e-9; });
  const IntrinsicDescriptor d = descriptorAtOrigin (half, R);
  EXPECT_NEAR (d.descriptor[12], 4.0 / (3.0 * M_PI), 0.02);
  EXPECT_NEAR (d.descriptor[17], 0.5, 1.0 / 12.0 + 1e-6);
  EXPECT_NEAR (d.descriptor[18], 0.5, 0.03);
  for (int b = 0; b < 4; ++b)
    EXPECT_NEAR (d.descriptor[b], (b + 1) * (b + 1) / 16.0 - b * b / 16.0, 0.04) << "bin " << b;
}

TEST (IntrinsicDescriptor, RidgeFoldsTheGeodesics)
{
  // Two half-planes meeting at a right angle along the y axis (a roof ridge): a point on
  // one face at chord e from a point on the other is up to √2 e away along the surface.
  const double R = 0.1, h = 0.005;
  pcl::PointCloud<pcl::PointNormal>::Ptr ridge (new pcl::PointCloud<pcl::PointNormal>);
  for (int i = -60; i <= 60; ++i)
    for (int j = -60; j <= 60; ++j) {
      const double s = i * h, y = j * h;
      pcl::PointNormal p;
      // Unfolded coordinate s: s < 0 on the face x = s / √2, z = s / √2 ... folded 90°.
      p.x = static_cast<float> (s / std::sqrt (2.0));
      p.z = static_cast<float> (-std::abs (s) / std::sqrt (2.0));
      p.y = static_cast<float> (y);
      const double sx = s < 0 ? -1.0 : 1.0;
      p.normal_x = static_cast<float> (sx / std::sqrt (2.0));
      p.normal_y = 0.0f;
      p.normal_z = static_cast<float> (1.0 / std::sqrt (2.0));
      if (i == 0) {
        p.normal_x = 0.0f;
        p.normal_z = 1.0f;
      }
      ridge->push_back (p);
    }
  // Query on one face, R/2 (unfolded) from the ridge: the other face is farther along
  // the surface than through the air. The same point on the unfolded plane is the flat
  // reference.
  const float s0 = 0.05f;
  const Eigen::Vector3f at (s0 / std::sqrt (2.0f), 0.0f, -s0 / std::sqrt (2.0f));
  const IntrinsicDescriptor d = descriptorAtOrigin (ridge, R, at);
  const auto flat = gridPlane (0.3, h, [] (double, double) { return true; });
  const IntrinsicDescriptor f = descriptorAtOrigin (flat, R, Eigen::Vector3f (s0, 0.0f, 0.0f));
  // Geodesics longer than chords: mass beyond R and a larger excess in the outer shells.
  EXPECT_GT (d.descriptor[4] + d.descriptor[5], f.descriptor[4] + f.descriptor[5] + 0.02);
  for (int s = 2; s < 4; ++s)
    EXPECT_GT (d.descriptor[8 + s], f.descriptor[8 + s] + 0.02) << "shell " << s;
  // The ball's centroid lies below the query's tangent plane (the ridge bends away from
  // the normal), and the ball is no longer flat.
  EXPECT_LT (d.descriptor[13], -0.02);
  EXPECT_GT (d.descriptor[14], f.descriptor[14] + 0.01);
}

TEST (SeededDetection, FindsEveryHoleOfAPlateWithItsCornersInOrder)
{
  // A plate 12 × 8 with 4 × 3 rectangular holes whose widths and heights vary (a two-
  // dimensional shape space), sampled i.i.d. at random; the clicks are the corners of
  // two holes, lower left first, counter-clockwise. Every hole must be found, each
  // corner near the true corner of its clicked type: within 1.5 R (a feature point is the
  // best-fitting point within the suppression radius R = 0.27 here; a turned or mirrored
  // match would be a hole's side or diagonal away, 1 to 1.9).
  std::mt19937_64 rng (7);
  std::uniform_real_distribution<double> ux (-6.0, 6.0), uy (-4.0, 4.0);
  struct Hole
  {
    double cx, cy, w, h;
  };
  std::vector<Hole> holes;
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 3; ++j)
      holes.push_back ({-4.5 + 3.0 * i, -2.6 + 2.6 * j, 1.2 + 0.1 * ((i + 2 * j) % 4), 1.0 + 0.1 * ((3 * i + j) % 3)});
  auto inHole = [&] (double x, double y) {
    for (const auto& hole : holes)
      if (std::abs (x - hole.cx) < 0.5 * hole.w && std::abs (y - hole.cy) < 0.5 * hole.h)
        return true;
    return false;
  };
  LoadedCloud in;
  in.cloud.reset (new pcl::PointCloud<pcl::PointNormal>);
  while (in.cloud->size () < 60000) {
    const double x = ux (rng), y = uy (rng);
    if (inHole (x, y))
      continue;
    in.cloud->push_back (planePoint (x, y));
  }
  in.input_index.resize (in.cloud->size ());
  std::iota (in.input_index.begin (), in.input_index.end (), std::size_t (0));
  in.num_input_points = in.cloud->size ();
  in.normals_from_file = true;
  in.scale = computeScale (*in.cloud);

  auto corner = [&] (const Hole& hole, int k) {
    const double sx = (k == 1 || k == 2) ? 0.5 : -0.5, sy = k >= 2 ? 0.5 : -0.5;
    return Eigen::Vector3f (static_cast<float> (hole.cx + sx * hole.w), static_cast<float> (hole.cy + sy * hole.h),
                            0.0f);
  };
  pcl::search::KdTree<pcl::PointNormal> tree;
  tree.setInputCloud (in.cloud);
  std::vector<std::vector<int>> clicks;
  for (const int example : {0, 7}) {
    clicks.emplace_back ();
    for (int k = 0; k < 4; ++k) {
      pcl::PointNormal q;
      q.getVector3fMap () = corner (holes[example], k);
      pcl::Indices nn;
      std::vector<float> d2;
      tree.nearestKSearch (q, 1, nn, d2);
      clicks.back ().push_back (nn[0]);
    }
  }
  Pipeline pipeline;
  const Features automatic = pipeline.computeFeatures (in);
  const SeededFeatures seeded = pipeline.computeSeeded (in, automatic, clicks);
  ASSERT_EQ (seeded.matches.groups.size (), 1u);
  const DiscreteDetection detection = pipeline.detectSymmetries (in, seeded.features, seeded.matches);
  ASSERT_EQ (detection.groups.size (), 1u);
  const DiscreteGroup& group = detection.groups.front ();
  EXPECT_EQ (group.instances.size (), holes.size ());

  // Each instance's graph nodes, by clicked type, against the nearest hole's corners.
  const FeatureGraph& g = seeded.features.graph;
  const GraphMatchGroup& match = seeded.matches.groups.front ();
  std::vector<int> found (holes.size (), 0);
  auto check = [&] (const std::vector<std::pair<int, int>>& node_map) {
    // node_map: (reference node, instance node); reference node of type k = clicks' node k.
    Eigen::Vector3f centre = Eigen::Vector3f::Zero ();
    for (const auto& [s, t] : node_map)
      centre += g.nodes[t].position / static_cast<float> (node_map.size ());
    std::size_t nearest = 0;
    for (std::size_t h = 1; h < holes.size (); ++h)
      if (std::hypot (holes[h].cx - centre.x (), holes[h].cy - centre.y ()) <
          std::hypot (holes[nearest].cx - centre.x (), holes[nearest].cy - centre.y ()))
        nearest = h;
    ++found[nearest];
    for (const auto& [s, t] : node_map) {
      int k = -1;
      for (int c = 0; c < 4; ++c)
        if ((g.nodes[s].position - corner (holes[0], c)).norm () < 0.3f)
          k = c;
      ASSERT_GE (k, 0);
      EXPECT_LT ((g.nodes[t].position - corner (holes[nearest], k)).norm (), 1.5f * seeded.descriptor_radius)
          << "hole " << nearest << " corner " << k;
    }
  };
  check (match.reference.nodes);
  for (const auto& inst : match.instances)
    check (inst.nodes);
  for (std::size_t h = 0; h < holes.size (); ++h)
    EXPECT_EQ (found[h], 1) << "hole " << h;
}

namespace
{

/** The seeded tool on a generated facade (random sampling) with the corners of two
  * windows clicked from its truth; the score. */
scoring::DetectionScore
seededFacade (double noise, const std::string& tag, const std::string& config = "")
{
  ScratchDir dir (tag);
  const synth::Scene scene = makeScene ("facade", 100000, noise, 1);
  EXPECT_EQ (pcl::io::savePCDFileBinary (dir.file ("facade.pcd"), scene.cloud), 0);
  {
    std::ofstream s (dir.file ("seeds.txt"));
    s << seedsFromTruth (scene.truth);
  }
  std::string options;
  if (!config.empty ()) {
    std::ofstream c (dir.file ("config.json"));
    c << config;
    options = " --config " + quote (dir.file ("config.json"));
  }
  const RunResult r =
      runTool ("pcl_subsym_detect", quote (dir.file ("facade.pcd")) + " -o " + quote (dir.file ("out")) + " --seeds " +
                                        quote (dir.file ("seeds.txt")) + options);
  EXPECT_EQ (r.exit_code, 0) << r.err;
  const nlohmann::ordered_json report = json::parseFile (dir.file ("out/report.json"));
  EXPECT_EQ (json::asString (report.at ("mode")), "seeded");
  EXPECT_FALSE (json::asBool (report.at ("resampled")));
  EXPECT_GT (json::asNumber (report.at ("seeded").at ("feature_points")), 8);
  pcl::PointCloud<PointInstanceLabel> labels;
  EXPECT_EQ (pcl::io::loadPCDFile (dir.file ("out/labels.pcd"), labels), 0);
  const auto s = scoring::scoreDetection (labels, scene.truth, scoring::sceneDiagonals (scene));
  std::cout << "[ seeded ] facade, noise " << noise << ": " << s.true_positives << " of " << s.truth_instances << ", "
            << s.predicted_instances << " predicted, F1 " << s.f1 << ", correspondence median "
            << s.median_correspondence_error << (config.empty () ? "" : " with " + config) << std::endl;
  return s;
}

} // namespace

TEST (DetectTool, SeededFacadeFindsTheWindowsFromTwoClickedExamples)
{
  // Clean: this revision finds 14 of the 15 windows (15 predicted, F1 0.93), with dense
  // correspondences within 3.0 % of a window's diagonal (median).
  const auto s = seededFacade (0.0, "seeded_facade");
  EXPECT_GE (s.true_positives, 13);
  EXPECT_GE (s.f1, 0.85);
  EXPECT_LE (s.median_correspondence_error, 0.035);
}

TEST (DetectTool, SeededFacadeCorrespondencesNeedTheRegisteredParts)
{
  // Without registering each instance's corners and part onto the reference, its
  // corners are the feature points that stand for them (within the suppression radius),
  // the outline a geodesic of its own, and the dense map inherits both: median 9.8 %.
  const auto s =
      seededFacade (0.0, "seeded_facade_unregistered",
                    R"({"seeds": {"register_corners": false, "register_parts": false, "map_outlines": false}})");
  EXPECT_GE (s.median_correspondence_error, 0.07);
}

TEST (DetectTool, SeededNoisyFacadeFindsTheWindows)
{
  // At 0.5 % noise (σ = 1.1 spacings), where the automatic mode finds nothing: this
  // revision finds all 15 windows (16 predicted, F1 0.97).
  const auto s = seededFacade (0.005, "seeded_noisy_facade");
  EXPECT_GE (s.true_positives, 14);
  EXPECT_GE (s.f1, 0.9);
}

TEST (DetectTool, BadSeedsAreExit2WithoutOutput)
{
  ScratchDir dir ("seeded_bad");
  const synth::Scene scene = makeScene ("facade", 20000, 0.0, 1);
  ASSERT_EQ (pcl::io::savePCDFileBinary (dir.file ("facade.pcd"), scene.cloud), 0);
  const auto& p = scene.cloud;
  auto line = [&] (int i, const std::string& tag) {
    return std::to_string (p[i].x) + " " + std::to_string (p[i].y) + " " + std::to_string (p[i].z) + " " + tag + "\n";
  };
  const std::vector<std::pair<std::string, std::string>> cases = {
      {line (0, "A") + line (1, "A") + line (2, "A"), "at least 2 examples"},
      {line (0, "A") + line (1, "A") + line (2, "A") + line (3, "B") + line (4, "B") + line (5, "B") + line (6, "B"),
       "different point counts"},
      {line (0, "A") + line (1, "A") + line (2, "A") + line (3, "B") + line (4, "B") + "1e6 0 0 B\n",
       "line 6: the point"},
      {line (0, "A") + line (1, "A") + "1 2 three A\n" + line (3, "B") + line (4, "B") + line (5, "B"),
       "line 3: field 3 ('three') is not a finite number"},
  };
  for (std::size_t c = 0; c < cases.size (); ++c) {
    SCOPED_TRACE (cases[c].second);
    const std::string seeds = dir.file ("seeds" + std::to_string (c) + ".txt");
    {
      std::ofstream s (seeds);
      s << cases[c].first;
    }
    const std::string out = dir.file ("out" + std::to_string (c));
    const RunResult r = runTool ("pcl_subsym_detect",
                                 quote (dir.file ("facade.pcd")) + " -o " + quote (out) + " --seeds " + quote (seeds));
    EXPECT_EQ (r.exit_code, 2) << r.err;
    EXPECT_NE (r.err.find ("error: " + seeds + ": "), std::string::npos) << r.err;
    EXPECT_NE (r.err.find (cases[c].second), std::string::npos) << r.err;
    EXPECT_FALSE (std::filesystem::exists (out));
  }
  const RunResult missing =
      runTool ("pcl_subsym_detect", quote (dir.file ("facade.pcd")) + " -o " + quote (dir.file ("out_missing")) +
                                        " --seeds " + quote (dir.file ("nope.txt")));
  EXPECT_EQ (missing.exit_code, 2);
  EXPECT_NE (missing.err.find ("cannot open the seeds file"), std::string::npos) << missing.err;
}
