/*
 * pcl_subsym — the plumbing every command-line tool shares (not installed, not part of
 * the library): strict option parsing, the tools' error/exit-code contract, and
 * transactional output files so a failed run leaves nothing behind.
 */
#pragma once

#include <pcl_subsym/error.h>
#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/pipeline/parameters.h>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace pcl_subsym
{
namespace tools
{

/** \brief Bad usage or bad input found by a tool: printed as `error: <what>`, exit 2. */
class UsageError : public Error
{
public:
  explicit UsageError (const std::string& what) : Error (what) {}
};

/** \brief Run a tool's body under the tools' error contract:
  *  - pcl_subsym::InputError, OutputError, UsageError, json::Error, ParameterError →
  *    `error: …` on stderr, exit 2;
  *  - std::bad_alloc → `error: internal: out of memory`, exit 1;
  *  - any other exception (StageError, PreconditionError) → `error: internal: …`, exit 1;
  *  - otherwise the body's return value.
  * PCL's own console output is limited to errors unless the body raises it (-v). A file
  * size limit (ulimit -f) makes writes fail with EFBIG instead of killing the process
  * with SIGXFSZ, so it is reported like a full disk. */
int
runTool (const std::function<int ()>& body);

/** \brief The tools' command lines, parsed by CLI11 and kept strict: unknown options and
  * missing values are UsageErrors, so a typo never passes silently. Options are
  * `--name VALUE`, `--name=VALUE` or flags; short aliases like `-o` and `-v` are allowed; a
  * repeated option takes its last value. Values are kept as text and converted on request,
  * so that a bad number is reported with the option's name. */
class ArgParser
{
public:
  ArgParser (std::string tool, std::string synopsis, std::string description);
  ~ArgParser ();
  ArgParser (const ArgParser&) = delete;
  ArgParser&
  operator= (const ArgParser&) = delete;

  /** \brief Declare an option taking a value. names: "-o,--output". */
  void
  addOption (const std::string& names, const std::string& value_name, const std::string& help,
             const std::string& default_text = "");
  /** \brief Declare a flag (no value). */
  void
  addFlag (const std::string& names, const std::string& help);
  /** \brief Declare the positional arguments: name shown in the help, min and max count. */
  void
  setPositionals (const std::string& name, std::size_t min_count, std::size_t max_count);

  /** \brief Parse; returns false when --help was given (the help has been printed).
    * Throws UsageError on unknown options, missing values or wrong positional count. */
  bool
  parse (int argc, char** argv);

  bool
  has (const std::string& name) const;
  /** \brief Value of an option by its long name without dashes, or fallback. */
  std::string
  get (const std::string& name, const std::string& fallback = "") const;
  /** \brief Parsed as a number; a UsageError names the option on a bad value. */
  double
  getDouble (const std::string& name, double fallback) const;
  long long
  getInt (const std::string& name, long long fallback) const;
  const std::vector<std::string>&
  positionals () const
  {
    return positionals_;
  }

  std::string
  help () const;

private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::vector<std::string> positionals_;
};

/** \brief Output files written as one transaction.
  *
  * `path (final)` checks the target (it must not exist, or be a regular file or a symlink
  * to one), creates its temporary `stem.tmp.<pid>.ext` beside it at once (so a run that
  * cannot write fails before any work) and removes the temporaries of our earlier runs
  * that were killed before they could. `write` / `writeText` fill a temporary and make
  * sure every byte reached the disk (a full disk or a file size limit is a UsageError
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
    * \throws UsageError if it cannot be created, is a file, cannot be written, or another
    * run holds its lock ("DIR: another pcl_subsym run is writing here (pid N)") */
  void
  makeDirectory (const std::string& dir);
  /** \brief Register a final output path; returns the temporary path to write to (the
    * same one when registered before). The temporary keeps the final extension (PCL
    * picks writers by extension). marker: the directory's completion marker, renamed last.
    * \throws UsageError when the target is not a regular file or cannot be written */
  std::string
  path (const std::string& final_path, bool marker = false);
  /** \brief Fill the temporary of final_path with writer (given the temporary's path; it
    * returns false or throws on failure, as PCL's writers do), then check that the file
    * is complete (the size a PCD or PLY header announces, a PNG's end chunk) and flush it
    * to the disk. size_hint: about the bytes the file needs, to tell a full disk from a
    * writer's failure.
    * \throws UsageError("PATH: cannot write (REASON)") when the system refuses the bytes
    * (full disk, file size limit, I/O error); std::runtime_error on another failure */
  void
  write (const std::string& final_path, const std::function<bool (const std::string&)>& writer,
         std::uintmax_t size_hint = 0);
  /** \brief Fill the temporary of final_path with text (any bytes), checking every write,
    * the flush and the close. \throws UsageError as write does */
  void
  writeText (const std::string& final_path, const std::string& text);
  /** \brief A file of an earlier result that this one does not have: removed at commit
    * (with the old marker), so the directory holds one run's files. */
  void
  removeOnCommit (const std::string& final_path);
  /** \brief Move every temporary into place (the completion rule above).
    * \throws UsageError when a target became unusable; std::runtime_error when a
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

/** \brief Largest --config or --seeds file read (they are a few lines; this keeps a wrong
  * file from filling the memory). */
constexpr std::uintmax_t kMaxSmallInputBytes = 16u << 20;

/** \brief Refuse an input that is not a regular file once symlinks are followed: a FIFO
  * without a writer blocks its reader forever, /dev/zero never ends. With max_bytes > 0
  * also one larger than that (kind names what the file is for: "a configuration file").
  * A missing file passes: the reader reports it in its own words.
  * \throws InputError("PATH: not a regular file (a FIFO)"), InputError("PATH: too large
  * for KIND (…)") */
void
checkInputFile (const std::string& path, std::uintmax_t max_bytes = 0, const std::string& kind = "");

/** \brief Declare --config and --print-config on a parser. */
void
addConfigOptions (ArgParser& args);

/** \brief The parameters in force: defaults, then --config FILE on top (a regular file
  * of at most kMaxSmallInputBytes). With --print-config, prints them as JSON to stdout
  * and sets print_only. */
Parameters
readParameters (const ArgParser& args, bool& print_only);

/** \brief What every `TOOL INPUT -o OUTDIR [--config F] [-v]` tool is given. */
struct StandardRun
{
  Parameters params;
  std::string input;
  std::string outdir;
  bool verbose = false;
};

/** \brief Declare -o/--output, --config, --print-config, -v/--verbose and INPUT on args,
  * parse, and read the parameters. Returns false when the tool has nothing more to do
  * (--help or --print-config printed); throws UsageError on a missing INPUT or -o, and
  * InputError on an INPUT that is not a regular file (checkInputFile). */
bool
parseStandardRun (ArgParser& args, int argc, char** argv, StandardRun& run);

/** \brief Load the tool's input with the parameters' loading options; warns on stderr
  * (`warning: FILE: …`) about dropped non-finite points. */
LoadedCloud
loadInput (const std::string& path, const Parameters& params, bool verbose);

} // namespace tools
} // namespace pcl_subsym
