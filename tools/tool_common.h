/*
 * pcl_subsym — the plumbing every command-line tool shares (not installed, not part of
 * the library): strict option parsing, the tools' error/exit-code contract, and reading
 * the inputs and parameters a command line names. The tools write their files through
 * the library's OutputFiles (io/output_files.h).
 */
#pragma once

#include <pcl_subsym/error.h>
#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/io/output_files.h>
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

/** \brief What a run's command line gives a tool: the parameters in force, INPUT, the -o
  * value (an OUTDIR, or an output file) and -v. */
struct RunLine
{
  Parameters params;
  std::string input;
  std::string output;
  bool verbose = false;
};

/** \brief What every run's command line has: -o/--output (output_value, output_help),
  * the tool's own options (add_options, may be empty), --config, --print-config,
  * -v/--verbose (verbose_help) and INPUT. Parses, reads the parameters, and fills
  * params, input, output and verbose. Returns false when the tool has nothing more to do
  * (--help or --print-config printed); throws UsageError on a missing INPUT, or with
  * missing_output on a missing -o. */
bool
parseRunLine (ArgParser& args, int argc, char** argv, const std::string& output_value, const std::string& output_help,
              const std::function<void ()>& add_options, const std::string& verbose_help,
              const std::string& missing_output, RunLine& line);

/** \brief The command line of every `TOOL INPUT -o OUTDIR [--config F] [-v]` tool (output:
  * OUTDIR): declare -o/--output, --config, --print-config, -v/--verbose and INPUT on args,
  * parse, and read the parameters. Returns false when the tool has nothing more to do
  * (--help or --print-config printed); throws UsageError on a missing INPUT or -o, and
  * InputError on an INPUT that is not a regular file (checkInputFile). */
bool
parseStandardRun (ArgParser& args, int argc, char** argv, RunLine& run);

/** \brief Load the tool's input with the parameters' loading options; warns on stderr
  * (`warning: FILE: …`) about dropped non-finite points. */
LoadedCloud
loadInput (const std::string& path, const Parameters& params, bool verbose);

} // namespace tools
} // namespace pcl_subsym
