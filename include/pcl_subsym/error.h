/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The library's errors. Every failure of the library is an exception derived from
 * pcl_subsym::Error (itself a std::runtime_error, so a `catch (const std::exception&)`
 * written before this hierarchy existed still sees them all):
 *
 *  - InputError       a file that is missing, unreadable or of an unusable content;
 *  - OutputError      a file that cannot be written;
 *  - ParameterError   a parameter that is unknown, of the wrong type or out of range;
 *  - json::Error      malformed JSON, or a JSON value of the wrong shape (io/json_util.h);
 *  - StageError       a stage that failed on input it had accepted (a bug, or a case
 *                     the checks before it do not cover);
 *  - PreconditionError  a call out of order or with arguments that break the documented
 *                     contract (committing OutputFiles with a registered file never written).
 *
 * The first four are the user's to fix (the tools print `error: <what()>` and exit 2),
 * the last two are ours (the tools print `error: internal: <what()>` and exit 1).
 * PreconditionError is not a std::logic_error: its callers, the tools and the tests,
 * catch by this hierarchy, and a second base would make `catch (const std::exception&)`
 * ambiguous.
 *
 * The single exception to the rule is the classes that plug into PCL (derived from
 * pcl::PCLBase, pcl::Feature, pcl::Registration, pcl::PCLSurfaceBase, …) and the
 * building blocks written to the same compute () pattern so that they compose with them
 * (FeatureGraphExtraction, GraphMatching, SeededFeatureGraph, SeededMatching,
 * SubspaceModel's builds, AttributeTransfer, computeArcLengthSamples): they report
 * inside compute () / align () / process () through PCL's own channel (initCompute
 * false, PCL_ERROR, an empty output or a false return), because PCL pipelines test for
 * that and do not expect a throw. The Pipeline turns such a failure into a StageError.
 */
#pragma once

#include <stdexcept>
#include <string>

namespace pcl_subsym
{

/** \brief The base of every exception the library throws. */
class Error : public std::runtime_error
{
public:
  explicit Error (const std::string& what) : std::runtime_error (what) {}
};

/** \brief A problem with one file: what() is "FILE: problem". */
class FileError : public Error
{
public:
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

protected:
  /** shown: the file as what() names it. */
  FileError (const std::string& file, const std::string& problem, const std::string& shown)
    : Error (shown + ": " + problem), file_ (file), problem_ (problem)
  {}

private:
  std::string file_;
  std::string problem_;
};

/** \brief Bad input: a file that is missing, unreadable, of an unknown format, or whose
  * content no stage can work with (empty, degenerate, too small). what() is
  * "FILE: problem". */
class InputError : public FileError
{
public:
  InputError (const std::string& file, const std::string& problem) : FileError (file, problem, file) {}
};

/** \brief A file that cannot be written: its directory is missing or not writable, the
  * target is not a regular file, the disk is full, or its content cannot be stored in
  * the format (writeLas). what() is "FILE: problem"; an empty file name shows as '' so
  * that the message still says which name was refused. */
class OutputError : public FileError
{
public:
  OutputError (const std::string& file, const std::string& problem)
    : FileError (file, problem, file.empty () ? "''" : file)
  {}
};

/** \brief An unknown parameter name, a value of the wrong type, or a value out of
  * range. what() names the parameter (and the file, when read from one). */
class ParameterError : public Error
{
public:
  explicit ParameterError (const std::string& what) : Error (what) {}
};

/** \brief A stage failed internally on input it had accepted: what() names the stage
  * ("graph matching failed on the feature graph"); a PCL-style class below it may have
  * printed the detail with PCL_ERROR. */
class StageError : public Error
{
public:
  explicit StageError (const std::string& what) : Error (what) {}
};

/** \brief The library was called against its documented contract: out of order, or with
  * data that breaks an invariant the caller was to keep. */
class PreconditionError : public Error
{
public:
  explicit PreconditionError (const std::string& what) : Error (what) {}
};

} // namespace pcl_subsym
