/*
 * The detection scorer (tests/scoring/scorer.h): exact answers on hand-made
 * grids (instances are axis-aligned scalings of one template grid, so equal template
 * coordinates are exactly representable and every nearest neighbour is known), perfect
 * labels on the synthetic scenes, the file reader and pcl_subsym_bench_score.
 */
#include <gtest/gtest.h>

#include "scoring/scorer.h"
#include "scene_fixtures.h"
#include "tool_runner.h"

#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/synth/scenes.h>

#include <nlohmann/json.hpp>

#include <pcl/io/pcd_io.h>

#include <Eigen/Core>

#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <stdexcept>
#include <vector>

using namespace pcl_subsym;
using namespace pcl_subsym::scoring;
using namespace pcl_subsym::test;

namespace
{

constexpr float kNaNf = std::numeric_limits<float>::quiet_NaN ();

/** Instances k = 1..K on the template grid tu = i h, tv = j h, tw = 0 (i < nu, j < nv):
  * world = origin_k + (sx_k tu, sy_k tv, 0), origins 10 apart in x; then `background`
  * rows of instance 0 far away. The labels are perfect: label k on instance k, group 0,
  * u v w = the reference (instance 1) image of the row's template coordinates. */
struct Grid
{
  static constexpr int nu = 5, nv = 4;
  static constexpr double h = 0.25;
  std::vector<double> sx, sy; // per instance (index k − 1)
  pcl::PointCloud<PointSynthTruth> truth;
  pcl::PointCloud<PointInstanceLabel> labels;
  std::vector<double> diagonals; // by id

  Grid (std::vector<double> sx_, std::vector<double> sy_, int background = 10) : sx (sx_), sy (sy_)
  {
    const int k_count = static_cast<int> (sx.size ());
    diagonals.assign (k_count + 1, std::numeric_limits<double>::quiet_NaN ());
    for (int k = 1; k <= k_count; ++k) {
      diagonals[k] = std::hypot (sx[k - 1] * (nu - 1) * h, sy[k - 1] * (nv - 1) * h);
      for (int i = 0; i < nu; ++i)
        for (int j = 0; j < nv; ++j) {
          const Eigen::Vector3d p = world (k, i, j);
          PointSynthTruth t;
          t.x = static_cast<float> (p.x ());
          t.y = static_cast<float> (p.y ());
          t.z = static_cast<float> (p.z ());
          t.instance = k;
          t.tu = static_cast<float> (i * h);
          t.tv = static_cast<float> (j * h);
          t.tw = 0.0f;
          truth.push_back (t);
          PointInstanceLabel l;
          l.x = t.x;
          l.y = t.y;
          l.z = t.z;
          l.label = static_cast<std::uint32_t> (k);
          l.group = 0;
          const Eigen::Vector3d r = world (1, i, j);
          l.u = static_cast<float> (r.x ());
          l.v = static_cast<float> (r.y ());
          l.w = static_cast<float> (r.z ());
          labels.push_back (l);
        }
    }
    for (int b = 0; b < background; ++b) {
      PointSynthTruth t;
      t.x = static_cast<float> (b);
      t.y = -5.0f;
      t.z = 0.0f;
      t.instance = 0;
      t.tu = t.tv = t.tw = kNaNf;
      truth.push_back (t);
      PointInstanceLabel l;
      l.x = t.x;
      l.y = t.y;
      l.z = t.z;
      l.label = 0;
      l.group = -1;
      l.u = l.v = l.w = kNaNf;
      labels.push_back (l);
    }
  }
  Eigen::Vector3d
  world (int k, int i, int j) const
  {
    return Eigen::Vector3d (10.0 * k + sx[k - 1] * i * h, sy[k - 1] * j * h, 0.0);
  }
  /** Row of instance k's grid point (i, j). */
  static std::size_t
  row (int k, int i, int j)
  {
    return static_cast<std::size_t> ((k - 1) * nu * nv + i * nv + j);
  }
  std::size_t
  backgroundRow (int b) const
  {
    return sx.size () * nu * nv + static_cast<std::size_t> (b);
  }
  DetectionScore
  score (const ScoreOptions& o = ScoreOptions ()) const
  {
    return scoreDetection (labels, truth, diagonals, o);
  }
};

/** Perfect labels for a generated scene: label = instance, group 0, u v w = instance 1's
  * point with the row's template coordinates (optionally mirrored in tu). */
pcl::PointCloud<PointInstanceLabel>
perfectLabels (const synth::Scene& scene, bool mirrored = false)
{
  pcl::PointCloud<PointInstanceLabel> labels;
  const synth::Instance& ref = scene.instances.front ();
  for (std::size_t i = 0; i < scene.truth.size (); ++i) {
    const auto& t = scene.truth[i];
    PointInstanceLabel l;
    l.x = scene.cloud[i].x;
    l.y = scene.cloud[i].y;
    l.z = scene.cloud[i].z;
    if (t.instance == 0) {
      l.label = 0;
      l.group = -1;
      l.u = l.v = l.w = kNaNf;
    }
    else {
      l.label = static_cast<std::uint32_t> (t.instance);
      l.group = 0;
      const Eigen::Vector3d r = ref.templateToWorld (Eigen::Vector3d (mirrored ? -t.tu : t.tu, t.tv, t.tw));
      l.u = static_cast<float> (r.x ());
      l.v = static_cast<float> (r.y ());
      l.w = static_cast<float> (r.z ());
    }
    labels.push_back (l);
  }
  return labels;
}

} // namespace

