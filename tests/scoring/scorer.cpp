/*
 * pcl_subsym — the detection scorer (see scorer.h for the definitions).
 */
#include "scoring/scorer.h"

#include <pcl_subsym/io/input_error.h>

#include <pcl/PCLPointCloud2.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace pcl_subsym
{
namespace scoring
{

namespace
{

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN ();

bool
finite3 (float a, float b, float c)
{
  return std::isfinite (a) && std::isfinite (b) && std::isfinite (c);
}

/** The first k of a partial Fisher–Yates shuffle of items by mt19937_64(seed), sorted
  * back into their original order; all items when k == 0 or k ≥ size. */
template <typename T>
std::vector<T>
fixedSubset (std::vector<T> items, std::size_t k, std::uint64_t seed)
{
  if (k == 0 || items.size () <= k)
    return items;
  std::mt19937_64 rng (seed);
  const std::size_t n = items.size ();
  for (std::size_t i = 0; i < k; ++i) {
    const std::size_t j = i + static_cast<std::size_t> (rng () % static_cast<std::uint64_t> (n - i));
    std::swap (items[i], items[j]);
  }
  items.resize (k);
  std::sort (items.begin (), items.end ());
  return items;
}

/** An exact nearest-neighbour index over 3D points, returning row numbers. */
class Nearest
{
public:
  void
  add (float x, float y, float z, std::size_t row)
  {
    cloud_->push_back (pcl::PointXYZ (x, y, z));
    rows_.push_back (row);
  }
  bool
  empty () const
  {
    return rows_.empty ();
  }
  void
  build ()
  {
    if (!rows_.empty ())
      tree_.setInputCloud (cloud_);
  }
  /** Row of the nearest point (ties: the kd-tree's choice, deterministic). */
  std::size_t
  nearest (float x, float y, float z) const
  {
    std::vector<int> k (1);
    std::vector<float> d (1);
    tree_.nearestKSearch (pcl::PointXYZ (x, y, z), 1, k, d);
    return rows_[static_cast<std::size_t> (k[0])];
  }

private:
  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud_{new pcl::PointCloud<pcl::PointXYZ>};
  std::vector<std::size_t> rows_;
  pcl::KdTreeFLANN<pcl::PointXYZ> tree_{false}; // unsorted: k = 1 anyway
};

bool
hasField (const pcl::PCLPointCloud2& blob, const std::string& name, std::uint8_t type)
{
  for (const auto& f : blob.fields)
    if (f.name == name)
      return f.datatype == type && f.count == 1;
  return false;
}

template <typename PointT>
void
loadRows (const std::string& path, const std::vector<std::pair<std::string, std::uint8_t>>& fields,
          pcl::PointCloud<PointT>& cloud)
{
  std::error_code ec;
  if (!std::filesystem::is_regular_file (path, ec))
    throw InputError (path, "no such file");
  pcl::PCLPointCloud2 blob;
  pcl::PCDReader reader;
  if (reader.readHeader (path, blob) < 0)
    throw InputError (path, "not a valid PCD file (unreadable header)");
  for (const auto& f : fields)
    if (!hasField (blob, f.first, f.second)) {
      static const char* names[] = {"?", "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"};
      throw InputError (path, "missing field '" + f.first + "' (" + names[f.second < 9 ? f.second : 0] + ")");
    }
  if (reader.read (path, blob) < 0)
    throw InputError (path, "unreadable or truncated PCD data");
  if (static_cast<std::size_t> (blob.width) * blob.height * blob.point_step != blob.data.size ())
    throw InputError (path, "truncated PCD data (fewer points than the header announces)");
  pcl::fromPCLPointCloud2 (blob, cloud);
}

nlohmann::ordered_json
matchJson (const InstanceMatch& m)
{
  nlohmann::ordered_json v = nlohmann::ordered_json::object ();
  v["truth_instance"] = m.truth_instance;
  v["label"] = m.label;
  v["group"] = m.group;
  v["iou"] = m.iou;
  v["truth_points"] = m.truth_points;
  v["predicted_points"] = m.predicted_points;
  v["intersection"] = m.intersection;
  return v;
}

} // namespace

double
quantile (std::vector<double> values, double q)
{
  if (values.empty ())
    return kNaN;
  std::sort (values.begin (), values.end ());
  const double pos = std::min (1.0, std::max (0.0, q)) * static_cast<double> (values.size () - 1);
  const std::size_t lo = static_cast<std::size_t> (std::floor (pos));
  const std::size_t hi = std::min (lo + 1, values.size () - 1);
  return values[lo] + (pos - static_cast<double> (lo)) * (values[hi] - values[lo]);
}

DetectionScore
scoreDetection (const pcl::PointCloud<PointInstanceLabel>& labels, const pcl::PointCloud<PointSynthTruth>& truth,
                const std::vector<double>& truth_diagonals, const ScoreOptions& options)
{
  if (labels.size () != truth.size ())
    throw std::invalid_argument ("labels have " + std::to_string (labels.size ()) + " rows, the truth " +
                                 std::to_string (truth.size ()));
  const std::size_t n = labels.size ();

  // Point sets.
  std::map<int, std::vector<std::size_t>> truth_rows;           // truth id → rows
  std::map<std::uint32_t, std::vector<std::size_t>> label_rows; // label → rows
  std::map<std::uint32_t, int> label_group;
  std::map<std::pair<std::uint32_t, int>, std::size_t> overlap; // (label, truth id) → |L ∩ T|
  for (std::size_t i = 0; i < n; ++i) {
    const int t = truth[i].instance;
    if (t < 0)
      throw std::invalid_argument ("truth row " + std::to_string (i) + " has instance " + std::to_string (t));
    if (t > 0)
      truth_rows[t].push_back (i);
    const std::uint32_t l = labels[i].label;
    if (l == 0)
      continue;
    label_rows[l].push_back (i);
    const auto g = label_group.emplace (l, labels[i].group);
    if (g.first->second != labels[i].group)
      throw std::invalid_argument ("label " + std::to_string (l) + " has rows in groups " +
                                   std::to_string (g.first->second) + " and " + std::to_string (labels[i].group));
    if (t > 0)
      ++overlap[{l, t}];
  }
  for (const auto& kv : truth_rows) {
    const int t = kv.first;
    if (static_cast<std::size_t> (t) >= truth_diagonals.size () || !std::isfinite (truth_diagonals[t]) ||
        truth_diagonals[t] <= 0.0)
      throw std::invalid_argument ("truth instance " + std::to_string (t) + " has no finite positive diagonal");
  }

  DetectionScore s;
  s.truth_instances = static_cast<int> (truth_rows.size ());
  s.predicted_instances = static_cast<int> (label_rows.size ());

  // IoU of every overlapping pair; best per truth; greedy one-to-one matching.
  auto makeMatch = [&] (std::uint32_t l, int t, std::size_t inter) {
    InstanceMatch m;
    m.truth_instance = t;
    m.label = l;
    m.group = label_group.at (l);
    m.truth_points = truth_rows.at (t).size ();
    m.predicted_points = label_rows.at (l).size ();
    m.intersection = inter;
    m.iou = static_cast<double> (inter) / static_cast<double> (m.truth_points + m.predicted_points - inter);
    return m;
  };
  std::vector<InstanceMatch> candidates;
  std::map<int, InstanceMatch> best;
  for (const auto& kv : truth_rows) {
    InstanceMatch none;
    none.truth_instance = kv.first;
    none.truth_points = kv.second.size ();
    best[kv.first] = none;
  }
  for (const auto& kv : overlap) { // ordered by (label, truth id)
    const InstanceMatch m = makeMatch (kv.first.first, kv.first.second, kv.second);
    InstanceMatch& b = best[m.truth_instance];
    if (m.iou > b.iou)
      b = m;
    if (m.iou >= options.iou_threshold)
      candidates.push_back (m);
  }
  std::stable_sort (candidates.begin (), candidates.end (),
                    [] (const InstanceMatch& a, const InstanceMatch& b) { return a.iou > b.iou; });
  std::map<std::uint32_t, int> label_to_truth;
  std::map<int, std::uint32_t> truth_to_label;
  for (const auto& c : candidates) {
    if (label_to_truth.count (c.label) || truth_to_label.count (c.truth_instance))
      continue;
    label_to_truth[c.label] = c.truth_instance;
    truth_to_label[c.truth_instance] = c.label;
    s.matches.push_back (c);
  }
  std::sort (s.matches.begin (), s.matches.end (),
             [] (const InstanceMatch& a, const InstanceMatch& b) { return a.truth_instance < b.truth_instance; });
  s.true_positives = static_cast<int> (s.matches.size ());
  s.precision = s.predicted_instances ? static_cast<double> (s.true_positives) / s.predicted_instances : 1.0;
  s.recall = s.truth_instances ? static_cast<double> (s.true_positives) / s.truth_instances : 1.0;
  s.f1 = (s.precision + s.recall) > 0.0 ? 2.0 * s.precision * s.recall / (s.precision + s.recall) : 0.0;
  double iou_sum = 0.0;
  for (const auto& kv : best) {
    s.best_per_truth.push_back (kv.second);
    iou_sum += kv.second.iou;
  }
  s.mean_best_iou = best.empty () ? 0.0 : iou_sum / static_cast<double> (best.size ());

  // Correspondence error. Per matched prediction: its samples (as A), and its uvw index
  // over B ∩ T_B (as B); per matched truth instance: its template index.
  struct Matched
  {
    std::vector<std::size_t> samples;
    Nearest uvw;
  };
  std::map<std::uint32_t, std::unique_ptr<Matched>> matched;
  std::map<int, std::unique_ptr<Nearest>> templates;
  std::map<int, std::vector<std::uint32_t>> group_members; // group → matched labels (sorted)
  for (const auto& m : s.matches) {
    auto entry = std::make_unique<Matched> ();
    std::vector<std::size_t> candidates_a;
    for (const std::size_t i : label_rows.at (m.label)) {
      if (truth[i].instance != m.truth_instance)
        continue;
      const auto& p = labels[i];
      if (!finite3 (p.u, p.v, p.w)) {
        ++s.non_finite_uvw;
        continue;
      }
      entry->uvw.add (p.u, p.v, p.w, i);
      if (finite3 (truth[i].tu, truth[i].tv, truth[i].tw))
        candidates_a.push_back (i);
    }
    entry->uvw.build ();
    entry->samples = fixedSubset (std::move (candidates_a), options.max_points_per_instance,
                                  options.seed + static_cast<std::uint64_t> (m.label));
    matched[m.label] = std::move (entry);

    auto tmpl = std::make_unique<Nearest> ();
    for (const std::size_t i : truth_rows.at (m.truth_instance)) {
      const auto& t = truth[i];
      if (finite3 (t.tu, t.tv, t.tw))
        tmpl->add (t.tu, t.tv, t.tw, i);
    }
    tmpl->build ();
    templates[m.truth_instance] = std::move (tmpl);
    group_members[m.group].push_back (m.label);
  }

  std::vector<double> errors;
  for (auto& kv : group_members) {
    std::vector<std::uint32_t>& members = kv.second;
    std::sort (members.begin (), members.end ());
    std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
    for (const std::uint32_t a : members)
      for (const std::uint32_t b : members)
        if (a != b)
          pairs.emplace_back (a, b);
    pairs = fixedSubset (std::move (pairs), options.max_pairs_per_group,
                         options.seed + 7919u * static_cast<std::uint64_t> (static_cast<std::int64_t> (kv.first) + 1));
    for (const auto& ab : pairs) {
      const Matched& a = *matched.at (ab.first);
      const Matched& b = *matched.at (ab.second);
      const int tb = label_to_truth.at (ab.second);
      const Nearest& tmpl = *templates.at (tb);
      if (a.samples.empty () || b.uvw.empty () || tmpl.empty ())
        continue;
      const double diagonal = truth_diagonals[tb];
      for (const std::size_t i : a.samples) {
        const auto& p = labels[i];
        const auto& t = truth[i];
        const std::size_t claimed = b.uvw.nearest (p.u, p.v, p.w);
        const std::size_t correct = tmpl.nearest (t.tu, t.tv, t.tw);
        const Eigen::Vector3d d =
            truth[claimed].getVector3fMap ().cast<double> () - truth[correct].getVector3fMap ().cast<double> ();
        errors.push_back (d.norm () / diagonal);
      }
      ++s.correspondence_pairs;
    }
  }
  s.correspondence_samples = errors.size ();
  s.median_correspondence_error = quantile (errors, 0.5);
  s.p90_correspondence_error = quantile (std::move (errors), 0.9);
  return s;
}

std::vector<double>
readTruthDiagonals (const std::string& truth_json)
{
  const nlohmann::ordered_json v = readJsonFile (truth_json);
  std::vector<double> diagonals;
  try {
    const nlohmann::ordered_json& instances = json::array (json::at (v, "instances"));
    for (std::size_t i = 0; i < instances.size (); ++i) {
      const long long id = json::asInt (json::at (instances[i], "id"));
      if (id < 0 || id > 100000000)
        throw InputError (truth_json, "instance id " + std::to_string (id) + " out of range");
      if (static_cast<std::size_t> (id) >= diagonals.size ())
        diagonals.resize (static_cast<std::size_t> (id) + 1, kNaN);
      if (json::find (instances[i], "diagonal"))
        diagonals[static_cast<std::size_t> (id)] = json::asNumber (json::at (instances[i], "diagonal"));
    }
  }
  catch (const json::Error& e) {
    throw InputError (truth_json, std::string ("not a pcl_subsym_synth truth file: ") + e.what ());
  }
  return diagonals;
}

std::vector<double>
sceneDiagonals (const synth::Scene& scene)
{
  std::vector<double> d (scene.instances.size () + 1, kNaN);
  for (const auto& in : scene.instances)
    d[static_cast<std::size_t> (in.id)] = in.diagonal;
  return d;
}

nlohmann::ordered_json
readJsonFile (const std::string& path)
{
  try {
    return json::parseFile (path);
  }
  catch (const json::Error& e) {
    // json::parseFile's message is "PATH: problem"; InputError adds the path itself.
    std::string problem = e.what ();
    if (problem.rfind (path + ": ", 0) == 0)
      problem.erase (0, path.size () + 2);
    throw InputError (path, problem);
  }
}

DetectionScore
scoreFiles (const std::string& labels_pcd, const std::string& truth_prefix, const ScoreOptions& options)
{
  using pcl::PCLPointField;
  pcl::PointCloud<PointInstanceLabel> labels;
  pcl::PointCloud<PointSynthTruth> truth;
  loadRows (labels_pcd,
            {{"label", PCLPointField::UINT32},
             {"group", PCLPointField::INT32},
             {"u", PCLPointField::FLOAT32},
             {"v", PCLPointField::FLOAT32},
             {"w", PCLPointField::FLOAT32}},
            labels);
  const std::string truth_pcd = truth_prefix + ".pcd";
  loadRows (truth_pcd,
            {{"x", PCLPointField::FLOAT32},
             {"y", PCLPointField::FLOAT32},
             {"z", PCLPointField::FLOAT32},
             {"instance", PCLPointField::INT32},
             {"tu", PCLPointField::FLOAT32},
             {"tv", PCLPointField::FLOAT32},
             {"tw", PCLPointField::FLOAT32}},
            truth);
  if (labels.size () != truth.size ())
    throw InputError (labels_pcd, "has " + std::to_string (labels.size ()) + " rows but " + truth_pcd + " has " +
                                      std::to_string (truth.size ()) + " (not the labels of that scene?)");
  const std::string truth_json = truth_prefix + ".json";
  std::vector<double> diagonals = readTruthDiagonals (truth_json);
  // Truth made by others (the NUIST facades' labels) gives no diagonals: take each
  // instance's from the bounding box of its truth points.
  {
    std::map<int, Eigen::AlignedBox3f> boxes;
    for (const auto& t : truth)
      if (t.instance > 0 && t.getVector3fMap ().allFinite ())
        boxes[t.instance].extend (t.getVector3fMap ());
    for (const auto& b : boxes) {
      const auto id = static_cast<std::size_t> (b.first);
      if (id >= diagonals.size ())
        diagonals.resize (id + 1, kNaN);
      if (!std::isfinite (diagonals[id]))
        diagonals[id] = static_cast<double> (b.second.diagonal ().norm ());
    }
  }
  try {
    return scoreDetection (labels, truth, diagonals, options);
  }
  catch (const std::invalid_argument& e) {
    throw InputError (labels_pcd, std::string (e.what ()) + " (against " + truth_prefix + ")");
  }
}

nlohmann::ordered_json
toJson (const DetectionScore& s)
{
  nlohmann::ordered_json v = nlohmann::ordered_json::object ();
  v["truth_instances"] = s.truth_instances;
  v["predicted_instances"] = s.predicted_instances;
  v["true_positives"] = s.true_positives;
  v["precision"] = s.precision;
  v["recall"] = s.recall;
  v["f1"] = s.f1;
  v["mean_best_iou"] = s.mean_best_iou;
  auto orNull = [] (double d) { return std::isfinite (d) ? nlohmann::ordered_json (d) : nlohmann::ordered_json (); };
  v["median_correspondence_error"] = orNull (s.median_correspondence_error);
  v["p90_correspondence_error"] = orNull (s.p90_correspondence_error);
  v["correspondence_samples"] = s.correspondence_samples;
  v["correspondence_pairs"] = s.correspondence_pairs;
  v["non_finite_uvw"] = s.non_finite_uvw;
  nlohmann::ordered_json matches = nlohmann::ordered_json::array ();
  for (const auto& m : s.matches)
    matches.push_back (matchJson (m));
  v["matches"] = matches;
  nlohmann::ordered_json best = nlohmann::ordered_json::array ();
  for (const auto& m : s.best_per_truth)
    best.push_back (matchJson (m));
  v["best_per_truth"] = best;
  return v;
}

} // namespace scoring
} // namespace pcl_subsym
