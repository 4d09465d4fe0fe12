/*
 * pcl_subsym — the plumbing every command-line tool shares (not installed, not part of
 * the library): strict option parsing, the error/exit-code contract of SPEC.md, and
 * transactional output files so a failed run leaves nothing behind.
 */
#pragma once

#include <pcl_subsym/io/cloud_io.h>
#include <pcl_subsym/pipeline/parameters.h>

#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace pcl_subsym
{
namespace tools
{

/** \brief Bad usage or bad input found by a tool: printed as `error: <what>`, exit 2. */
class UsageError : public std::runtime_error
{
public:
  explicit UsageError (const std::string& what) : std::runtime_error (what) {}
};

/** \brief Run a tool's body under the contract of SPEC.md:
  *  - pcl_subsym::InputError, UsageError, json::Error, ParameterError → `error: …` on
  *    stderr, exit 2;
  *  - any other std::exception → `error: internal: …`, exit 1;
  *  - otherwise the body's return value.
  * PCL's own console output is limited to errors unless the body raises it (-v). */
int
runTool (const std::function<int ()>& body);

/** \brief A small strict command-line parser: unknown options and missing values are
  * UsageErrors, so a typo never passes silently. Options are `--name VALUE`,
  * `--name=VALUE` or flags; short aliases like `-o` and `-v` are allowed. */
class ArgParser
{
public:
  ArgParser (std::string tool, std::string synopsis, std::string description);

  /** \brief Declare an option taking a value. names: "-o,--output". */
  void addOption (const std::string& names, const std::string& value_name, const std::string& help,
                  const std::string& default_text = "");
  /** \brief Declare a flag (no value). */
  void addFlag (const std::string& names, const std::string& help);
  /** \brief Declare the positional arguments: name shown in the help, min and max count. */
  void setPositionals (const std::string& name, std::size_t min_count, std::size_t max_count);

  /** \brief Parse; returns false when --help was given (the help has been printed).
    * Throws UsageError on unknown options, missing values or wrong positional count. */
  bool parse (int argc, char** argv);

  bool has (const std::string& name) const;
  /** \brief Value of an option by its long name without dashes, or fallback. */
  std::string get (const std::string& name, const std::string& fallback = "") const;
  /** \brief Parsed as a number; a UsageError names the option on a bad value. */
  double getDouble (const std::string& name, double fallback) const;
  long long getInt (const std::string& name, long long fallback) const;
  const std::vector<std::string>& positionals () const { return positionals_; }

  std::string help () const;

private:
  struct Spec
  {
    std::vector<std::string> names;
    std::string key, value_name, help, default_text;
    bool flag = false;
  };
  const Spec* lookup (const std::string& arg) const;

  std::string tool_, synopsis_, description_, positional_name_;
  std::size_t min_pos_ = 0, max_pos_ = 0;
  std::vector<Spec> specs_;
  std::map<std::string, std::string> values_;
  std::vector<std::string> positionals_;
};

/** \brief Output files written transactionally.
  *
  * `path (final)` gives a temporary name beside the final one to write to; `commit ()`
  * renames every temporary to its final name. If the object dies without commit (an
  * error was thrown), the temporaries are deleted, and so is an output directory that
  * `makeDirectory` created and that is left empty: a failed run leaves no partial output.
  */
class OutputFiles
{
public:
  OutputFiles () = default;
  OutputFiles (const OutputFiles&) = delete;
  OutputFiles& operator= (const OutputFiles&) = delete;
  ~OutputFiles ();

  /** \brief Create the directory (and parents) if missing; UsageError if it cannot be
    * created or is a file. */
  void makeDirectory (const std::string& dir);
  /** \brief Register a final output path; returns the temporary path to write to.
    * The temporary keeps the final extension (PCL picks writers by extension). */
  std::string path (const std::string& final_path);
  /** \brief Rename all temporaries to their final names. */
  void commit ();

private:
  std::vector<std::pair<std::string, std::string>> files_; // (temporary, final)
  std::vector<std::string> created_dirs_;
  bool committed_ = false;
};

/** \brief Declare --config and --print-config on a parser. */
void
addConfigOptions (ArgParser& args);

/** \brief The parameters in force: defaults, then --config FILE on top. With
  * --print-config, prints them as JSON to stdout and sets print_only. */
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
  * (--help or --print-config printed); throws UsageError on a missing INPUT or -o. */
bool
parseStandardRun (ArgParser& args, int argc, char** argv, StandardRun& run);

/** \brief Load the tool's input with the parameters' loading options; warns on stderr
  * (`warning: FILE: …`) about dropped non-finite points. */
LoadedCloud
loadInput (const std::string& path, const Parameters& params, bool verbose);

/** \brief Write text to a file, throwing std::runtime_error on failure. */
void
writeTextFile (const std::string& path, const std::string& text);

} // namespace tools
} // namespace pcl_subsym