// ====================================================================== quantiles

TEST (Scorer, QuantileInterpolatesLinearly)
{
  EXPECT_EQ (quantile ({4.0, 1.0, 3.0, 2.0}, 0.5), 2.5);
  EXPECT_NEAR (quantile ({4.0, 1.0, 3.0, 2.0}, 0.9), 3.7, 1e-12); // rank 2.7
  EXPECT_EQ (quantile ({7.0}, 0.9), 7.0);
  EXPECT_EQ (quantile ({1.0, 2.0, 3.0}, 0.0), 1.0);
  EXPECT_EQ (quantile ({1.0, 2.0, 3.0}, 1.0), 3.0);
  EXPECT_TRUE (std::isnan (quantile ({}, 0.5)));
}

// ====================================================================== hand-made grids

TEST (Scorer, PerfectGridLabelsScoreOneAndZeroError)
{
  const Grid g ({1.0, 1.5, 0.8}, {1.0, 2.0, 1.2});
  const DetectionScore s = g.score ();
  EXPECT_EQ (s.truth_instances, 3);
  EXPECT_EQ (s.predicted_instances, 3);
  EXPECT_EQ (s.true_positives, 3);
  EXPECT_EQ (s.precision, 1.0);
  EXPECT_EQ (s.recall, 1.0);
  EXPECT_EQ (s.f1, 1.0);
  EXPECT_EQ (s.mean_best_iou, 1.0);
  ASSERT_EQ (s.matches.size (), 3u);
  for (int k = 1; k <= 3; ++k) {
    const InstanceMatch& m = s.matches[k - 1];
    EXPECT_EQ (m.truth_instance, k);
    EXPECT_EQ (m.label, static_cast<std::uint32_t> (k));
    EXPECT_EQ (m.group, 0);
    EXPECT_EQ (m.iou, 1.0);
    EXPECT_EQ (m.truth_points, 20u);
    EXPECT_EQ (m.predicted_points, 20u);
    EXPECT_EQ (m.intersection, 20u);
  }
  // Every ordered pair of the 3 instances, every one of the 20 points: each has its
  // exact template correspondent, whose u v w is exactly its own.
  EXPECT_EQ (s.correspondence_pairs, 6);
  EXPECT_EQ (s.correspondence_samples, 6u * 20u);
  EXPECT_EQ (s.median_correspondence_error, 0.0);
  EXPECT_EQ (s.p90_correspondence_error, 0.0);
  EXPECT_EQ (s.non_finite_uvw, 0u);
}

