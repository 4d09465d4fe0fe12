#include "tool_common.h"

#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/json_util.h>
#include <pcl_subsym/pipeline/parameters.h>

#include <pcl/console/print.h>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <map>
#include <sstream>

#include <sys/stat.h>

namespace pcl_subsym
{
namespace tools
{

namespace
{
/** The user's mistakes (bad usage, input, output or parameters, a malformed JSON file), as
  * opposed to failures of ours (StageError, PreconditionError and whatever else is left). */
bool
isUserError (const std::exception& e)
{
  return dynamic_cast<const FileError*> (&e) || dynamic_cast<const UsageError*> (&e) ||
         dynamic_cast<const ParameterError*> (&e) || dynamic_cast<const json::Error*> (&e);
}
} // namespace

int
runTool (const std::function<int ()>& body)
{
  // PCL prints its own errors (e.g. a reader's complaint) besides ours; keep one line.
  pcl::console::setVerbosityLevel (pcl::console::L_ALWAYS);
  std::signal (SIGXFSZ, SIG_IGN);
  try {
    return body ();
  }
  catch (const std::bad_alloc&) {
    std::cerr << "error: internal: out of memory" << std::endl;
    return 1;
  }
  catch (const std::exception& e) {
    const bool user = isUserError (e);
    std::cerr << (user ? "error: " : "error: internal: ") << e.what () << std::endl;
    return user ? 2 : 1;
  }
  catch (...) {
    std::cerr << "error: internal: unknown exception" << std::endl;
    return 1;
  }
}

// ------------------------------------------------------------------ ArgParser

namespace
{
/** CLI11's help, opened by our usage line ("usage: TOOL SYNOPSIS", the synopsis as written
  * by the tool, which says more than CLI11's generated "[OPTIONS] INPUT") and then the
  * description. */
class UsageFormatter : public CLI::Formatter
{
public:
  UsageFormatter (const std::string& tool, const std::string& synopsis, const std::string& description)
    : head_ ("usage: " + tool + " " + synopsis + "\n\n" + description + "\n")
  {}
  std::string
  make_description (const CLI::App*) const override
  {
    return "";
  }
  std::string
  make_usage (const CLI::App*, std::string) const override
  {
    return head_;
  }

private:
  std::string head_;
};

std::string
keyOf (const std::string& names)
{
  std::vector<std::string> parts;
  std::stringstream ss (names);
  std::string item;
  while (std::getline (ss, item, ','))
    parts.push_back (item);
  for (const auto& n : parts)
    if (n.rfind ("--", 0) == 0)
      return n.substr (2);
  return parts.front ().substr (1);
}
} // namespace

struct ArgParser::Impl
{
  CLI::App app;
  std::string tool, synopsis, positional_name;
  std::size_t min_pos = 0, max_pos = 0;
  std::map<std::string, CLI::Option*> options;
  std::map<std::string, std::string> values;
  std::vector<std::string> positionals;

