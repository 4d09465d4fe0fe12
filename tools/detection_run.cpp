#include "detection_run.h"
#include "output_rows.h"
#include "palette.h"

#include <pcl_subsym/io/graph_io.h>
#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/las_io.h>
#include <pcl_subsym/io/seeds_io.h>
#include <pcl_subsym/surface/poisson_resampling.h>

#include <pcl/console/time.h>
#include <pcl/io/pcd_io.h>
#include <pcl/io/ply_io.h>
#include <pcl/kdtree/kdtree_flann.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

namespace pcl_subsym
{
namespace tools
{

namespace
{

/** The point format and minor version of a LAS file that readLas accepted. */
std::pair<int, int>
lasFormat (const std::string& path)
{
  std::ifstream in (path, std::ios::binary);
  unsigned char minor = 4, format = 6;
  in.seekg (25);
  in.read (reinterpret_cast<char*> (&minor), 1);
  in.seekg (104);
  in.read (reinterpret_cast<char*> (&format), 1);
  if (!in)
    throw InputError (path, "cannot read the LAS header again");
  return {format & 0x3f, minor};
}

/** labels.las: the input's LAS records with every field kept (intensity, returns,
  * classification, GPS time, colours, extra bytes) and the labels as Extra Bytes
  * dimensions label (uint32), group (int32), u v w (float32, as in labels.pcd), in the
  * input's point format and version. */
void
saveLabelsLas (const pcl::PointCloud<PointInstanceLabel>& labels, const std::string& input, const std::string& path)
{
  pcl::PCLPointCloud2 rows = loadFileRows (input);
  if (static_cast<std::size_t> (rows.width) * rows.height != labels.size ())
    throw std::runtime_error ("labels.las: the input's rows changed while it was analysed");
  std::vector<std::string> extra;
  for (const auto& f : rows.fields)
    extra.push_back (f.name);
  const std::pair<const char*, std::uint8_t> added[] = {{"label", pcl::PCLPointField::UINT32},
                                                        {"group", pcl::PCLPointField::INT32},
                                                        {"u", pcl::PCLPointField::FLOAT32},
                                                        {"v", pcl::PCLPointField::FLOAT32},
                                                        {"w", pcl::PCLPointField::FLOAT32}};
  for (const auto& a : added)
    addField (rows, a.first, a.second);
  for (std::size_t i = 0; i < labels.size (); ++i) {
    setRowValue (rows, "label", i, labels[i].label);
    setRowValue (rows, "group", i, labels[i].group);
    setRowValue (rows, "u", i, labels[i].u);
    setRowValue (rows, "v", i, labels[i].v);
    setRowValue (rows, "w", i, labels[i].w);
  }
  const auto [format, minor] = lasFormat (input);
  writeLas (path, rows, format, minor);
}

} // namespace

nlohmann::ordered_json
matrixJson (Eigen::Matrix4d m, const Eigen::Vector3d& offset)
{
  m.topRightCorner<3, 1> () += offset; // model frame → the file's frame
  nlohmann::ordered_json rows = nlohmann::ordered_json::array ();
  for (int r = 0; r < 4; ++r) {
    nlohmann::ordered_json row = nlohmann::ordered_json::array ();
    for (int c = 0; c < 4; ++c)
      row.push_back (m (r, c));
    rows.push_back (row);
  }
  return rows;
}

bool
saveLabelsPly (const pcl::PointCloud<PointInstanceLabel>& labels, const std::string& path)
{
  pcl::PointCloud<pcl::PointXYZRGB> coloured;
  coloured.resize (labels.size ());
  for (std::size_t i = 0; i < labels.size (); ++i) {
    auto& q = coloured[i];
    q.x = labels[i].x;
    q.y = labels[i].y;
    q.z = labels[i].z;
    const auto c = tools::labelColour (labels[i].label);
    q.r = c[0];
    q.g = c[1];
    q.b = c[2];
  }
  coloured.width = static_cast<std::uint32_t> (coloured.size ());
  coloured.height = 1;
  coloured.is_dense = labels.is_dense;
  return pcl::io::savePLYFileBinary (path, coloured) >= 0;
}

namespace
{

/** The "groups" array of report.json (the README describes its fields). */
nlohmann::ordered_json
groupsJson (const DenseDetection& detection, const std::map<std::uint32_t, std::size_t>& rows,
            const Eigen::Vector3d& offset)
{
  nlohmann::ordered_json groups = nlohmann::ordered_json::array ();
  for (const auto& g : detection.groups) {
    nlohmann::ordered_json jg = nlohmann::ordered_json::object ();
    jg["id"] = g.id;
    jg["dimension"] = g.modelDimension ();
    jg["discrete_dimension"] = g.dimension;
    const Eigen::VectorXd& eigenvalues = g.modelEigenvalues ();
    jg["eigenvalues"] = std::vector<double> (eigenvalues.data (), eigenvalues.data () + eigenvalues.size ());
    jg["reference_instance"] = g.reference_instance;
    nlohmann::ordered_json instances = nlohmann::ordered_json::array ();
    for (const auto& inst : g.instances) {
      nlohmann::ordered_json ji = nlohmann::ordered_json::object ();
      ji["id"] = inst.id;
      ji["label"] = inst.label;
      const auto r = rows.find (static_cast<std::uint32_t> (inst.label));
      ji["num_points"] = r == rows.end () ? std::size_t (0) : r->second;
      ji["transform"] = matrixJson (inst.modelTransform (), offset);
      const Eigen::VectorXd& beta = inst.modelCoefficients ();
      ji["coefficients"] = std::vector<double> (beta.data (), beta.data () + beta.size ());
      ji["mahalanobis"] = inst.modelMahalanobis ();
      ji["complete"] = inst.complete;
      // How it was found: a complete graph match, a partial one kept by the refinement,
      // or the group's model placed where no graph match reached.
      ji["found_by"] = inst.graph_instance == DenseInstance::kModelPlacement ? "placement"
                       : inst.complete                                       ? "graph_match"
                                                                             : "partial_match";
      instances.push_back (ji);
    }
    jg["instances"] = instances;
    groups.push_back (jg);
  }
  return groups;
}

} // namespace

void
addDetectOptions (ArgParser& args)
{
  args.addOption ("--seeds", "SEEDS.txt",
                  "semi-supervised: clicked points 'x y z instance' a line (file coordinates, # comments); the k-th "
                  "point of every example corresponds; at least 2 examples of at least 3 points");
  args.addFlag ("--poisson", "Poisson-resample first (automatic above poisson.auto_noise_spacing); labels map back");
}

DetectOptions
readDetectOptions (const ArgParser& args, bool verbose)
{
  DetectOptions o;
  o.seeds = args.get ("seeds");
  if (!o.seeds.empty ())
    checkInputFile (o.seeds, kMaxSmallInputBytes, "a seeds file");
  o.poisson = args.has ("poisson");
  o.verbose = verbose;
  return o;
}

bool
isLasFile (const std::string& path)
{
  std::string ext = std::filesystem::path (path).extension ().string ();
  for (auto& c : ext)
    c = static_cast<char> (std::tolower (static_cast<unsigned char> (c)));
  return ext == ".las";
}

DetectionRun
runDetection (const std::string& input_path, const LoadedCloud& input, const Parameters& params,
              const DetectOptions& options)
{
  DetectionRun run;
  SeedExamples seeds;
  run.seeded = !options.seeds.empty ();
  if (run.seeded) {
    seeds = loadSeeds (options.seeds);
    if (options.verbose)
      std::cerr << "seeds: " << seeds.numExamples () << " examples of " << seeds.pointsPerExample () << " points from "
                << seeds.file << std::endl;
  }
  Pipeline pipeline (params);
  if (options.verbose)
    pipeline.setProgress (
        [] (const std::string& name, const std::string& msg) { std::cerr << name << ": " << msg << std::endl; });
  PipelineRun result = pipeline.run (input, run.seeded ? &seeds : nullptr, options.poisson);
  for (const auto& t : pipeline.timings ())
    run.timings[t.first] = t.second;
  run.surface_variation = result.surface_variation;
  run.volume = result.volume;
  run.features = std::move (result.features);
  run.detection = std::move (result.detection);
  run.labels = std::move (result.labels);
  run.rows_per_label = countLabelledRows (run.labels);
  LoadedCloud& in = result.analysis;
  const double noise = result.noise;
  const bool resample = result.resampled;
  nlohmann::ordered_json seeded_report = nlohmann::ordered_json::object ();
  if (run.seeded) {
    const SeededFeatures& s = result.seeded_features;
    seeded_report["examples"] = seeds.numExamples ();
    seeded_report["points_per_example"] = seeds.pointsPerExample ();
    seeded_report["descriptor_radius"] = s.descriptor_radius;
    seeded_report["working_points"] = s.samples;
    seeded_report["candidates"] = s.candidates;
    seeded_report["feature_points"] = s.feature_points;
    seeded_report["pattern_edges"] = s.pattern.size ();
    seeded_report["matches"] = s.matches_found;
    seeded_report["sigma_descr"] = s.sigma;
  }

  nlohmann::ordered_json& report = run.report;
  report["input"] = input_path;
  report["num_points"] = in.num_input_points;
  report["noise_estimate"] = noise;
  report["resampled"] = resample;
  report["surface_variation"] = run.surface_variation;
  report["mode"] = run.seeded ? "seeded" : "automatic";
  if (run.seeded)
    report["seeded"] = seeded_report;
  if (result.relaxed_coverage >= 0.0) {
    nlohmann::ordered_json relaxed = nlohmann::ordered_json::object ();
    relaxed["max_degree_difference"] = params.matching.max_degree_difference;
    relaxed["coverage"] = result.coverage;
    relaxed["relaxed_max_degree_difference"] = params.matching.max_degree_difference + 1;
    relaxed["relaxed_coverage"] = result.relaxed_coverage;
    relaxed["chosen_max_degree_difference"] = result.max_degree_difference;
    report["relaxed_degree"] = relaxed;
  }
  if (result.border_lines > 0) {
    nlohmann::ordered_json borders = nlohmann::ordered_json::object ();
    borders["lines"] = result.border_lines;
    borders["crease_coverage"] = std::max (result.coverage, result.relaxed_coverage);
    borders["border_coverage"] = result.border_coverage;
    borders["gain"] = params.creases.borders_gain;
    borders["kept"] = result.borders_kept;
    report["border_lines"] = borders;
  }
  if (!result.finer_runs.empty ()) {
    nlohmann::ordered_json finer = nlohmann::ordered_json::object ();
    finer["radius_spacing"] = params.curvature.radius_spacing;
    nlohmann::ordered_json runs = nlohmann::ordered_json::array ();
    for (const auto& [radius, coverage] : result.finer_runs)
      runs.push_back ({{"radius_spacing", radius}, {"coverage", coverage}});
    finer["runs"] = runs;
    finer["chosen_radius_spacing"] = result.radius_spacing;
    report["finer_fallback"] = finer;
  }
  // The parameters in force: the fallback's fit radius when it chose one.
  Parameters in_force = params;
  if (result.radius_spacing > 0.0)
    in_force.curvature.radius_spacing = result.radius_spacing;
  if (result.relaxed_coverage >= 0.0 || result.borders_kept)
    in_force.matching.max_degree_difference = result.max_degree_difference;
  if (result.borders_kept)
    in_force.creases.borders = true;
  report["parameters"] = in_force.toJson ();
  report["groups"] = groupsJson (run.detection, run.rows_per_label, in.offset);
  run.analysis = std::move (in);
  return run;
}

void
prepareDetectionFiles (const std::string& outdir, const std::string& input_path, const DetectOptions& options,
                       OutputFiles& out)
{
  out.makeDirectory (outdir);
  out.path (outdir + "/labels.pcd");
  out.path (outdir + "/labels.ply");
  if (isLasFile (input_path))
    out.path (outdir + "/labels.las");
  else
    out.removeOnCommit (outdir + "/labels.las"); // an earlier LAS input's
  if (!options.seeds.empty ())
    out.path (outdir + "/seeded_graph.json");
  else
    out.removeOnCommit (outdir + "/seeded_graph.json"); // an earlier seeded run's
  out.path (outdir + "/report.json", true);
}

void
writeDetectionFiles (const DetectionRun& run, const std::string& outdir, OutputFiles& out)
{
  const std::uintmax_t bytes = run.labels.size () * sizeof (PointInstanceLabel) + 4096;
  out.write (
      outdir + "/labels.pcd",
      [&run] (const std::string& tmp) { return pcl::io::savePCDFileBinary (tmp, run.labels) >= 0; }, bytes);
  out.write (
      outdir + "/labels.ply", [&run] (const std::string& tmp) { return saveLabelsPly (run.labels, tmp); }, bytes);
  const std::string input = json::asString (json::at (run.report, "input"));
  if (isLasFile (input))
    out.write (
        outdir + "/labels.las",
        [&run, &input] (const std::string& tmp) {
          saveLabelsLas (run.labels, input, tmp);
          return true;
        },
        bytes);
  if (run.seeded)
    // The seeded feature graph (feature points and their dual edges), for inspection.
    out.writeText (outdir + "/seeded_graph.json", json::dump (graphToJson (run.features.graph), 2) + "\n");
}

void
printDetectionSummary (const std::string& tool, const std::string& input, const DetectionRun& run)
{
  const LoadedCloud& in = run.analysis;
  std::cout << tool << ": " << input << ": " << in.num_input_points << " points";
  if (in.num_dropped)
    std::cout << " (" << in.num_dropped << " non-finite dropped)";
  std::cout << ", feature graph " << run.features.graph.nodes.size () << " nodes, " << run.features.graph.edges.size ()
            << " edges\n";
  if (run.volume)
    std::cout << "the points fill a volume rather than sample a surface (median surface variation "
              << run.surface_variation << " at 256 neighbours, above " << Pipeline::kMaxSurfaceVariation
              << "): nothing to detect\n";
  if (run.detection.groups.empty ())
    std::cout << "no symmetry groups found\n";
  for (const auto& g : run.detection.groups) {
    int complete = 0;
    std::size_t points = 0;
    for (const auto& inst : g.instances) {
      complete += inst.complete;
      const auto r = run.rows_per_label.find (static_cast<std::uint32_t> (inst.label));
      points += r == run.rows_per_label.end () ? 0 : r->second;
    }
    std::cout << "group " << g.id << ": " << g.instances.size () << " instances (" << complete << " complete, "
              << g.instances.size () - complete << " refined partial), dimension " << g.modelDimension () << ", "
              << points << " points labelled\n";
  }
}

void
checkDetectionDirectory (const std::string& outdir)
{
  if (!std::filesystem::is_directory (outdir))
    throw InputError (outdir, "no such directory (--result wants a pcl_subsym_detect output directory)");
  // report.json is written last: without it the run that wrote OUTDIR did not finish.
  for (const char* name : {"/labels.pcd", "/report.json"}) {
    const std::string path = outdir + name;
    checkInputFile (path);
    if (!std::filesystem::is_regular_file (path))
      throw InputError (path, "missing (--result wants the directory of a finished pcl_subsym_detect run)");
  }
}

DetectionFiles
loadDetectionFiles (const std::string& outdir, std::size_t num_rows, const std::string& input_path)
{
  DetectionFiles files;
  const std::string labels_path = outdir + "/labels.pcd";
  const std::string report_path = outdir + "/report.json";
  checkDetectionDirectory (outdir);
  // The checked reader: labels.pcd may be damaged like any input.
  const pcl::PCLPointCloud2 blob = loadFileRows (labels_path);
  for (const char* f : {"x", "y", "z", "label", "group", "u", "v", "w"})
    if (!blobField (blob, f))
      throw InputError (labels_path, std::string ("has no field '") + f + "' (not a pcl_subsym_detect labels.pcd)");
  pcl::fromPCLPointCloud2 (blob, files.labels);
  if (files.labels.size () != num_rows)
    throw InputError (labels_path, "has " + std::to_string (files.labels.size ()) + " rows but " + input_path +
                                       " has " + std::to_string (num_rows) + " points (a detection of another file?)");
  files.report = json::parseFile (report_path);
  return files;
}

std::map<int, std::uint32_t>
referenceLabels (const nlohmann::ordered_json& report)
{
  std::map<int, std::uint32_t> refs;
  const nlohmann::ordered_json* groups = json::find (report, "groups");
  if (!groups || !groups->is_array ())
    return refs;
  for (const auto& g : *groups) {
    if (!json::find (g, "id") || !json::find (g, "reference_instance") || !json::find (g, "instances"))
      continue;
    const long long ref = json::asInt (json::at (g, "reference_instance"));
    for (const auto& inst : json::array (json::at (g, "instances")))
      if (json::find (inst, "id") && json::asInt (json::at (inst, "id")) == ref && json::find (inst, "label"))
        refs[static_cast<int> (json::asInt (json::at (g, "id")))] =
            static_cast<std::uint32_t> (json::asUnsigned (json::at (inst, "label")));
  }
  return refs;
}

pcl::PointCloud<PointInstanceLabel>::Ptr
analysisLabels (const LoadedCloud& input, const pcl::PointCloud<PointInstanceLabel>& rows)
{
  auto labels = pcl::make_shared<pcl::PointCloud<PointInstanceLabel>> ();
  labels->resize (input.cloud->size ());
  for (std::size_t i = 0; i < input.cloud->size (); ++i) {
    PointInstanceLabel q = rows[input.input_index[i]];
    const auto& p = (*input.cloud)[i];
    q.x = p.x;
    q.y = p.y;
    q.z = p.z;
    if (q.label != 0 && std::isfinite (q.u)) {
      q.u = static_cast<float> (static_cast<double> (q.u) - input.offset.x ());
      q.v = static_cast<float> (static_cast<double> (q.v) - input.offset.y ());
      q.w = static_cast<float> (static_cast<double> (q.w) - input.offset.z ());
    }
    (*labels)[i] = q;
  }
  labels->width = static_cast<std::uint32_t> (labels->size ());
  labels->height = 1;
  return labels;
}

double
estimateInputNoise (const LoadedCloud& input, const Parameters& params)
{
  return estimateNoise (*input.cloud, Pipeline::kNoiseNeighbours, 20000, params.general.threads);
}

void
addApplicationOptions (ArgParser& args)
{
  args.addOption ("--result", "OUTDIR",
                  "an earlier pcl_subsym_detect output of INPUT (labels.pcd, report.json); without it the detection "
                  "runs here");
  addDetectOptions (args);
}

bool
parseApplicationRun (ArgParser& args, int argc, char** argv, const std::string& output_value,
                     const std::string& output_help, RunLine& run)
{
  if (!parseRunLine (
          args, argc, argv, output_value, output_help, [&args] { addApplicationOptions (args); }, "progress on stderr",
          "missing -o " + output_value + " (see --help)", run))
    return false;
  checkCloudOutputPath (run.output);
  checkInputFile (run.input);
  readDetectOptions (args, run.verbose); // checks --seeds
  if (args.has ("result"))
    checkDetectionDirectory (args.get ("result"));
  return true;
}

ApplicationInput
loadApplicationInput (const std::string& input_path, const Parameters& params, const ArgParser& args, bool verbose)
{
  ApplicationInput app;
  pcl::console::TicToc clock;
  clock.tic ();
  app.input = loadInput (input_path, params, verbose);
  app.load_s = clock.toc () / 1000.0;
  clock.tic ();
  if (args.has ("result")) {
    if (args.has ("seeds") || args.has ("poisson"))
      throw UsageError ("--seeds and --poisson are detection options: not with --result");
    DetectionFiles files = loadDetectionFiles (args.get ("result"), app.input.num_input_points, input_path);
    app.rows = std::move (files.labels);
    app.report = std::move (files.report);
    if (verbose)
      std::cerr << "result: read " << args.get ("result") << "/labels.pcd and report.json" << std::endl;
  }
  else {
    if (verbose)
      std::cerr << "no --result: running the detection" << std::endl;
    DetectionRun run = runDetection (input_path, app.input, params, readDetectOptions (args, verbose));
    app.rows = std::move (run.labels);
    app.report = std::move (run.report);
  }
  app.detect_s = clock.toc () / 1000.0;
  app.references = referenceLabels (app.report);
  app.labels = analysisLabels (app.input, app.rows);
  return app;
}

} // namespace tools
} // namespace pcl_subsym