TEST (Scorer, SubsetsOfPointsAndPairsAreCappedAndDeterministic)
{
  const Grid g ({1.0, 1.5, 0.8}, {1.0, 2.0, 1.2});
  ScoreOptions o;
  o.max_points_per_instance = 7;
  o.max_pairs_per_group = 4;
  const DetectionScore a = g.score (o), b = g.score (o);
  EXPECT_EQ (a.correspondence_pairs, 4);
  EXPECT_EQ (a.correspondence_samples, 4u * 7u);
  EXPECT_EQ (a.median_correspondence_error, 0.0);
  EXPECT_EQ (json::dump (toJson (a)), json::dump (toJson (b)));
  o.max_points_per_instance = 0; // all
  o.max_pairs_per_group = 0;
  EXPECT_EQ (g.score (o).correspondence_samples, 6u * 20u);
}

TEST (Scorer, PredictionMergingTwoInstancesMatchesAtMostOne)
{
  Grid g ({1.0, 1.0, 1.0}, {1.0, 1.0, 1.0});
  // Label 1 takes all of instance 2 as well: |L| = 40, IoU 20/40 with each of 1 and 2,
  // a tie at the threshold broken towards the smaller truth id.
  for (int i = 0; i < Grid::nu; ++i)
    for (int j = 0; j < Grid::nv; ++j)
      g.labels[Grid::row (2, i, j)].label = 1;
  DetectionScore s = g.score ();
  EXPECT_EQ (s.truth_instances, 3);
  EXPECT_EQ (s.predicted_instances, 2);
  EXPECT_EQ (s.true_positives, 2);
  ASSERT_EQ (s.matches.size (), 2u);
  EXPECT_EQ (s.matches[0].truth_instance, 1);
  EXPECT_EQ (s.matches[0].label, 1u);
  EXPECT_EQ (s.matches[0].iou, 0.5);
  EXPECT_EQ (s.matches[0].predicted_points, 40u);
  EXPECT_EQ (s.matches[0].intersection, 20u);
  EXPECT_EQ (s.matches[1].truth_instance, 3);
  EXPECT_EQ (s.precision, 1.0);
  EXPECT_DOUBLE_EQ (s.recall, 2.0 / 3.0);
  EXPECT_DOUBLE_EQ (s.f1, 0.8);
  ASSERT_EQ (s.best_per_truth.size (), 3u);
  EXPECT_EQ (s.best_per_truth[1].label, 1u);
  EXPECT_EQ (s.best_per_truth[1].iou, 0.5);
  // Above the tie, neither matches.
  ScoreOptions strict;
  strict.iou_threshold = 0.51;
  s = g.score (strict);
  EXPECT_EQ (s.true_positives, 1);
  EXPECT_EQ (s.matches[0].truth_instance, 3);

  // Label 1 = instance 1 and the first 10 rows of instance 2: IoU 20/30 with instance 1
  // and 10/(30 + 20 − 10) = 1/4 with instance 2, which label 2 (its other 10 rows) has
  // at 10/20 = 1/2.
  Grid h ({1.0, 1.0, 1.0}, {1.0, 1.0, 1.0});
  for (int r = 0; r < 10; ++r)
    h.labels[Grid::row (2, 0, 0) + r].label = 1;
  s = h.score ();
  EXPECT_EQ (s.true_positives, 3);
  EXPECT_DOUBLE_EQ (s.matches[0].iou, 2.0 / 3.0);
  EXPECT_EQ (s.matches[0].predicted_points, 30u);
  EXPECT_EQ (s.matches[1].label, 2u);
  EXPECT_EQ (s.matches[1].iou, 0.5);
  EXPECT_EQ (s.matches[1].predicted_points, 10u);
  EXPECT_EQ (s.best_per_truth[1].label, 2u); // 1/2 beats label 1's 1/4
}

