/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * The one way the library and the tools write files: as a transaction (OutputFiles), so
 * that a failed or killed run leaves no partial output and the previous result as it
 * was. Only the standard library is included here.
 */
#pragma once

#include <pcl_subsym/error.h>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <sys/types.h>

namespace pcl_subsym
{

/** \brief Output files written as one transaction.
  *
  * `path (final)` checks the target (it must not exist, or be a regular file or a symlink
  * to one), creates its temporary `stem.tmp.<pid>.ext` beside it at once (so a run that
  * cannot write fails before any work) and removes the temporaries of our earlier runs
  * that were killed before they could. `write` / `writeText` fill a temporary and make
  * sure every byte reached the disk (a full disk or a file size limit is an OutputError
  * `PATH: cannot write (No space left on device)`, even where PCL's writers do not report
  * it). `commit ()` renames the temporaries to their final names. If the object dies
  * without commit (an error was thrown), the temporaries are deleted, and so is an output
  * directory that `makeDirectory` created and that is left empty: a failed run leaves no
  * partial output and the previous result as it was.
  *
  * The completion rule of an output directory: a marker file (`path (final, true)`;
  * report.json of pcl_subsym_detect, graph.json of pcl_subsym_features) is present if and
  * only if the result is complete and every other file beside it comes from the same run.
  * commit removes the old marker first, then moves the data files into place, and the
  * new marker last; a run killed in between leaves no marker (an incomplete result),
  * never an old marker beside new data or a new marker beside old data.
  *
  * `makeDirectory` also locks the directory (flock on OUTDIR/.pcl_subsym.lock, held until
  * the object dies): a second run into the same directory fails at once instead of
  * mixing its files with the first one's.
  */
class OutputFiles
{
public:
  OutputFiles () = default;
  OutputFiles (const OutputFiles&) = delete;
  OutputFiles&
  operator= (const OutputFiles&) = delete;
  ~OutputFiles ();

  /** \brief Create the directory (and parents) if missing and lock it.
    * \throws OutputError if it cannot be created, is a file, cannot be written, or another
    * run holds its lock ("DIR: another pcl_subsym run is writing here (pid N)") */
  void
  makeDirectory (const std::string& dir);
  /** \brief Register a final output path; returns the temporary path to write to (the
    * same one when registered before). The temporary keeps the final extension (PCL
    * picks writers by extension). marker: the directory's completion marker, renamed last.
    * \throws OutputError when the target is not a regular file or cannot be written */
  std::string
  path (const std::string& final_path, bool marker = false);
  /** \brief Fill the temporary of final_path with writer (given the temporary's path; it
    * returns false or throws on failure, as PCL's writers do), then check that the file
    * is complete (the size a PCD or PLY header announces, a PNG's end chunk) and flush it
    * to the disk. size_hint: about the bytes the file needs, to tell a full disk from a
    * writer's failure. A pcl_subsym::Error the writer throws passes through as it is.
    * \throws OutputError("PATH: cannot write (REASON)") when the system refuses the bytes
    * (full disk, file size limit, I/O error); StageError on another failure of the
    * writer */
  void
  write (const std::string& final_path, const std::function<bool (const std::string&)>& writer,
         std::uintmax_t size_hint = 0);
  /** \brief Fill the temporary of final_path with text (any bytes), checking every write,
    * the flush and the close. \throws OutputError as write does */
  void
  writeText (const std::string& final_path, const std::string& text);
  /** \brief Take a file the caller has written itself at written_path (with
    * appendToFile, in a folder beside final_path on the same file system) into the
    * transaction: flushed to the disk now, moved to final_path at commit with the data
    * files, deleted if the object dies without commit. For files built by many appends,
    * more than can be held open at once (pcl_subsym_tile's tiles). final_path must not be
    * registered yet.
    * \throws OutputError("PATH: cannot write (REASON)") when the flush fails */
  void
  adopt (const std::string& written_path, const std::string& final_path);
  /** \brief A file of an earlier result that this one does not have: removed at commit
    * (with the old marker), so the directory holds one run's files. */
  void
  removeOnCommit (const std::string& final_path);
  /** \brief Move every temporary into place (the completion rule above).
    * \throws OutputError when a target became unusable; PreconditionError when a
    * registered file was never written */
  void
  commit ();

private:
  struct File
  {
    std::string tmp, final;
    bool marker = false;
    bool written = false;
  };
  File&
  file (const std::string& final_path);
  void
  lockDirectory (const std::string& dir);
  void
  removeStaleTemporaries (const std::string& dir, const std::string& stem, const std::string& ext) const;

  std::vector<File> files_;
  std::vector<std::string> removed_;
  std::vector<std::string> created_dirs_;
  std::string lock_dir_, lock_path_;
  int lock_fd_ = -1;
  bool committed_ = false;
};

/** \brief Append size bytes to the file at path (created if missing), every write and the
  * close checked; opened and closed on each call, so that any number of files can be
  * grown in turn. \throws OutputError("PATH: cannot write (REASON)") */
void
appendToFile (const std::string& path, const char* data, std::size_t size);

/** \brief What a file that is not a regular one is, for messages: "a directory", "a
  * FIFO", "a character device", "a block device", "a socket" or "a special file".
  * \param[in] mode st_mode of stat () */
std::string
fileKind (mode_t mode);

} // namespace pcl_subsym
