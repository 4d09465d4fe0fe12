/*
 * pcl_subsym_detect INPUT -o OUTDIR [--config F] [--seeds SEEDS.txt] [--poisson] [-v]
 *
 * The main job: find the subspace symmetries of a scan and write report.json,
 * labels.pcd and labels.ply. It runs loading and checking, the feature stages
 * (signed curvature, creases, feature graph), the randomized graph matching, the discrete
 * subspace model of every group (Procrustes + PCA of the complete matches' arc-length
 * samples) and the discrete refinement of the partial matches (Eq. 2 against the crease
 * points, Mahalanobis test), and reports every group with its instances' transforms,
 * coefficients and Mahalanobis distances.
 *
 * Then the dense stages (§4.2): each instance's region (the points its matched crease
 * pattern encloses), the thin-plate warp of the reference region onto every other
 * instance, and the dense subspace model; labels.pcd gives every region point its
 * instance and, as u v w, the reference point it corresponds to.
 *
 * OUTDIR is written as one transaction (OutputFiles): report.json is removed first
 * and written last, so report.json present means the result is complete and the labels
 * beside it come from the same run; a failed or killed run leaves the previous result.
 * OUTDIR is locked for the run: a second run into it fails at once.
 */
#include "detection_run.h"
#include "tool_common.h"

#include <pcl_subsym/io/json_util.h>

#include <pcl/console/time.h>

#include <iostream>

using namespace pcl_subsym;

int
main (int argc, char** argv)
{
  return tools::runTool ([&] {
    tools::ArgParser args (
        "pcl_subsym_detect", "INPUT -o OUTDIR [--config F] [--seeds SEEDS.txt] [--poisson] [-v]",
        "Find subspace symmetries (repeated, non-rigidly varying parts) in a point cloud or mesh\n"
        "(PCD, PLY, OBJ or XYZ text) and write OUTDIR/report.json, labels.pcd and labels.ply.\n"
        "Stages: load and check, noise estimate and Poisson resampling of noisy input, signed\n"
        "curvature, crease lines, feature graph, randomized graph matching, a discrete subspace\n"
        "model (Procrustes + PCA) per group of complete matches, refinement of the partial\n"
        "matches against the crease points (Mahalanobis <= 3), each instance's dense region, a\n"
        "thin-plate warp of the reference region onto every other instance (dense\n"
        "correspondences, u v w in labels.pcd) and the dense subspace model.\n"
        "With --seeds, the semi-supervised mode: the clicked examples' descriptors find the feature\n"
        "points, their geodesic Voronoi graph carries the clicked pattern, and its matches form the group.\n"
        "No group found is a success (exit 0). report.json is written last: OUTDIR holds a complete result\n"
        "exactly when it has a report.json; a failed run leaves the previous result as it was.\n"
        "Parameters (--print-config lists them with their values): general, normals,\n"
        "poisson, curvature, creases, graph, matching, subspace, dense; see the README's parameter table.");
    tools::addDetectOptions (args);
    tools::RunLine run;
    if (!tools::parseStandardRun (args, argc, argv, run))
      return 0;
    const Parameters& params = run.params;
    const std::string& input = run.input;
    const std::string& outdir = run.output;
    const bool verbose = run.verbose;
    const tools::DetectOptions options = tools::readDetectOptions (args, verbose);
    // Lock OUTDIR and create the temporaries before the work: a directory we cannot
    // write into, or another run writing there, fails now.
    OutputFiles out;
    tools::prepareDetectionFiles (outdir, input, options, out);

    pcl::console::TicToc total, stage;
    total.tic ();
    stage.tic ();
    const LoadedCloud in = tools::loadInput (input, params, verbose);
    const double load_s = stage.toc () / 1000.0;
    if (verbose)
      std::cerr << "load: " << load_s << " s" << std::endl;
    tools::DetectionRun det = tools::runDetection (input, in, params, options);
    nlohmann::ordered_json timings = nlohmann::ordered_json::object ();
    timings["load"] = load_s;
    for (const auto& t : det.timings.items ())
      timings[t.key ()] = t.value ();

    stage.tic ();
    tools::writeDetectionFiles (det, outdir, out);
    timings["write"] = stage.toc () / 1000.0;
    timings["total"] = total.toc () / 1000.0;
    nlohmann::ordered_json report = det.report;
    report["timings_s"] = timings;
    out.writeText (outdir + "/report.json", json::dump (report) + "\n");
    out.commit ();

    tools::printDetectionSummary ("pcl_subsym_detect", input, det);
    std::cout << "wrote " << outdir << "/report.json, labels.pcd, labels.ply"
              << (tools::isLasFile (input) ? ", labels.las" : "") << " in " << timings["total"].get<double> () << " s"
              << std::endl;
    return 0;
  });
}