TEST (Scorer, ExtraPredictionLowersPrecisionOnly)
{
  Grid g ({1.0, 1.5, 0.8}, {1.0, 2.0, 1.2});
  for (int b = 0; b < 6; ++b) { // label 9 on 6 background rows, in group 0 too
    auto& l = g.labels[g.backgroundRow (b)];
    l.label = 9;
    l.group = 0;
    l.u = l.v = l.w = 0.0f;
  }
  const DetectionScore s = g.score ();
  EXPECT_EQ (s.predicted_instances, 4);
  EXPECT_EQ (s.true_positives, 3);
  EXPECT_EQ (s.precision, 0.75);
  EXPECT_EQ (s.recall, 1.0);
  EXPECT_DOUBLE_EQ (s.f1, 6.0 / 7.0);
  // The unmatched prediction takes no part in the correspondences.
  EXPECT_EQ (s.correspondence_pairs, 6);
  EXPECT_EQ (s.median_correspondence_error, 0.0);
}

TEST (Scorer, NothingPredictedAndNothingToFind)
{
  Grid g ({1.0, 1.0}, {1.0, 1.0});
  for (auto& l : g.labels) {
    l.label = 0;
    l.group = -1;
  }
  DetectionScore s = g.score ();
  EXPECT_EQ (s.predicted_instances, 0);
  EXPECT_EQ (s.precision, 1.0);
  EXPECT_EQ (s.recall, 0.0);
  EXPECT_EQ (s.f1, 0.0);
  EXPECT_TRUE (std::isnan (s.median_correspondence_error));
  EXPECT_TRUE (std::isnan (s.p90_correspondence_error));
  EXPECT_EQ (s.correspondence_samples, 0u);
  EXPECT_TRUE (toJson (s).at ("median_correspondence_error").is_null ());

  const Grid empty ({}, {}, 5);
  s = empty.score ();
  EXPECT_EQ (s.truth_instances, 0);
  EXPECT_EQ (s.f1, 1.0);
}

TEST (Scorer, ShiftedUvwGivesTheKnownError)
{
  // Two instances, same x scale, different heights (so different diagonals). Instance 2's
  // u v w are moved by one reference grid step in +x, so the detection claims that B's
  // point (i, j) corresponds to A's (i + 1, j):
  //  A=1 → B=2: a at column i ≥ 1 finds b at column i − 1, one step s_x h off b* on B
  //             (error s_x h / diag_2); a at column 0 finds column 0 (error 0);
  //  B=2 → A=1: a at column i ≤ nu − 2 finds column i + 1 (error s_x h / diag_1); the
  //             last column finds itself (error 0).
  Grid g ({1.0, 1.0}, {1.0, 3.0});
  for (int i = 0; i < Grid::nu; ++i)
    for (int j = 0; j < Grid::nv; ++j)
      g.labels[Grid::row (2, i, j)].u += static_cast<float> (1.0 * Grid::h);
  const double e_b = 1.0 * Grid::h / g.diagonals[2], e_a = 1.0 * Grid::h / g.diagonals[1];
  ASSERT_LT (e_b, e_a);
  const DetectionScore s = g.score ();
  ASSERT_EQ (s.correspondence_samples, 40u);
  // Sorted: 2 nv = 8 zeros, (nu − 1) nv = 16 × e_b, 16 × e_a. Median at rank 19.5 and
  // p90 at rank 35.1.
  EXPECT_NEAR (s.median_correspondence_error, e_b, 1e-6);
  EXPECT_NEAR (s.p90_correspondence_error, e_a, 1e-6);
  std::vector<double> expected (8, 0.0);
  expected.insert (expected.end (), 16, e_b);
  expected.insert (expected.end (), 16, e_a);
  EXPECT_NEAR (s.median_correspondence_error, quantile (expected, 0.5), 1e-6);
  EXPECT_EQ (s.f1, 1.0); // u v w does not change the instances
}

