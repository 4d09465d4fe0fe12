/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The user's clicks of the semi-supervised mode: SEEDS.txt, one clicked point a line,
 * `x y z instance`, in the input file's coordinates; `#` starts a comment. Lines with
 * the same instance tag lie on one example; the k-th point of every example corresponds
 * to the k-th point of the others.
 */
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

namespace pcl_subsym
{

/** \brief The clicked examples of a SEEDS.txt file, in the order their tags first
  * appear. Every example has the same number of points (at least 3), and there are at
  * least 2 examples. */
struct SeedExamples
{
  /** \brief The instance tag of each example, as written in the file. */
  std::vector<std::string> tags;
  /** \brief points[e][k]: the k-th clicked point of example e, file coordinates. */
  std::vector<std::vector<Eigen::Vector3d>> points;
  /** \brief lines[e][k]: the file line (1-based) that point came from. */
  std::vector<std::vector<int>> lines;
  /** \brief The file the examples were read from (for error messages). */
  std::string file;

  std::size_t
  numExamples () const
  {
    return points.size ();
  }
  std::size_t
  pointsPerExample () const
  {
    return points.empty () ? 0 : points.front ().size ();
  }
};

/** \brief Parse the text of a SEEDS.txt file.
  * \param[in] text the file's contents
  * \param[in] file the name used in error messages
  * \return the examples
  * \throws InputError ("FILE: line N: problem") on a line that is not four fields
  * `x y z instance` with finite numbers, and when the file holds fewer than 2 examples,
  * an example with fewer than 3 points, or examples with different point counts. */
SeedExamples
parseSeeds (const std::string& text, const std::string& file);

struct LoadedCloud;

/** \brief The clicks as indices of a cloud's points: each click's nearest point (the clicks
  * are in file coordinates, the cloud in its analysis frame, LoadedCloud::offset apart).
  * \param[in] check refuse a click farther than 3 mean spacings from every point (not on
  * the surface)
  * \throws InputError ("SEEDS: line N: … not on the surface") when check is set and a
  * click is off the surface; InputError when two clicks of one example snap to one point */
std::vector<std::vector<int>>
snapSeeds (const SeedExamples& seeds, const LoadedCloud& cloud, bool check);

/** \brief Read and parse a SEEDS.txt file (parseSeeds).
  * \throws InputError when the file cannot be read or does not parse. */
SeedExamples
loadSeeds (const std::string& path);

} // namespace pcl_subsym
