/*
 * pcl_subsym_transfer INPUT --from LABEL -o OUTPUT.ply [--result OUTDIR] [--field NAME]
 *                     [--neighbours K] [--combine MODE] [--max-distance S] [--config F] [-v]
 *
 * Attribute transfer (§5): the per-point colour (or another named field) of one instance
 * is copied onto every other instance of its group through the dense correspondences of
 * a detection (labels.pcd's u v w): each point of another instance takes the value of
 * the source point nearest to its own u v w. The detection is read from an earlier
 * pcl_subsym_detect OUTDIR (--result) or run here (same options as pcl_subsym_detect).
 * Writes every input row, in order: x y z, the field, and the row's instance label.
 */
#include "detection_run.h"
#include "output_rows.h"
#include "tool_common.h"

#include <pcl_subsym/apps/attribute_transfer.h>
#include <pcl_subsym/io/input_error.h>

#include <pcl/PCLPointCloud2.h>
#include <pcl/console/time.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <set>
#include <sstream>

using namespace pcl_subsym;

namespace
{

/** A source farther than this many of its own point spacings (in u v w) from a target's
  * u v w lacks the target's part: the target keeps its value. Three spacings: within the
  * source's points the nearest one is rarely more than one spacing away (i.i.d. points:
  * P(d > 2 h) = e^{-4π}), while a hole or a partial instance leaves a gap many spacings
  * wide. */
constexpr double kDefaultMaxDistanceSpacings = 3.0;

/** More neighbours only blur (and the vote costs O(K²) per target). */
constexpr long long kMaxNeighbours = 64;

/** The value of one field: how it is read into channels and written back. */
struct FieldValues
{
  std::string name;
  /** rgb / rgba: three channels r g b (0..255), written as uchar red green blue. */
  bool colour = false;
  /** The field's PCL datatype (scalars are written back in it). */
  std::uint8_t datatype = pcl::PCLPointField::FLOAT32;
  /** One row per input row. */
  Eigen::MatrixXf values;
};

/** The fields of a blob as "x y z rgb …", for messages. */
std::string
fieldList (const pcl::PCLPointCloud2& blob)
{
  std::string s;
  for (const auto& f : blob.fields)
    if (!f.name.empty () && f.name != "_")
      s += (s.empty () ? "" : " ") + f.name;
  return s.empty () ? "none" : s;
}

/** The input file's rows with all their fields (loadFileRows: the checked readers of
  * loadCloud); only PCD and PLY files have named fields. */
pcl::PCLPointCloud2
readFields (const std::string& path)
{
  std::string ext = std::filesystem::path (path).extension ().string ();
  std::transform (ext.begin (), ext.end (), ext.begin (), [] (unsigned char c) { return std::tolower (c); });
  if (ext != ".pcd" && ext != ".ply")
    throw InputError (path, "has no named fields to transfer (only PCD and PLY files carry rgb, intensity, ...)");
  return loadFileRows (path);
}

/** The field to transfer: --field, else rgb (or rgba), else intensity. */
FieldValues
readField (const pcl::PCLPointCloud2& blob, const std::string& path, const std::string& requested)
{
  std::string name = requested;
  if (name.empty ()) {
    name = blobField (blob, "rgb") ? "rgb" : blobField (blob, "rgba") ? "rgba" : "intensity";
    if (!blobField (blob, name))
      throw InputError (path,
                        "has neither rgb nor intensity; name a field with --field (fields: " + fieldList (blob) + ")");
  }
  if (name == "rgb" && !blobField (blob, "rgb") && blobField (blob, "rgba"))
    name = "rgba";
  if (name == "x" || name == "y" || name == "z")
    throw tools::UsageError ("--field " + name + ": the coordinates are not transferred");
  const pcl::PCLPointField* f = blobField (blob, name);
  if (!f)
    throw InputError (path, "has no field '" + name + "' (fields: " + fieldList (blob) + ")");
  if (f->count != 1)
    throw InputError (path, "field '" + name + "' has " + std::to_string (f->count) +
                                " values per point; only single-valued fields are transferred");
  FieldValues out;
  out.name = name;
  out.datatype = f->datatype;
  out.colour = name == "rgb" || name == "rgba";
  const std::size_t n = static_cast<std::size_t> (blob.width) * blob.height;
  out.values.resize (n, out.colour ? 3 : 1);
  for (std::size_t i = 0; i < n; ++i) {
    const double v = blobFieldValue (blob, *f, i);
    if (!out.colour) {
      out.values (i, 0) = static_cast<float> (v);
      continue;
    }
    // Packed colour: a float's bits (PCL's rgb) or a uint32 (rgba); 0x00RRGGBB.
    std::uint32_t packed = 0;
    if (f->datatype == pcl::PCLPointField::FLOAT32) {
      const float fv = static_cast<float> (v);
      std::memcpy (&packed, &fv, 4);
    }
    else
      packed = static_cast<std::uint32_t> (v);
    out.values (i, 0) = static_cast<float> ((packed >> 16) & 0xff);
    out.values (i, 1) = static_cast<float> ((packed >> 8) & 0xff);
    out.values (i, 2) = static_cast<float> (packed & 0xff);
  }
  return out;
}

/** "1, 2, 5-9" from a set of labels. */
std::string
labelRanges (const std::set<std::uint32_t>& labels)
{
  std::ostringstream s;
  for (auto it = labels.begin (); it != labels.end ();) {
    auto end = it;
    while (std::next (end) != labels.end () && *std::next (end) == *end + 1)
      ++end;
    s << (it == labels.begin () ? "" : ", ") << *it;
    if (end != it)
      s << "-" << *end;
    it = std::next (end);
  }
  return labels.empty () ? "none" : s.str ();
}

/** The source label must be an instance of a group in the labels (file: where they came
  * from, for the message). */
void
checkSourceLabel (const pcl::PointCloud<PointInstanceLabel>& labels, long long from, const std::string& file)
{
  std::set<std::uint32_t> present, grouped;
  for (const auto& p : labels)
    if (p.label != 0) {
      present.insert (p.label);
      if (p.group >= 0)
        grouped.insert (p.label);
    }
  if (from == 0)
    throw InputError (file, "--from 0: label 0 marks points in no instance; give an instance label (present: " +
                                labelRanges (present) + ")");
  if (!present.count (static_cast<std::uint32_t> (from)))
    throw InputError (file, "--from " + std::to_string (from) +
                                ": no instance has this label (present: " + labelRanges (present) + ")");
  if (!grouped.count (static_cast<std::uint32_t> (from)))
    throw InputError (file, "--from " + std::to_string (from) + ": the instance belongs to no group");
}

/** Mean point spacing of the source instance in u v w (computeScale), the unit of the
  * maximum distance; fallback when the source has too few points to measure. */
double
sourceSpacing (const pcl::PointCloud<PointInstanceLabel>& labels, std::uint32_t from, double fallback)
{
  pcl::PointCloud<pcl::PointNormal> uvw;
  for (const auto& p : labels)
    if (p.label == from && std::isfinite (p.u) && std::isfinite (p.v) && std::isfinite (p.w)) {
      pcl::PointNormal q;
      q.x = p.u;
      q.y = p.v;
      q.z = p.w;
      uvw.push_back (q);
    }
  if (uvw.size () < 32)
    return fallback;
  const double h = computeScale (uvw).spacing;
  return std::isfinite (h) && h > 0.0 ? h : fallback;
}

/** The output rows: the input's x y z (in its precision), the transferred field, the
  * instance label. */
pcl::PCLPointCloud2
outputBlob (const pcl::PCLPointCloud2& input, const FieldValues& field, const Eigen::MatrixXf& values,
            const pcl::PointCloud<PointInstanceLabel>& labels)
{
  const std::size_t n = static_cast<std::size_t> (input.width) * input.height;
  const pcl::PCLPointField* xf = blobField (input, "x");
  const pcl::PCLPointField* yf = blobField (input, "y");
  const pcl::PCLPointField* zf = blobField (input, "z");
  const std::uint8_t coord_type =
      xf->datatype == pcl::PCLPointField::FLOAT64 ? pcl::PCLPointField::FLOAT64 : pcl::PCLPointField::FLOAT32;
  pcl::PCLPointCloud2 out;
  for (const char* name : {"x", "y", "z"})
    tools::addField (out, name, coord_type);
  const std::string value_name = field.colour ? "rgb" : field.name;
  const std::uint8_t value_type =
      field.colour ? static_cast<std::uint8_t> (pcl::PCLPointField::FLOAT32) : field.datatype;
  tools::addField (out, value_name, value_type);
  const bool with_label = field.name != "label";
  if (with_label)
    tools::addField (out, "label", pcl::PCLPointField::UINT32);
  tools::appendRows (out, n);
  const std::uint32_t value_offset = blobField (out, value_name)->offset;
  for (std::size_t i = 0; i < n; ++i) {
    tools::setRowPosition (out, i,
                           Eigen::Vector3d (blobFieldValue (input, *xf, i), blobFieldValue (input, *yf, i),
                                            blobFieldValue (input, *zf, i)));
    if (field.colour) {
      // PCL's rgb: the bits of 0x00RRGGBB in a float field, not a number.
      std::uint32_t packed = 0;
      for (int c = 0; c < 3; ++c) {
        const float v = values (i, c);
        const auto byte = static_cast<std::uint32_t> (std::isfinite (v) ? std::clamp (std::lround (v), 0L, 255L) : 0L);
        packed |= byte << (8 * (2 - c));
      }
      std::memcpy (out.data.data () + i * out.point_step + value_offset, &packed, 4);
    }
    else
      tools::setRowValue (out, value_name, i, values (i, 0));
    if (with_label)
      tools::setRowValue (out, "label", i, labels[i].label);
  }
  return out;
}

} // namespace

