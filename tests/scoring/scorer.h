/*
 * pcl_subsym — the detection scorer, shared by the test suite
 * (tests/test_scorer.cpp) and the benchmarks (bench/bench_score.cpp, bench/run_bench.py).
 * Not part of the installed library.
 *
 * It compares the output of pcl_subsym_detect (labels.pcd: x y z label group u v w) with
 * the ground truth of pcl_subsym_synth (PREFIX.pcd: x y z instance tu tv tw, and
 * PREFIX.json), row by row (both have one row per input point, in input order).
 *
 * Definitions
 * -----------
 * Point sets. A predicted instance L is the set of rows with label == L (L ≠ 0); a truth
 * instance T is the set of rows with instance == T (T ≠ 0). Label 0 and instance 0
 * (background) are never instances. The predicted group of L is the `group` field of its
 * rows (every row of one label must carry the same group).
 *
 * Instance IoU. IoU(L, T) = |L ∩ T| / |L ∪ T| = n / (|L| + |T| − n), n = |L ∩ T|, over
 * rows (point sets, not volumes).
 *
 * Matching. One-to-one: every (L, T) pair with IoU ≥ iou_threshold is a candidate; the
 * candidates are taken greedily by descending IoU (ties: smaller label first, then
 * smaller truth id), each L and each T at most once. Every taken pair is a true positive.
 * With a threshold > 0.5 the matching is unique (a set has IoU > ½ with at most one of
 * several disjoint sets); at exactly 0.5 the only possible tie is L = T1 ∪ T2 with
 * |T1| = |T2|, broken as said.
 *   precision = TP / predicted instances (1 when nothing is predicted: no false positive),
 *   recall    = TP / truth instances     (1 when the truth has no instance),
 *   F1        = 2 P R / (P + R)          (0 when P + R = 0).
 * Truth instances are the ids ≠ 0 that occur in the truth rows; predicted instances the
 * labels ≠ 0 that occur in the label rows.
 *
 * Correspondence error. For matched predictions A → T_A and B → T_B (A ≠ B) in the same
 * predicted group, the ordered pair (A, B) is scored:
 *   - samples: the rows a of A that lie in T_A and have finite u v w and finite template
 *     coordinates; when there are more than max_points_per_instance of them, a fixed
 *     subset of that many (a partial Fisher–Yates shuffle of the rows in file order by
 *     std::mt19937_64 seeded with seed + label of A; the same subset for every B);
 *   - b  = the row of B ∩ T_B with finite u v w whose u v w is nearest (Euclidean) to a's
 *          u v w — the correspondent the detection claims;
 *   - b* = the row of T_B (labelled or not) whose template coordinates (tu tv tw) are
 *          nearest (Euclidean) to a's — the true correspondent, to the sampling;
 *   - error(a, B) = |x(b) − x(b*)| / diagonal(T_B), x the clean truth position of a row.
 * The error compares instances with each other, not with the reference: any map applied
 * to every u v w alike (say, all mirrored) changes nothing; one instance's u v w mirrored
 * against the others' is off by the mirror distance.
 * b = b* gives 0, so a perfect detection scores 0 only up to sampling: b is chosen among
 * B's samples through the reference instance's geometry, b* through the template, and
 * the two nearest neighbours can differ by about one point spacing on anisotropically
 * scaled parts (the facade windows' reveals: depth 0.3 against width ≈ 1.5). Measured
 * with perfect labels (tests/test_scorer.cpp): median 0, p90 2.6 % (facade 60k), 1.2 %
 * (facade 300k), 4.0 % (keyboard 60k).
 * Pairs: all ordered pairs of the group's matched predictions; when a group has more than
 * max_pairs_per_group of them, a fixed subset of that many (a partial Fisher–Yates shuffle
 * of the pairs sorted by (label A, label B), std::mt19937_64 seeded with seed + 7919 ×
 * (group + 1)). A pair without samples, or whose B ∩ T_B has no finite u v w, adds nothing.
 * The median and the 90th percentile are over all samples of all pairs, with linear
 * interpolation between order statistics (numpy's default: value at rank q (n − 1)).
 * Keyboard keys of different widths have normalised template coordinates, so any two keys
 * correspond and any two matched keys in one group form a pair.
 *
 * Determinism: the result depends on the inputs and the options only (no threads, the
 * kd-tree search is exact).
 */
#pragma once

#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/point_types.h>
#include <pcl_subsym/synth/scenes.h>

#include <nlohmann/json_fwd.hpp>