TEST (Scorer, NonFiniteUvwIsSkippedAndCounted)
{
  Grid g ({1.0, 1.5}, {1.0, 2.0});
  g.labels[Grid::row (1, 2, 2)].u = kNaNf;
  const DetectionScore s = g.score ();
  EXPECT_EQ (s.non_finite_uvw, 1u);
  EXPECT_EQ (s.correspondence_samples, 19u + 20u); // A = 1 loses one sample
  EXPECT_EQ (s.median_correspondence_error, 0.0);
}

TEST (Scorer, BadInputsThrow)
{
  Grid g ({1.0, 1.5}, {1.0, 2.0});
  pcl::PointCloud<PointSynthTruth> shorter = g.truth;
  shorter.resize (shorter.size () - 1);
  EXPECT_THROW (scoreDetection (g.labels, shorter, g.diagonals), std::invalid_argument);
  EXPECT_THROW (scoreDetection (g.labels, g.truth, {0.0, 1.0}), std::invalid_argument); // no diagonal for 2
  std::vector<double> bad = g.diagonals;
  bad[1] = 0.0;
  EXPECT_THROW (scoreDetection (g.labels, g.truth, bad), std::invalid_argument);
  Grid two = g;
  two.labels[Grid::row (1, 0, 0)].group = 3; // label 1 in groups 0 and 3
  EXPECT_THROW (two.score (), std::invalid_argument);
  Grid negative = g;
  negative.truth[0].instance = -2;
  EXPECT_THROW (negative.score (), std::invalid_argument);
}

// ====================================================================== generated scenes

TEST (Scorer, PerfectLabelsOnTheFacadeAndAMirroredInstance)
{
  // Perfect instances and u v w: F1 = 1; the correspondence error is the sampling floor
  // (b and b* are nearest neighbours in two differently scaled spaces, see scorer.h):
  // measured median 0 (most b are b*), p90 2.6 % at 60k and 1.2 % at 300k points.
  for (long long n : {60000LL, 300000LL}) {
    const synth::Scene scene = makeScene ("facade", n);
    const DetectionScore s = scoreDetection (perfectLabels (scene), scene.truth, sceneDiagonals (scene));
    EXPECT_EQ (s.truth_instances, 15);
    EXPECT_EQ (s.true_positives, 15);
    EXPECT_EQ (s.f1, 1.0);
    EXPECT_EQ (s.correspondence_pairs, 15 * 14);
    EXPECT_LT (s.median_correspondence_error, 0.01) << n;
    EXPECT_LT (s.p90_correspondence_error, 0.05) << n;
    std::cout << "[ scorer ] facade " << n << " perfect labels: median error " << s.median_correspondence_error
              << ", p90 " << s.p90_correspondence_error << " (" << s.correspondence_samples << " samples)" << std::endl;
  }
  // Only windows 1 and 2 detected, window 2's u v w mirrored in tu (the windows are
  // mirror-symmetric, so a detector can confuse the two): both pairs are off by
  // 2 |tu| w, a median of ~ ¼ w / diagonal (mirroring every instance would change
  // nothing: the error compares instances with each other, not with the reference).
  const synth::Scene scene = makeScene ("facade", 60000);
  pcl::PointCloud<PointInstanceLabel> labels = perfectLabels (scene);
  const pcl::PointCloud<PointInstanceLabel> mirrored = perfectLabels (scene, true);
  for (std::size_t i = 0; i < labels.size (); ++i) {
    if (labels[i].label == 2)
      labels[i] = mirrored[i];
    else if (labels[i].label > 2) {
      labels[i].label = 0;
      labels[i].group = -1;
      labels[i].u = labels[i].v = labels[i].w = kNaNf;
    }
  }
  const DetectionScore m = scoreDetection (labels, scene.truth, sceneDiagonals (scene));
  EXPECT_EQ (m.true_positives, 2);
  EXPECT_EQ (m.correspondence_pairs, 2);
  EXPECT_GT (m.median_correspondence_error, 0.1);
  std::cout << "[ scorer ] facade 60000, window 2 mirrored: median error " << m.median_correspondence_error
            << std::endl;
}

