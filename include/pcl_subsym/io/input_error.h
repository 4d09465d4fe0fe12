/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 */
#pragma once

#include <stdexcept>
#include <string>

namespace pcl_subsym
{

/** \brief Bad input: a file that is missing, unreadable, of an unknown format, or whose
  * content no stage can work with (empty, degenerate, too small).
  *
  * what() is "FILE: problem", so the tools print it as `error: FILE: problem` and exit
  * with code 2 (the tools' error contract). Library functions that read files throw it; classes used in a
  * PCL pipeline report with PCL_ERROR instead, as PCL does.
  */
class InputError : public std::runtime_error
{
public:
  InputError (const std::string& file, const std::string& problem)
    : std::runtime_error (file + ": " + problem), file_ (file), problem_ (problem)
  {}

  /** \brief The file the problem is in. */
  const std::string&
  file () const
  {
    return file_;
  }
  /** \brief The problem alone, without the file name. */
  const std::string&
  problem () const
  {
    return problem_;
  }

private:
  std::string file_;
  std::string problem_;
};

} // namespace pcl_subsym