  Impl (const std::string& t, const std::string& s, const std::string& description)
    : app ("", t), tool (t), synopsis (s)
  {
    app.formatter (std::make_shared<UsageFormatter> (t, s, description));
    app.get_formatter ()->column_width (28);
    app.set_help_flag ("-h,--help", "print this help and exit");
    // Unknown arguments are collected and reported in our words ("unknown option '--x'"),
    // a repeated option keeps its last value, as scripts that append an override expect.
    app.allow_extras ();
    app.option_defaults ()->multi_option_policy (CLI::MultiOptionPolicy::TakeLast);
  }
};

ArgParser::ArgParser (std::string tool, std::string synopsis, std::string description)
  : impl_ (std::make_unique<Impl> (tool, synopsis, description))
{}

ArgParser::~ArgParser () = default;

void
ArgParser::addOption (const std::string& names, const std::string& value_name, const std::string& help,
                      const std::string& default_text)
{
  const std::string key = keyOf (names);
  CLI::Option* o = impl_->app.add_option (names, impl_->values[key],
                                          default_text.empty () ? help : help + " (default: " + default_text + ")");
  o->type_name (value_name);
  impl_->options[key] = o;
}

void
ArgParser::addFlag (const std::string& names, const std::string& help)
{
  impl_->options[keyOf (names)] = impl_->app.add_flag (names, help);
}

void
ArgParser::setPositionals (const std::string& name, std::size_t min_count, std::size_t max_count)
{
  impl_->positional_name = name;
  impl_->min_pos = min_count;
  impl_->max_pos = max_count;
  // Every positional is taken here, and the count checked after parsing, so that the
  // messages name the tool's synopsis (which the help shows instead of a list of one).
  impl_->app.add_option (name, impl_->positionals, name)->expected (0, 1 << 20)->group ("");
}

bool
ArgParser::parse (int argc, char** argv)
{
  Impl& m = *impl_;
  try {
    m.app.parse (argc, argv);
  }
  catch (const CLI::CallForHelp&) {
    std::cout << help ();
    return false;
  }
  catch (const CLI::ParseError& e) {
    throw UsageError (std::string (e.what ()) + " (see " + m.tool + " --help)");
  }
  for (const auto& extra : m.app.remaining ()) {
    if (extra.size () > 1 && extra[0] == '-')
      throw UsageError ("unknown option '" + extra.substr (0, extra.find ('=')) + "' (see " + m.tool + " --help)");
    m.positionals.push_back (extra);
  }
  positionals_ = m.positionals;
  if (positionals_.size () < m.min_pos)
    throw UsageError ("missing " + m.positional_name + " (usage: " + m.tool + " " + m.synopsis + ")");
  if (positionals_.size () > m.max_pos)
    throw UsageError ("unexpected argument '" + positionals_[m.max_pos] + "' (usage: " + m.tool + " " + m.synopsis +
                      ")");
  return true;
}

bool
ArgParser::has (const std::string& name) const
{
  const auto it = impl_->options.find (name);
  return it != impl_->options.end () && it->second->count () > 0;
}

std::string
ArgParser::get (const std::string& name, const std::string& fallback) const
{
  if (!has (name))
    return fallback;
  const auto it = impl_->values.find (name);
  return it == impl_->values.end () ? "1" : it->second;
}

double
ArgParser::getDouble (const std::string& name, double fallback) const
{
  if (!has (name))
    return fallback;
  const std::string v = get (name);
  char* end = nullptr;
  errno = 0;
  const double d = std::strtod (v.c_str (), &end);
  if (v.empty () || *end != '\0' || errno == ERANGE)
    throw UsageError ("option '--" + name + "': '" + v + "' is not a number");
  return d;
}

long long
ArgParser::getInt (const std::string& name, long long fallback) const
{
  if (!has (name))
    return fallback;
  const std::string v = get (name);
  char* end = nullptr;
  errno = 0;
  const long long n = std::strtoll (v.c_str (), &end, 10);
  if (v.empty () || *end != '\0' || errno == ERANGE)
    throw UsageError ("option '--" + name + "': '" + v + "' is not an integer");
  return n;
}

std::string
ArgParser::help () const
{
  return impl_->app.help ();
}

void
checkInputFile (const std::string& path, std::uintmax_t max_bytes, const std::string& kind)
{
  struct stat st;
  if (::stat (path.c_str (), &st) != 0)
    return;
  if (!S_ISREG (st.st_mode))
    throw InputError (path, "not a regular file (" + fileKind (st.st_mode) + ")");
  if (max_bytes > 0 && static_cast<std::uintmax_t> (st.st_size) > max_bytes)
    throw InputError (path, "too large for " + (kind.empty () ? std::string ("this input") : kind) + " (" +
                                std::to_string (st.st_size) + " bytes, at most " + std::to_string (max_bytes >> 20) +
                                " MiB)");
}

void
addConfigOptions (ArgParser& args)
{
  args.addOption ("--config", "FILE.json", "parameter overrides, e.g. {\"curvature\": {\"radius_spacing\": 5}}");
  args.addFlag ("--print-config", "print the parameters in force as JSON and exit");
}

Parameters
readParameters (const ArgParser& args, bool& print_only)
{
  Parameters params;
  if (args.has ("config")) {
    checkInputFile (args.get ("config"), kMaxSmallInputBytes, "a configuration file");
    params.loadFile (args.get ("config"));
  }
  params.validate ();
  print_only = args.has ("print-config");
  if (print_only)
    std::cout << json::dump (params.toJson ()) << std::endl;
  return params;
}

bool
parseRunLine (ArgParser& args, int argc, char** argv, const std::string& output_value, const std::string& output_help,
              const std::function<void ()>& add_options, const std::string& verbose_help,
              const std::string& missing_output, RunLine& line)
{
  args.addOption ("-o,--output", output_value, output_help);
  if (add_options)
    add_options ();
  addConfigOptions (args);
  args.addFlag ("-v,--verbose", verbose_help);
  args.setPositionals ("INPUT", 0, 1);
  if (!args.parse (argc, argv))
    return false;
  bool print_only = false;
  line.params = readParameters (args, print_only);
  if (print_only)
    return false;
  if (args.positionals ().empty ())
    throw UsageError ("missing INPUT (see --help)");
  if (!args.has ("output"))
    throw UsageError (missing_output);
  line.input = args.positionals ()[0];
  line.output = args.get ("output");
  line.verbose = args.has ("verbose");
  return true;
}

bool
parseStandardRun (ArgParser& args, int argc, char** argv, RunLine& run)
{
  if (!parseRunLine (args, argc, argv, "OUTDIR", "output directory (created if missing)", nullptr,
                     "progress per stage with counts and times (on stderr)", "missing -o OUTDIR", run))
    return false;
  if (run.output.empty ())
    throw UsageError ("'': not a valid output directory (an empty name after -o)");
  checkInputFile (run.input);
  return true;
}

LoadedCloud
loadInput (const std::string& path, const Parameters& params, bool verbose)
{
  checkInputFile (path);
  LoadOptions opt;
  opt.normal_k = params.normals.k;
  opt.recompute_normals = params.normals.recompute;
  opt.threads = params.general.threads;
  LoadedCloud in = loadCloud (path, opt);
  if (in.num_dropped)
    std::cerr << "warning: " << path << ": dropped " << in.num_dropped << " of " << in.num_input_points
              << " points with NaN/Inf coordinates (outputs still have one row per input point)" << std::endl;
  if (verbose)
    std::cerr << "loaded " << path << ": " << in.cloud->size () << " points, " << in.polygons.size ()
              << " faces, normals " << (in.normals_from_file ? "from the file" : "estimated") << ", diagonal "
              << in.scale.diagonal << ", mean spacing " << in.scale.spacing;
  if (verbose && !in.offset.isZero ())
    std::cerr << ", recentred by (" << in.offset.x () << ", " << in.offset.y () << ", " << in.offset.z ()
              << ") (georeferenced coordinates)";
  if (verbose)
    std::cerr << std::endl;
  return in;
}

} // namespace tools
} // namespace pcl_subsym
