/*
 * pcl_subsym — the detection run every tool shares (not installed, not part of the
 * library): pcl_subsym_detect writes it to OUTDIR, and the application tools
 * (denoise, complete, transfer) either run it themselves or read an earlier run's
 * OUTDIR back.
 */
#pragma once

#include "tool_common.h"

#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/pipeline/parameters.h>
#include <pcl_subsym/pipeline/pipeline.h>
#include <pcl_subsym/point_types.h>

#include <pcl/point_cloud.h>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <map>
#include <string>

namespace pcl_subsym
{
namespace tools
{

/** \brief The detection options beside the parameters: semi-supervised seeds, forced
  * Poisson resampling, progress output. */
struct DetectOptions
{
  std::string seeds;
  bool poisson = false;
  bool verbose = false;
};

/** \brief Declare --seeds and --poisson on a parser. */
void
addDetectOptions (ArgParser& args);

/** \brief The options addDetectOptions declared, with -v.
  * \throws InputError when --seeds is not a regular file of at most kMaxSmallInputBytes */
DetectOptions
readDetectOptions (const ArgParser& args, bool verbose);

/** \brief Everything one detection produced. */
struct DetectionRun
{
  /** \brief The cloud the stages ran on (Poisson-resampled, or the loaded input). */
  LoadedCloud analysis;
  Features features;
  DenseDetection detection;
  /** \brief One row per input file row (labels.pcd). */
  Labels labels;
  /** \brief The rows of labels per instance label (countLabelledRows). */
  std::map<std::uint32_t, std::size_t> rows_per_label;
  /** \brief report.json without "timings_s". */
  nlohmann::ordered_json report = nlohmann::ordered_json::object ();
  /** \brief Stage times in run order ("noise", "poisson", the pipeline's stages). */
  nlohmann::ordered_json timings = nlohmann::ordered_json::object ();
  bool seeded = false;
  /** \brief medianSurfaceVariation of the analysis cloud. */
  double surface_variation = 0.0;
  /** \brief The points fill a volume (automatic mode): no stage ran, nothing found. */
  bool volume = false;
};

/** \brief The file has the extension .las (any case): its labels are also written as LAS. */
bool
isLasFile (const std::string& path);

/** \brief Run the detection (noise estimate, optional resampling, features, automatic or
  * seeded matching, model, refinement, dense stages, labels) on a loaded input.
  * \throws InputError for bad seeds, StageError on an internal failure */
DetectionRun
runDetection (const std::string& input_path, const LoadedCloud& input, const Parameters& params,
              const DetectOptions& options);

/** \brief Before the run: create and lock outdir and register its files — labels.pcd,
  * labels.ply, labels.las for a LAS input, seeded_graph.json in the seeded mode (old
  * ones of these two are removed at commit otherwise) and report.json, the completion
  * marker (OutputFiles).
  * \throws UsageError when outdir or one of its files cannot be written */
void
prepareDetectionFiles (const std::string& outdir, const std::string& input_path, const DetectOptions& options,
                       OutputFiles& out);

/** \brief Write labels.pcd, labels.ply (and seeded_graph.json in the seeded mode) of a run
  * under outdir; report.json is the caller's (it adds the timings), then out.commit (). */
void
writeDetectionFiles (const DetectionRun& run, const std::string& outdir, OutputFiles& out);

/** \brief A 4×4 transform as report.json writes it (rows of 4 numbers), its translation
  * moved by offset (the analysis frame's offset back to the file's frame). */
nlohmann::ordered_json
matrixJson (Eigen::Matrix4d m, const Eigen::Vector3d& offset);

/** \brief Write labels as a binary PLY of their points coloured by instance (grey outside
  * instances), the labels.ply of a detection. \return false when PCL's writer fails */
bool
saveLabelsPly (const pcl::PointCloud<PointInstanceLabel>& labels, const std::string& path);

/** \brief Print the one-line-per-group summary of a run to stdout. */
void
printDetectionSummary (const std::string& tool, const std::string& input, const DetectionRun& run);

/** \brief An earlier pcl_subsym_detect output directory, read back. */
struct DetectionFiles
{
  /** \brief OUTDIR/labels.pcd: one row per input row. */
  Labels labels;
  /** \brief OUTDIR/report.json (its "groups" give each group's reference label). */
  nlohmann::ordered_json report;
};

/** \brief Refuse --result OUTDIR unless it is a directory holding report.json (the mark
  * of a complete result) and labels.pcd as regular files; cheap, to fail before loading.
  * \throws InputError naming the directory or the file */
void
checkDetectionDirectory (const std::string& outdir);

/** \brief Read OUTDIR/labels.pcd and OUTDIR/report.json (checkDetectionDirectory first),
  * checking that labels.pcd has the fields of the contract and num_rows rows (the input's).
  * \throws InputError naming the file and the problem */
DetectionFiles
loadDetectionFiles (const std::string& outdir, std::size_t num_rows, const std::string& input_path);

/** \brief The label of each group's reference instance from a report ("groups" → id,
  * reference_instance → that instance's label); groups without one are left out. */
std::map<int, std::uint32_t>
referenceLabels (const nlohmann::ordered_json& report);

/** \brief Labels of an analysis cloud from the rows of labels.pcd: row input_index[i]
  * for point i, u v w moved into the analysis frame (offset subtracted). */
pcl::PointCloud<PointInstanceLabel>::Ptr
analysisLabels (const LoadedCloud& input, const pcl::PointCloud<PointInstanceLabel>& rows);

/** \brief What an application tool (denoise, complete, transfer) works on: the loaded
  * input and a detection of it, from --result OUTDIR or run here. */
struct ApplicationInput
{
  LoadedCloud input;
  /** \brief One row per point of input.cloud, u v w in the analysis frame. */
  pcl::PointCloud<PointInstanceLabel>::Ptr labels;
  /** \brief One row per file row, as in labels.pcd (file frame). */
  pcl::PointCloud<PointInstanceLabel> rows;
  /** \brief Group id → label of its reference instance. */
  std::map<int, std::uint32_t> references;
  /** \brief The detection's report.json. */
  nlohmann::ordered_json report;
  /** \brief Seconds spent loading and detecting (or reading --result). */
  double load_s = 0.0;
  double detect_s = 0.0;
};

/** \brief The noise σ of a loaded cloud as the detection estimates it (absolute). */
double
estimateInputNoise (const LoadedCloud& input, const Parameters& params);

/** \brief Declare --result and the detection options (addDetectOptions). */
void
addApplicationOptions (ArgParser& args);

/** \brief The command line of every `TOOL INPUT -o OUTPUT(.pcd|.ply) [--result OUTDIR] ...`
  * application tool: declare -o/--output (output_value, output_help), the application
  * options, --config, --print-config, -v/--verbose and INPUT on args (after the tool's own
  * options), parse, read the parameters, and check INPUT, -o and the output's extension
  * (.pcd or .ply), and that INPUT, --seeds and --result are regular files (checkInputFile,
  * checkDetectionDirectory).
  * Returns false when the tool has nothing more to do (--help or --print-config printed).
  * \throws UsageError on a missing INPUT or -o, or another output extension; InputError on
  * an input that is not a regular file */
bool
parseApplicationRun (ArgParser& args, int argc, char** argv, const std::string& output_value,
                     const std::string& output_help, RunLine& run);

/** \brief Load INPUT and take its detection from --result OUTDIR, or run it.
  * \throws InputError on bad input, a bad OUTDIR or bad seeds */
ApplicationInput
loadApplicationInput (const std::string& input_path, const Parameters& params, const ArgParser& args, bool verbose);

} // namespace tools
} // namespace pcl_subsym