TEST (Scorer, PerfectLabelsOnTheKeyboard)
{
  // Keys of every width correspond through the normalised template coordinates; 62 keys
  // make 3782 ordered pairs, of which max_pairs_per_group (1000) are scored.
  const synth::Scene scene = makeScene ("keyboard", 60000);
  const DetectionScore s = scoreDetection (perfectLabels (scene), scene.truth, sceneDiagonals (scene));
  EXPECT_EQ (s.truth_instances, 62);
  EXPECT_EQ (s.f1, 1.0);
  EXPECT_EQ (s.correspondence_pairs, 1000);
  EXPECT_LT (s.median_correspondence_error, 0.01);
  std::cout << "[ scorer ] keyboard 60000 perfect labels: median error " << s.median_correspondence_error << ", p90 "
            << s.p90_correspondence_error << std::endl;
}

// ====================================================================== files and the tool

namespace
{
/** A facade written as pcl_subsym_synth and pcl_subsym_detect would write it. */
struct Files
{
  ScratchDir dir{"scorer"};
  synth::Scene scene = makeScene ("facade", 30000);
  pcl::PointCloud<PointInstanceLabel> labels = perfectLabels (scene);
  std::string labels_pcd = dir.file ("labels.pcd"), prefix = dir.file ("truth");
  Files ()
  {
    EXPECT_EQ (pcl::io::savePCDFileBinary (labels_pcd, labels), 0);
    EXPECT_EQ (pcl::io::savePCDFileBinary (prefix + ".pcd", scene.truth), 0);
    std::ofstream (prefix + ".json") << json::dump (scene.toJson ());
  }
};
} // namespace

TEST (Scorer, FilesScoreAsTheClouds)
{
  Files f;
  const DetectionScore a = scoreFiles (f.labels_pcd, f.prefix);
  const DetectionScore b = scoreDetection (f.labels, f.scene.truth, sceneDiagonals (f.scene));
  EXPECT_EQ (json::dump (toJson (a)), json::dump (toJson (b)));
  EXPECT_EQ (a.f1, 1.0);
  const std::vector<double> diagonals = readTruthDiagonals (f.prefix + ".json"), expected = sceneDiagonals (f.scene);
  ASSERT_EQ (diagonals.size (), expected.size ());
  EXPECT_TRUE (std::isnan (diagonals[0])); // no instance 0
  for (std::size_t i = 1; i < expected.size (); ++i)
    EXPECT_EQ (diagonals[i], expected[i]) << i;

  EXPECT_THROW (scoreFiles (f.dir.file ("none.pcd"), f.prefix), InputError);
  EXPECT_THROW (scoreFiles (f.labels_pcd, f.dir.file ("none")), InputError);
  EXPECT_THROW (scoreFiles (f.prefix + ".pcd", f.prefix), InputError); // the truth has no label field
  pcl::PointCloud<PointInstanceLabel> shorter = f.labels;
  shorter.resize (100);
  ASSERT_EQ (pcl::io::savePCDFileBinary (f.dir.file ("short.pcd"), shorter), 0);
  try {
    scoreFiles (f.dir.file ("short.pcd"), f.prefix);
    ADD_FAILURE () << "no throw";
  }
  catch (const InputError& e) {
    EXPECT_EQ (e.file (), f.dir.file ("short.pcd"));
    EXPECT_NE (e.problem ().find ("100 rows"), std::string::npos) << e.what ();
  }
}

