/*
 * Test helpers: run a built tool as a user would, and scratch directories.
 */
#pragma once

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

namespace pcl_subsym
{
namespace test
{

struct RunResult
{
  int exit_code = -1;
  std::string out;
  std::string err;
};

inline std::string
readAll (const std::string& path)
{
  std::ifstream in (path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf ();
  return ss.str ();
}

/** \brief A fresh directory under the system temp dir, removed on destruction. */
class ScratchDir
{
public:
  explicit ScratchDir (const std::string& tag)
  {
    static int counter = 0;
    path_ = std::filesystem::temp_directory_path () /
            ("pcl_subsym_test_" + tag + "_" + std::to_string (::getpid ()) + "_" + std::to_string (counter++));
    std::filesystem::remove_all (path_);
    std::filesystem::create_directories (path_);
  }
  ~ScratchDir () { std::filesystem::remove_all (path_); }
  std::string
  file (const std::string& name) const
  {
    return (path_ / name).string ();
  }
  const std::filesystem::path&
  path () const
  {
    return path_;
  }
  /** \brief Number of entries (files and directories) below the directory. */
  std::size_t
  count () const
  {
    std::size_t n = 0;
    for (auto it = std::filesystem::recursive_directory_iterator (path_);
         it != std::filesystem::recursive_directory_iterator (); ++it)
      ++n;
    return n;
  }

private:
  std::filesystem::path path_;
};

/** \brief Run `PCL_SUBSYM_TOOL_DIR/tool args` through the shell; capture stdout, stderr
  * and the exit code. args is appended verbatim (quote paths yourself). */
inline RunResult
runTool (const std::string& tool, const std::string& args)
{
  static int counter = 0;
  const auto base = std::filesystem::temp_directory_path () /
                    ("pcl_subsym_run_" + std::to_string (::getpid ()) + "_" + std::to_string (counter++));
  const std::string out = base.string () + ".out", err = base.string () + ".err";
  const std::string cmd =
      std::string (PCL_SUBSYM_TOOL_DIR) + "/" + tool + " " + args + " >" + out + " 2>" + err + " </dev/null";
  const int status = std::system (cmd.c_str ());
  RunResult r;
  r.exit_code = WIFEXITED (status) ? WEXITSTATUS (status) : -1;
  r.out = readAll (out);
  r.err = readAll (err);
  std::filesystem::remove (out);
  std::filesystem::remove (err);
  return r;
}

inline std::string
quote (const std::string& s)
{
  return "'" + s + "'";
}

} // namespace test
} // namespace pcl_subsym