int
main (int argc, char** argv)
{
  return tools::runTool ([&] {
    tools::ArgParser args (
        "pcl_subsym_transfer",
        "INPUT --from LABEL -o OUTPUT.ply [--result OUTDIR] [--field NAME] [--neighbours K] [--combine MODE]\n"
        "       [--max-distance S] [--config F] [--seeds SEEDS.txt] [--poisson] [-v]",
        "Copy a per-point field (colour, intensity, a class id, ...) of one instance onto every other\n"
        "instance of its symmetry group through the dense correspondences (paper section 5). Each point\n"
        "of another instance of the group takes the value of the source point nearest to its own u v w\n"
        "(the point of the reference instance it corresponds to), or the inverse-distance weighted mean\n"
        "of the K nearest (class ids: their weighted vote, so no class is made up). A point with\n"
        "no source point within --max-distance (a part the source lacks) keeps its value; so do all\n"
        "points outside the group. The detection is read from an earlier pcl_subsym_detect OUTDIR\n"
        "(--result), or run here with the options of pcl_subsym_detect (--config, --seeds, --poisson).\n"
        "INPUT is a PCD or PLY file; OUTPUT (.ply, or .pcd) has every input row in order: x y z (in\n"
        "the input's precision), the field (rgb as uchar red green blue in a PLY; a scalar in its own\n"
        "type and name) and label (the row's instance label, 0 for none).");
    args.addOption ("--from", "LABEL", "instance label (labels.pcd / report.json) whose values are copied");
    args.addOption ("--field", "NAME", "field to transfer: rgb, rgba, intensity or any single-valued field",
                    "rgb if present, else intensity");
    args.addOption ("--neighbours", "K", "source points per target (1..64): 1 = the nearest, K > 1 = see --combine",
                    "1");
    args.addOption ("--combine", "MODE",
                    "how K > 1 neighbours combine: mean (inverse-distance weighted) or vote (weighted majority, "
                    "for class ids)",
                    "auto: vote for integer fields other than intensity, else mean");
    args.addOption ("--max-distance", "S",
                    "targets farther than S source point spacings (in u v w) from every source point keep their value; "
                    "0 = no limit",
                    "3");
    tools::RunLine run;
    if (!tools::parseApplicationRun (args, argc, argv, "OUTPUT.ply", "output cloud (.ply binary, or .pcd)", run))
      return 0;
    const Parameters& params = run.params;
    const std::string& input = run.input;
    const std::string& output = run.output;
    const bool verbose = run.verbose;
    if (!args.has ("from"))
      throw tools::UsageError ("missing --from LABEL (the instance whose values are copied)");
    const long long from = args.getInt ("from", 0);
    if (from < 0 || from > static_cast<long long> (UINT32_MAX))
      throw tools::UsageError ("option '--from': " + std::to_string (from) + " is not an instance label (1 or more)");
    const long long neighbours = args.getInt ("neighbours", 1);
    if (neighbours < 1 || neighbours > kMaxNeighbours)
      throw tools::UsageError ("option '--neighbours': " + std::to_string (neighbours) + " must be in 1.." +
                               std::to_string (kMaxNeighbours));
    const std::string combine = args.get ("combine", "auto");
    if (combine != "auto" && combine != "mean" && combine != "vote")
      throw tools::UsageError ("option '--combine': '" + combine + "' is not auto, mean or vote");
    const double max_spacings = args.getDouble ("max-distance", kDefaultMaxDistanceSpacings);
    if (!(max_spacings >= 0.0) || !std::isfinite (max_spacings))
      throw tools::UsageError ("option '--max-distance': must be a number of spacings >= 0 (0 = no limit)");
    OutputFiles out;
    out.path (output); // fails now, before the work, when OUTPUT cannot be written

    pcl::console::TicToc total, stage;
    total.tic ();
    stage.tic ();
    tools::ApplicationInput app = tools::loadApplicationInput (input, params, args, verbose);
    const LoadedCloud& in = app.input;
    const pcl::PCLPointCloud2 blob = readFields (input);
    FieldValues field = readField (blob, input, args.get ("field"));
    if (verbose)
      std::cerr << "load: field '" << field.name << "', " << stage.toc () / 1000.0 << " s" << std::endl;
    pcl::PointCloud<PointInstanceLabel>::Ptr labels (new pcl::PointCloud<PointInstanceLabel> (std::move (app.rows)));
    const std::string labels_file = args.has ("result") ? args.get ("result") + "/labels.pcd" : input;
    if (labels->size () != static_cast<std::size_t> (field.values.rows ()))
      throw InputError (labels_file, "has " + std::to_string (labels->size ()) + " rows but " + input + " has " +
                                         std::to_string (field.values.rows ()));
    checkSourceLabel (*labels, from, labels_file);

    stage.tic ();
    const auto source = static_cast<std::uint32_t> (from);
    const double spacing = sourceSpacing (*labels, source, in.scale.spacing);
    AttributeTransfer transfer;
    transfer.setLabels (labels);
    transfer.setSourceLabel (source);
    transfer.setNeighbours (static_cast<int> (neighbours));
    transfer.setMaxDistance (max_spacings * spacing);
    const bool floating =
        field.datatype == pcl::PCLPointField::FLOAT32 || field.datatype == pcl::PCLPointField::FLOAT64;
    transfer.setAverage (combine == "auto" ? field.colour || floating || field.name == "intensity" : combine == "mean");
    transfer.setNumberOfThreads (params.general.threads);
    Eigen::MatrixXf values;
    if (!transfer.transfer (field.values, values))
      throw std::runtime_error ("AttributeTransfer::transfer failed on checked input");
    const AttributeTransferResult& r = transfer.getResult ();
    const double transfer_s = stage.toc () / 1000.0;
    if (verbose)
      std::cerr << "transfer: " << r.source_points << " source points (spacing " << spacing
                << " in u v w, max distance " << transfer.getMaxDistance () << "), " << r.target_points
                << " target points, k = " << neighbours
                << (neighbours > 1 ? (transfer.getAverage () ? " (mean)" : " (vote)") : "") << ", " << transfer_s
                << " s" << std::endl;

    const pcl::PCLPointCloud2 result = outputBlob (blob, field, values, *labels);
    out.write (
        output, [&result] (const std::string& tmp) { return tools::saveRows (result, tmp); },
        result.data.size () + 65536);
    out.commit ();
    std::cout << "pcl_subsym_transfer: " << input << ": " << field.name << " of label " << source << " (group "
              << r.group << ", " << r.source_points << " points) onto " << r.changed << " points of "
              << r.target_instances << " instances";
    if (r.beyond_max_distance)
      std::cout << "; " << r.beyond_max_distance << " points farther than " << max_spacings
                << " spacings from the source kept their value";
    std::cout << "\nwrote " << output << " in " << total.toc () / 1000.0 << " s" << std::endl;
    return 0;
  });
}