#include <pcl/point_cloud.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace pcl_subsym
{
namespace scoring
{

/** \brief Options of the scorer (see the file comment for what each one controls). */
struct ScoreOptions
{
  /** \brief A prediction and a truth instance match when their IoU is at least this. */
  double iou_threshold = 0.5;
  /** \brief Most correspondence samples taken from one instance A per pair (A, B);
    * 0 = all. */
  std::size_t max_points_per_instance = 2000;
  /** \brief Seed of the sample and pair subsets. */
  std::uint64_t seed = 1;
  /** \brief Most ordered pairs (A, B) scored per predicted group; 0 = all. (The
    * keyboard's 62 keys make 3782 pairs.) */
  std::size_t max_pairs_per_group = 1000;
};

/** \brief A prediction against a truth instance. */
struct InstanceMatch
{
  int truth_instance = 0;           ///< truth instance id (≥ 1)
  std::uint32_t label = 0;          ///< predicted label (0: none, in best_per_truth)
  int group = -1;                   ///< the predicted group of label
  double iou = 0.0;                 ///< IoU(label, truth_instance)
  std::size_t truth_points = 0;     ///< |T|
  std::size_t predicted_points = 0; ///< |L|
  std::size_t intersection = 0;     ///< |L ∩ T|
};

/** \brief The score of one detection against its ground truth. */
struct DetectionScore
{
  int truth_instances = 0;
  int predicted_instances = 0;
  int true_positives = 0;
  double precision = 0.0;
  double recall = 0.0;
  double f1 = 0.0;
  /** \brief The true positives, by truth instance id. */
  std::vector<InstanceMatch> matches;
  /** \brief Per truth instance (by id), the prediction with the largest IoU whatever the
    * threshold (label 0 and IoU 0 when no prediction touches it); for diagnosis. */
  std::vector<InstanceMatch> best_per_truth;
  /** \brief Mean of best_per_truth's IoU over the truth instances (0 without any). */
  double mean_best_iou = 0.0;
  /** \brief Median and 90th percentile of the correspondence error, as fractions of B's
    * truth diagonal; NaN when there is no sample. */
  double median_correspondence_error = 0.0;
  double p90_correspondence_error = 0.0;
  /** \brief Correspondence samples (a, B) scored. */
  std::size_t correspondence_samples = 0;
  /** \brief Ordered pairs (A, B) that gave samples. */
  int correspondence_pairs = 0;
  /** \brief Rows of matched predictions inside their truth instance skipped because their
    * u v w is not finite (a contract violation of labels.pcd; counted once per row). */
  std::size_t non_finite_uvw = 0;
};

/** \brief Score labels against truth (see the file comment for the definitions).
  * \param[in] labels one row per point: label, group, u v w (x y z unused)
  * \param[in] truth one row per point, same order: clean x y z, instance, tu tv tw
  * \param[in] truth_diagonals bounding-box diagonal per truth instance, indexed by id
  *            (index 0 unused); needed for every id present in truth
  * \param[in] options thresholds, sample sizes, seed
  * \throws std::invalid_argument when labels and truth differ in size, a truth id is
  *         negative or has no finite positive diagonal, or one label spans two groups. */
DetectionScore
scoreDetection (const pcl::PointCloud<PointInstanceLabel>& labels, const pcl::PointCloud<PointSynthTruth>& truth,
                const std::vector<double>& truth_diagonals, const ScoreOptions& options = ScoreOptions ());

/** \brief Read labels.pcd, PREFIX.pcd and PREFIX.json (its "instances"[i]."id" and
  * "diagonal") and score them. Truth made by others (the NUIST facades' labels in
  * ../shared/real/truth/: extra fields, NaN template coordinates, no diagonals) is
  * scored too: missing diagonals come from the bounding box of each instance's truth
  * points, and rows without template coordinates give no correspondence samples.
  * \throws pcl_subsym::InputError ("FILE: problem") on a missing or unreadable file, a
  *         missing field, different row counts, or any problem scoreDetection reports. */
DetectionScore
scoreFiles (const std::string& labels_pcd, const std::string& truth_prefix,
            const ScoreOptions& options = ScoreOptions ());

/** \brief The per-instance diagonals of a generated scene, indexed by instance id (NaN
  * at 0), as scoreDetection takes them. */
std::vector<double>
sceneDiagonals (const synth::Scene& scene);

/** \brief Read and parse a JSON file (json::parseFile).
  * \throws pcl_subsym::InputError ("FILE: problem") when it is missing or malformed. */
nlohmann::ordered_json
readJsonFile (const std::string& path);

/** \brief Read the per-instance diagonals of PREFIX.json (index = id, NaN where absent).
  * \throws pcl_subsym::InputError on a missing file or missing keys. */
std::vector<double>
readTruthDiagonals (const std::string& truth_json);

/** \brief The score as JSON: { truth_instances, predicted_instances, true_positives,
  * precision, recall, f1, mean_best_iou, median_correspondence_error,
  * p90_correspondence_error (null when NaN), correspondence_samples,
  * correspondence_pairs, non_finite_uvw, matches: [ { truth_instance, label, group, iou,
  * truth_points, predicted_points, intersection } ], best_per_truth: [ … ] }. */
nlohmann::ordered_json
toJson (const DetectionScore& score);

/** \brief Quantile q ∈ [0, 1] of values with linear interpolation between order
  * statistics (rank q (n − 1), numpy's default); NaN for no values. */
double
quantile (std::vector<double> values, double q);

} // namespace scoring
} // namespace pcl_subsym
