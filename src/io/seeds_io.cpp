/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 */
#include <pcl_subsym/search/kdtree.h>
#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/seeds_io.h>
#include <pcl_subsym/io/cloud_io.h>

#include <pcl/kdtree/kdtree_flann.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>

namespace pcl_subsym
{

namespace
{

/** A finite number filling the whole token, or false. */
bool
parseNumber (const std::string& token, double& value)
{
  if (token.empty ())
    return false;
  char* end = nullptr;
  errno = 0;
  value = std::strtod (token.c_str (), &end);
  return errno == 0 && end == token.c_str () + token.size () && std::isfinite (value);
}

} // namespace

SeedExamples
parseSeeds (const std::string& text, const std::string& file)
{
  SeedExamples seeds;
  seeds.file = file;
  std::map<std::string, std::size_t> example_of;
  std::istringstream in (text);
  std::string line;
  int number = 0;
  while (std::getline (in, line)) {
    ++number;
    const std::size_t hash = line.find ('#');
    if (hash != std::string::npos)
      line.erase (hash);
    std::istringstream fields (line);
    std::vector<std::string> tokens;
    for (std::string t; fields >> t;)
      tokens.push_back (t);
    if (tokens.empty ())
      continue;
    const std::string where = "line " + std::to_string (number) + ": ";
    if (tokens.size () != 4)
      throw InputError (file, where + "expected 4 fields 'x y z instance', found " + std::to_string (tokens.size ()));
    Eigen::Vector3d p;
    for (int c = 0; c < 3; ++c)
      if (!parseNumber (tokens[c], p[c]))
        throw InputError (file,
                          where + "field " + std::to_string (c + 1) + " ('" + tokens[c] + "') is not a finite number");
    const auto found = example_of.emplace (tokens[3], seeds.points.size ());
    if (found.second) {
      seeds.tags.push_back (tokens[3]);
      seeds.points.emplace_back ();
      seeds.lines.emplace_back ();
    }
    seeds.points[found.first->second].push_back (p);
    seeds.lines[found.first->second].push_back (number);
  }
  if (seeds.points.size () < 2)
    throw InputError (file, "needs at least 2 examples (distinct instance tags), found " +
                                std::to_string (seeds.points.size ()));
  for (std::size_t e = 0; e < seeds.points.size (); ++e) {
    if (seeds.points[e].size () < 3)
      throw InputError (file, "example '" + seeds.tags[e] + "' has " + std::to_string (seeds.points[e].size ()) +
                                  " points; every example needs at least 3");
    if (seeds.points[e].size () != seeds.points[0].size ())
      throw InputError (file, "examples have different point counts: '" + seeds.tags[0] + "' has " +
                                  std::to_string (seeds.points[0].size ()) + ", '" + seeds.tags[e] + "' has " +
                                  std::to_string (seeds.points[e].size ()) +
                                  " (the k-th points of all examples correspond)");
  }
  return seeds;
}

SeedExamples
loadSeeds (const std::string& path)
{
  std::ifstream in (path, std::ios::binary);
  if (!in)
    throw InputError (path, "cannot open the seeds file");
  std::ostringstream text;
  text << in.rdbuf ();
  if (in.bad ())
    throw InputError (path, "cannot read the seeds file");
  return parseSeeds (text.str (), path);
}

namespace
{
/** A click farther than this many mean spacings from every input point is an error. */
constexpr double kMaxClickDistanceSpacings = 3.0;
} // namespace

////////////////////////////////////////////////////////////////////////////////////////
std::vector<std::vector<int>>
snapSeeds (const SeedExamples& seeds, const LoadedCloud& in, bool check)
{
  pcl_subsym::KdTree<pcl::PointNormal> tree;
  tree.setInputCloud (in.cloud);
  std::vector<std::vector<int>> clicks (seeds.numExamples ());
  pcl::Indices nn (1);
  std::vector<float> d2 (1);
  for (std::size_t e = 0; e < seeds.numExamples (); ++e)
    for (std::size_t k = 0; k < seeds.pointsPerExample (); ++k) {
      const Eigen::Vector3d p = seeds.points[e][k] - in.offset;
      pcl::PointNormal q;
      q.x = static_cast<float> (p.x ());
      q.y = static_cast<float> (p.y ());
      q.z = static_cast<float> (p.z ());
      tree.nearestKSearch (q, 1, nn, d2);
      const double d = std::sqrt (static_cast<double> (d2[0]));
      if (check && d > kMaxClickDistanceSpacings * in.scale.spacing) {
        std::ostringstream msg;
        msg << "line " << seeds.lines[e][k] << ": the point (" << seeds.points[e][k].transpose () << ") is " << d
            << " from the nearest input point, more than " << kMaxClickDistanceSpacings << " mean spacings ("
            << kMaxClickDistanceSpacings * in.scale.spacing << "): not on the surface";
        throw InputError (seeds.file, msg.str ());
      }
      clicks[e].push_back (nn[0]);
    }
  for (std::size_t e = 0; e < clicks.size (); ++e)
    for (std::size_t a = 0; a < clicks[e].size (); ++a)
      for (std::size_t b = 0; b < a; ++b)
        if (clicks[e][a] == clicks[e][b])
          throw InputError (seeds.file, "lines " + std::to_string (seeds.lines[e][b]) + " and " +
                                            std::to_string (seeds.lines[e][a]) +
                                            " click the same point of the cloud (example '" + seeds.tags[e] + "')");
  return clicks;
}

} // namespace pcl_subsym
