/*
 * pcl_subsym_bench_score LABELS.pcd TRUTH_PREFIX [--report report.json] [-o score.json]
 *                        [--iou T] [--max-points N] [--max-pairs N] [--seed S]
 *
 * Scores a detection (pcl_subsym_detect's labels.pcd) against the ground truth of
 * pcl_subsym_synth (TRUTH_PREFIX.pcd and TRUTH_PREFIX.json) with the scorer of tests/scoring
 * (tests/scoring/scorer.h, where the definitions are): instance F1 at IoU ≥ T, and the
 * median / 90th-percentile correspondence error as fractions of an instance's diagonal.
 * Prints the score as JSON (and writes it to -o). With --report (the run's report.json)
 * it adds, per detected group, its dimension and how many of its instances are true
 * positives, the scene's latent dimension (TRUTH_PREFIX.json "groups"[]."dimension") and
 * whether every group holding a true positive has that dimension.
 *
 * Exit 0 on success, 2 with `error: FILE: problem` on bad usage or input, 1 otherwise.
 */
#include "bench_common.h"
#include "scoring/scorer.h"

#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/json_util.h>

#include <nlohmann/json.hpp>

#include <pcl/console/print.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

using namespace pcl_subsym;

namespace
{

const char* kUsage = "usage: pcl_subsym_bench_score LABELS.pcd TRUTH_PREFIX [--report report.json] [-o score.json]\n"
                     "                              [--iou T] [--max-points N] [--max-pairs N] [--seed S]\n"
                     "  LABELS.pcd      labels.pcd of pcl_subsym_detect (x y z label group u v w)\n"
                     "  TRUTH_PREFIX    the --truth PREFIX of pcl_subsym_synth (PREFIX.pcd, PREFIX.json)\n"
                     "  --report F      the run's report.json: add per-group dimension and the latent count\n"
                     "  -o, --output F  also write the JSON to F\n"
                     "  --iou T         IoU threshold of a match (default 0.5)\n"
                     "  --max-points N  correspondence samples per instance and pair (default 2000; 0 = all)\n"
                     "  --max-pairs N   ordered instance pairs per group (default 1000; 0 = all)\n"
                     "  --seed S        seed of the sample subsets (default 1)\n";

using bench::Usage;

double
number (const std::string& option, const std::string& text)
{
  char* end = nullptr;
  const double v = std::strtod (text.c_str (), &end);
  if (text.empty () || *end != '\0' || !std::isfinite (v))
    throw Usage (option + ": not a number: '" + text + "'");
  return v;
}

std::size_t
count (const std::string& option, const std::string& text)
{
  const double v = number (option, text);
  if (v < 0 || v != std::floor (v) || v > 1e15)
    throw Usage (option + ": not a non-negative integer: '" + text + "'");
  return static_cast<std::size_t> (v);
}

/** Adds the dimensions of the report's groups and the scene's latent count. */
void
addDimensions (nlohmann::ordered_json& out, const scoring::DetectionScore& score, const std::string& report_path,
               const std::string& truth_json_path)
{
  const nlohmann::ordered_json report = scoring::readJsonFile (report_path);
  const nlohmann::ordered_json truth = scoring::readJsonFile (truth_json_path);
  std::map<long long, long long> truth_group_dim; // truth group id → latent dimension
  std::map<long long, long long> instance_group;  // truth instance id → truth group id
  try {
    for (const auto& g : json::array (json::at (truth, "groups")))
      truth_group_dim[json::asInt (json::at (g, "id"))] = json::asInt (json::at (g, "dimension"));
    for (const auto& i : json::array (json::at (truth, "instances")))
      instance_group[json::asInt (json::at (i, "id"))] = json::asInt (json::at (i, "group"));
  }
  catch (const json::Error& e) {
    throw InputError (truth_json_path, std::string ("not a pcl_subsym_synth truth file: ") + e.what ());
  }
  // Per predicted group: its true positives and the truth groups they are in.
  std::map<long long, int> tp;
  std::map<long long, std::map<long long, int>> tp_truth_groups;
  for (const auto& m : score.matches) {
    ++tp[m.group];
    ++tp_truth_groups[m.group][instance_group.count (m.truth_instance) ? instance_group[m.truth_instance] : -1];
  }
  nlohmann::ordered_json groups = nlohmann::ordered_json::array ();
  bool all_ok = true, any = false;
  try {
    for (const auto& g : json::array (json::at (report, "groups"))) {
      const long long id = json::asInt (json::at (g, "id"));
      nlohmann::ordered_json e = nlohmann::ordered_json::object ();
      e["id"] = id;
      e["dimension"] = json::asInt (json::at (g, "dimension"));
      e["num_instances"] = json::at (g, "instances").size ();
      e["true_positives"] = tp.count (id) ? tp[id] : 0;
      if (tp.count (id)) {
        long long truth_group = -1;
        int most = 0;
        for (const auto& kv : tp_truth_groups[id])
          if (kv.second > most) {
            most = kv.second;
            truth_group = kv.first;
          }
        if (truth_group_dim.count (truth_group)) {
          const long long latent = truth_group_dim[truth_group];
          const bool ok = latent == json::asInt (json::at (g, "dimension"));
          e["latent_dimension"] = latent;
          e["dimension_correct"] = ok;
          all_ok = all_ok && ok;
          any = true;
        }
      }
      groups.push_back (e);
    }
  }
  catch (const json::Error& e) {
    throw InputError (report_path, std::string ("not a pcl_subsym_detect report: ") + e.what ());
  }
  out["groups"] = groups;
  out["latent_dimension"] =
      truth_group_dim.empty () ? nlohmann::ordered_json () : nlohmann::ordered_json (truth_group_dim.begin ()->second);
  out["dimension_correct"] = any ? nlohmann::ordered_json (all_ok) : nlohmann::ordered_json ();
}

int
run (int argc, char** argv)
{
  std::vector<std::string> positional;
  std::string report, output;
  scoring::ScoreOptions options;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&] () -> std::string {
      if (i + 1 >= argc)
        throw Usage (a + " needs a value");
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    }
    if (a == "--report")
      report = value ();
    else if (a == "-o" || a == "--output")
      output = value ();
    else if (a == "--iou") {
      options.iou_threshold = number (a, value ());
      if (options.iou_threshold <= 0.0 || options.iou_threshold > 1.0)
        throw Usage ("--iou must be in (0, 1]");
    }
    else if (a == "--max-points")
      options.max_points_per_instance = count (a, value ());
    else if (a == "--max-pairs")
      options.max_pairs_per_group = count (a, value ());
    else if (a == "--seed")
      options.seed = static_cast<std::uint64_t> (count (a, value ()));
    else if (a.size () > 1 && a[0] == '-')
      throw Usage ("unknown option " + a);
    else
      positional.push_back (a);
  }
  if (positional.size () != 2)
    throw Usage ("expected LABELS.pcd and TRUTH_PREFIX (got " + std::to_string (positional.size ()) + " arguments)");
  const std::string& labels = positional[0];
  const std::string& prefix = positional[1];

  const scoring::DetectionScore score = scoring::scoreFiles (labels, prefix, options);
  nlohmann::ordered_json out = nlohmann::ordered_json::object ();
  out["labels"] = labels;
  out["truth"] = prefix;
  nlohmann::ordered_json opts = nlohmann::ordered_json::object ();
  opts["iou_threshold"] = options.iou_threshold;
  opts["max_points_per_instance"] = options.max_points_per_instance;
  opts["max_pairs_per_group"] = options.max_pairs_per_group;
  opts["seed"] = static_cast<unsigned long long> (options.seed);
  out["options"] = opts;
  const nlohmann::ordered_json score_json = scoring::toJson (score);
  for (const auto& m : score_json.items ())
    out[m.key ()] = m.value ();
  if (!report.empty ())
    addDimensions (out, score, report, prefix + ".json");

  const std::string text = json::dump (out, 2) + "\n";
  if (!output.empty ()) {
    const std::string tmp = output + ".tmp." + std::to_string (::getpid ());
    {
      std::ofstream f (tmp, std::ios::binary);
      f << text;
      if (!f.flush ()) {
        std::remove (tmp.c_str ());
        throw InputError (output, "cannot write");
      }
    }
    std::error_code ec;
    std::filesystem::rename (tmp, output, ec);
    if (ec) {
      std::remove (tmp.c_str ());
      throw InputError (output, "cannot write: " + ec.message ());
    }
  }
  std::cout << text;
  return 0;
}

} // namespace

int
main (int argc, char** argv)
{
  pcl::console::setVerbosityLevel (pcl::console::L_ALWAYS);
  return bench::runScoring (kUsage, [&] { return run (argc, argv); });
}
