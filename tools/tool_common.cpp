#include "tool_common.h"

#include <pcl_subsym/io/input_error.h>
#include <pcl_subsym/io/json.h>
#include <pcl_subsym/pipeline/parameters.h>

#include <pcl/console/print.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <unistd.h>

namespace fs = std::filesystem;

namespace pcl_subsym
{
namespace tools
{

int
runTool (const std::function<int ()>& body)
{
  // PCL prints its own errors (e.g. a reader's complaint) besides ours; keep one line.
  pcl::console::setVerbosityLevel (pcl::console::L_ALWAYS);
  try {
    return body ();
  }
  catch (const InputError& e) {
    std::cerr << "error: " << e.what () << std::endl;
    return 2;
  }
  catch (const UsageError& e) {
    std::cerr << "error: " << e.what () << std::endl;
    return 2;
  }
  catch (const ParameterError& e) {
    std::cerr << "error: " << e.what () << std::endl;
    return 2;
  }
  catch (const json::Error& e) {
    std::cerr << "error: " << e.what () << std::endl;
    return 2;
  }
  catch (const std::bad_alloc&) {
    std::cerr << "error: internal: out of memory" << std::endl;
    return 1;
  }
  catch (const std::exception& e) {
    std::cerr << "error: internal: " << e.what () << std::endl;
    return 1;
  }
}

// ------------------------------------------------------------------ ArgParser

ArgParser::ArgParser (std::string tool, std::string synopsis, std::string description)
  : tool_ (std::move (tool)), synopsis_ (std::move (synopsis)), description_ (std::move (description))
{
  addFlag ("-h,--help", "print this help and exit");
}

namespace
{
std::vector<std::string>
splitNames (const std::string& names)
{
  std::vector<std::string> out;
  std::stringstream ss (names);
  std::string item;
  while (std::getline (ss, item, ','))
    out.push_back (item);
  return out;
}

std::string
keyOf (const std::vector<std::string>& names)
{
  for (const auto& n : names)
    if (n.rfind ("--", 0) == 0)
      return n.substr (2);
  return names.front ().substr (1);
}
} // namespace

void
ArgParser::addOption (const std::string& names, const std::string& value_name, const std::string& help,
                      const std::string& default_text)
{
  Spec s;
  s.names = splitNames (names);
  s.key = keyOf (s.names);
  s.value_name = value_name;
  s.help = help;
  s.default_text = default_text;
  specs_.push_back (s);
}

void
ArgParser::addFlag (const std::string& names, const std::string& help)
{
  Spec s;
  s.names = splitNames (names);
  s.key = keyOf (s.names);
  s.help = help;
  s.flag = true;
  specs_.push_back (s);
}

void
ArgParser::setPositionals (const std::string& name, std::size_t min_count, std::size_t max_count)
{
  positional_name_ = name;
  min_pos_ = min_count;
  max_pos_ = max_count;
}

const ArgParser::Spec*
ArgParser::lookup (const std::string& arg) const
{
  for (const auto& s : specs_)
    for (const auto& n : s.names)
      if (n == arg)
        return &s;
  return nullptr;
}

bool
ArgParser::parse (int argc, char** argv)
{
  bool only_positionals = false;
  for (int i = 1; i < argc; ++i) {
    std::string arg = argv[i];
    if (only_positionals || arg.size () < 2 || arg[0] != '-' ) {
      positionals_.push_back (arg);
      continue;
    }
    if (arg == "--") {
      only_positionals = true;
      continue;
    }
    std::string inline_value;
    bool has_inline = false;
    const auto eq = arg.find ('=');
    if (arg.rfind ("--", 0) == 0 && eq != std::string::npos) {
      inline_value = arg.substr (eq + 1);
      arg = arg.substr (0, eq);
      has_inline = true;
    }
    const Spec* s = lookup (arg);
    if (!s)
      throw UsageError ("unknown option '" + arg + "' (see " + tool_ + " --help)");
    if (s->flag) {
      if (has_inline)
        throw UsageError ("option '" + arg + "' takes no value");
      values_[s->key] = "1";
      if (s->key == "help") {
        std::cout << help ();
        return false;
      }
      continue;
    }
    if (has_inline)
      values_[s->key] = inline_value;
    else {
      if (i + 1 >= argc)
        throw UsageError ("option '" + arg + "' needs a value (" + s->value_name + ")");
      values_[s->key] = argv[++i];
    }
  }
  if (positionals_.size () < min_pos_)
    throw UsageError ("missing " + positional_name_ + " (usage: " + tool_ + " " + synopsis_ + ")");
  if (positionals_.size () > max_pos_)
    throw UsageError ("unexpected argument '" + positionals_[max_pos_] + "' (usage: " + tool_ + " " + synopsis_ +
                      ")");
  return true;
}

bool
ArgParser::has (const std::string& name) const
{
  return values_.count (name) > 0;
}

std::string
ArgParser::get (const std::string& name, const std::string& fallback) const
{
  const auto it = values_.find (name);
  return it == values_.end () ? fallback : it->second;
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
  std::ostringstream out;
  out << "usage: " << tool_ << " " << synopsis_ << "\n\n" << description_ << "\n\noptions:\n";
  for (const auto& s : specs_) {
    std::string left = "  ";
    for (std::size_t i = 0; i < s.names.size (); ++i)
      left += (i ? ", " : "") + s.names[i];
    if (!s.flag)
      left += " " + s.value_name;
    out << left;
    if (left.size () < 28)
      out << std::string (28 - left.size (), ' ');
    else
      out << "\n" << std::string (28, ' ');
    out << s.help;
    if (!s.default_text.empty ())
      out << " (default: " << s.default_text << ")";
    out << "\n";
  }
  return out.str ();
}

// ------------------------------------------------------------------ OutputFiles

OutputFiles::~OutputFiles ()
{
  if (committed_)
    return;
  std::error_code ec;
  for (const auto& f : files_)
    fs::remove (f.first, ec);
  for (auto it = created_dirs_.rbegin (); it != created_dirs_.rend (); ++it)
    if (fs::is_directory (*it, ec) && fs::is_empty (*it, ec))
      fs::remove (*it, ec);
}

void
OutputFiles::makeDirectory (const std::string& dir)
{
  std::error_code ec;
  if (fs::exists (dir, ec)) {
    if (!fs::is_directory (dir, ec))
      throw UsageError (dir + ": output path exists and is not a directory");
    return;
  }
  // Remember every level we create, outermost first, to undo on failure.
  std::vector<fs::path> missing;
  for (fs::path p = fs::absolute (dir); !p.empty () && !fs::exists (p, ec); p = p.parent_path ()) {
    missing.push_back (p);
    if (p == p.parent_path ())
      break;
  }
  if (!fs::create_directories (dir, ec) && ec)
    throw UsageError (dir + ": cannot create output directory (" + ec.message () + ")");
  for (auto it = missing.rbegin (); it != missing.rend (); ++it)
    created_dirs_.push_back (it->string ());
}

std::string
OutputFiles::path (const std::string& final_path)
{
  const fs::path p (final_path);
  const fs::path parent = p.has_parent_path () ? p.parent_path () : fs::path (".");
  std::error_code ec;
  if (!fs::is_directory (parent, ec))
    throw UsageError (final_path + ": output directory '" + parent.string () + "' does not exist");
  // name.tmp.<pid>.ext keeps the extension, which PCL's writers dispatch on.
  const std::string tmp =
      (parent / (p.stem ().string () + ".tmp." + std::to_string (::getpid ()) + p.extension ().string ())).string ();
  files_.emplace_back (tmp, final_path);
  return tmp;
}

void
OutputFiles::commit ()
{
  for (const auto& f : files_) {
    std::error_code ec;
    fs::rename (f.first, f.second, ec);
    if (ec)
      throw std::runtime_error ("cannot move " + f.first + " to " + f.second + ": " + ec.message ());
  }
  committed_ = true;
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
  if (args.has ("config"))
    params.loadFile (args.get ("config"));
  params.validate ();
  print_only = args.has ("print-config");
  if (print_only)
    std::cout << params.toJson ().dump () << std::endl;
  return params;
}

bool
parseStandardRun (ArgParser& args, int argc, char** argv, StandardRun& run)
{
  args.addOption ("-o,--output", "OUTDIR", "output directory (created if missing)");
  addConfigOptions (args);
  args.addFlag ("-v,--verbose", "progress per stage with counts and times (on stderr)");
  args.setPositionals ("INPUT", 0, 1);
  if (!args.parse (argc, argv))
    return false;
  bool print_only = false;
  run.params = readParameters (args, print_only);
  if (print_only)
    return false;
  if (args.positionals ().empty ())
    throw UsageError ("missing INPUT (see --help)");
  if (!args.has ("output"))
    throw UsageError ("missing -o OUTDIR");
  run.input = args.positionals ()[0];
  run.outdir = args.get ("output");
  run.verbose = args.has ("verbose");
  return true;
}

LoadedCloud
loadInput (const std::string& path, const Parameters& params, bool verbose)
{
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

void
writeTextFile (const std::string& path, const std::string& text)
{
  std::ofstream out (path, std::ios::binary);
  out << text;
  out.close ();
  if (!out)
    throw std::runtime_error ("cannot write " + path);
}

} // namespace tools
} // namespace pcl_subsym