namespace
{
/** pcl_subsym_bench_score is built with the benchmarks (PCL_SUBSYM_BUILD_BENCH). */
bool
haveBenchScore ()
{
  return std::filesystem::exists (std::string (PCL_SUBSYM_TOOL_DIR) + "/pcl_subsym_bench_score");
}
} // namespace

TEST (Scorer, BenchScoreToolPrintsTheScoreAndTheDimensions)
{
  if (!haveBenchScore ())
    GTEST_SKIP () << "pcl_subsym_bench_score not built";
  Files f;
  // A report as pcl_subsym_detect writes it: one group of the 15 windows, dimension 2.
  nlohmann::ordered_json report = nlohmann::ordered_json::object ();
  nlohmann::ordered_json group = nlohmann::ordered_json::object ();
  group["id"] = 0;
  group["dimension"] = 2;
  nlohmann::ordered_json instances = nlohmann::ordered_json::array ();
  for (int i = 0; i < 15; ++i) {
    nlohmann::ordered_json inst = nlohmann::ordered_json::object ();
    inst["id"] = i;
    inst["label"] = i + 1;
    instances.push_back (inst);
  }
  group["instances"] = instances;
  report["groups"] = nlohmann::ordered_json::array ();
  report["groups"].push_back (group);
  std::ofstream (f.dir.file ("report.json")) << json::dump (report);

  const RunResult r = runTool ("pcl_subsym_bench_score", quote (f.labels_pcd) + " " + quote (f.prefix) + " --report " +
                                                             quote (f.dir.file ("report.json")) + " -o " +
                                                             quote (f.dir.file ("score.json")));
  ASSERT_EQ (r.exit_code, 0) << r.err;
  const nlohmann::ordered_json out = json::parse (r.out);
  EXPECT_EQ (json::dump (json::parseFile (f.dir.file ("score.json"))), json::dump (out));
  EXPECT_EQ (json::asNumber (out.at ("f1")), 1.0);
  EXPECT_EQ (json::asInt (out.at ("true_positives")), 15);
  EXPECT_EQ (json::asInt (out.at ("latent_dimension")), 2);
  EXPECT_TRUE (json::asBool (out.at ("dimension_correct")));
  EXPECT_EQ (json::asInt (out.at ("groups").at (0).at ("true_positives")), 15);
  EXPECT_TRUE (out.at ("median_correspondence_error").is_number ());
}

TEST (Scorer, BenchScoreToolBadInputExitsTwo)
{
  if (!haveBenchScore ())
    GTEST_SKIP () << "pcl_subsym_bench_score not built";
  Files f;
  RunResult r = runTool ("pcl_subsym_bench_score", quote (f.dir.file ("none.pcd")) + " " + quote (f.prefix));
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_EQ (r.err.rfind ("error: " + f.dir.file ("none.pcd") + ": ", 0), 0u) << r.err;
  std::ofstream (f.dir.file ("bad.json")) << "{ not json";
  r = runTool ("pcl_subsym_bench_score",
               quote (f.labels_pcd) + " " + quote (f.prefix) + " --report " + quote (f.dir.file ("bad.json")));
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_EQ (r.err.rfind ("error: " + f.dir.file ("bad.json") + ": ", 0), 0u) << r.err;
  r = runTool ("pcl_subsym_bench_score", quote (f.labels_pcd));
  EXPECT_EQ (r.exit_code, 2);
  EXPECT_EQ (r.err.rfind ("error: ", 0), 0u) << r.err;
  r = runTool ("pcl_subsym_bench_score",
               quote (f.labels_pcd) + " " + quote (f.prefix) + " -o " + quote (f.dir.file ("no/such/dir/score.json")));
  EXPECT_EQ (r.exit_code, 2) << r.err;
  EXPECT_FALSE (std::filesystem::exists (f.dir.file ("no/such/dir/score.json")));
}
