/*
 * pcl_subsym_complete INPUT -o OUTPUT(.pcd|.ply) [--result OUTDIR] [--config F] [-v]
 *
 * Shape completion (§5): every partial instance is projected onto its group's dense
 * subspace model from the part that is there, and the points of the fitted shape that
 * have no input point near them are added. OUTPUT holds INPUT's rows first, unchanged
 * and in order, with every field, then the added points (x y z, the model's normal where
 * INPUT has normals, `added` = 1 and `label` = the instance's; other fields 0).
 */
#include "detection_run.h"
#include "output_rows.h"
#include "tool_common.h"

#include <pcl_subsym/apps/shape_completion.h>

#include <pcl/console/time.h>

#include <algorithm>
#include <iostream>

using namespace pcl_subsym;

int
main (int argc, char** argv)
{
  return tools::runTool ([&] {
    tools::ArgParser args (
        "pcl_subsym_complete", "INPUT -o OUTPUT(.pcd|.ply) [--result OUTDIR] [--config F] [-v]",
        "Shape completion: every partial instance (its model shape, mapped from the group's reference, misses at\n"
        "least complete.min_missing_fraction of its points: no input point within complete.hole_spacing mean\n"
        "spacings) is projected onto the group's dense subspace model from the points it has, and the fitted\n"
        "shape's points where the input has none are added. OUTPUT: INPUT's rows first, unchanged, in order,\n"
        "every field kept, then the added points, with the fields 'added' (1 for added points, 0 for input\n"
        "rows) and 'completed_label' (the instance an added point completes, 0 for input rows); added points\n"
        "carry the model's normal where INPUT has normals, 0 in the other fields.\n"
        "Without --result the detection runs first (with --seeds / --poisson as pcl_subsym_detect).");
    tools::RunLine run;
    if (!tools::parseApplicationRun (args, argc, argv, "OUTPUT", "completed cloud, .pcd or .ply (required)", run))
      return 0;
    const Parameters& params = run.params;
    const std::string& input = run.input;
    const std::string& output = run.output;
    const bool verbose = run.verbose;

    OutputFiles out;
    out.path (output); // fails now, before the work, when OUTPUT cannot be written

    pcl::console::TicToc total, stage;
    total.tic ();
    tools::ApplicationInput app = tools::loadApplicationInput (input, params, args, verbose);
    const LoadedCloud& in = app.input;
    stage.tic ();
    ShapeCompletion<pcl::PointNormal> completion;
    completion.setInputCloud (in.cloud);
    completion.setLabels (app.labels);
    completion.setReferenceLabels (app.references);
    completion.setHoleDistance (params.complete.hole_spacing * in.scale.spacing);
    completion.setMinMissingFraction (params.complete.min_missing_fraction);
    InstanceMapOptions map_options;
    map_options.grid_resolution = params.complete.map_grid_cells;
    completion.setMapOptions (map_options);
    completion.setNumberOfThreads (static_cast<unsigned int> (std::max (0, params.general.threads)));
    pcl::PointCloud<pcl::PointNormal> completed;
    completion.process (completed);
    if (completed.size () < in.cloud->size ())
      throw std::runtime_error ("the completion failed");
    const double complete_s = stage.toc () / 1000.0;
    const std::size_t added = completed.size () - in.cloud->size ();
    const auto& added_labels = completion.getAddedLabels ();

    pcl::PCLPointCloud2 rows = loadFileRows (input);
    const std::size_t num_rows = static_cast<std::size_t> (rows.width) * rows.height;
    if (num_rows != in.num_input_points)
      throw std::runtime_error ("the file's rows changed while reading");
    tools::addField (rows, "added", pcl::PCLPointField::UINT8);
    tools::addField (rows, "completed_label", pcl::PCLPointField::UINT32);
    tools::appendRows (rows, added);
    const bool normals = blobField (rows, "normal_x") != nullptr;
    for (std::size_t k = 0; k < added; ++k) {
      const pcl::PointNormal& p = completed[in.cloud->size () + k];
      const std::size_t row = num_rows + k;
      tools::setRowPosition (rows, row, p.getVector3fMap ().cast<double> () + in.offset);
      if (normals) {
        tools::setRowValue (rows, "normal_x", row, p.normal_x);
        tools::setRowValue (rows, "normal_y", row, p.normal_y);
        tools::setRowValue (rows, "normal_z", row, p.normal_z);
      }
      tools::setRowValue (rows, "added", row, 1.0);
      tools::setRowValue (rows, "completed_label", row, added_labels[k]);
    }
    tools::writeRows (out, output, rows);
    out.commit ();

    const CompletionStatistics& s = completion.getStatistics ();
    std::cout << "pcl_subsym_complete: " << input << ": " << in.num_input_points << " points, " << s.instances
              << " instances in " << s.groups << " groups with a model, " << s.completed << " completed, "
              << s.points_added << " points added";
    if (s.failed)
      std::cout << ", " << s.failed << " partial fits rejected";
    std::cout << "\n";
    for (const auto& i : s.per_instance)
      std::cout << "  instance " << i.label << ": " << 100.0 * i.missing_fraction << " % of its model missing, fit RMS "
                << i.fit_rms << ", Mahalanobis " << i.mahalanobis << ", " << i.added << " points added\n";
    if (s.per_instance.empty ())
      std::cout << "no partial instance: nothing added\n";
    std::cout << "detection " << app.detect_s << " s, completion " << complete_s << " s; wrote " << output << " in "
              << total.toc () / 1000.0 << " s" << std::endl;
    return 0;
  });
}
