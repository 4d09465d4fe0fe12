/*
 * OutputFiles (io/output_files.h): a commit publishes every file, an object that dies
 * without commit leaves nothing of its own behind and the previous result as it was, and
 * a file that cannot be written is an OutputError that names it.
 */
#include <gtest/gtest.h>

#include <tool_runner.h>

#include <pcl_subsym/io/output_files.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>

#include <unistd.h>

using namespace pcl_subsym;
using pcl_subsym::test::ScratchDir;

namespace
{

std::string
readText (const std::string& path)
{
  std::ifstream in (path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf ();
  return s.str ();
}

/** The names in a directory (not recursive). */
std::set<std::string>
names (const std::filesystem::path& dir)
{
  std::set<std::string> n;
  for (const auto& e : std::filesystem::directory_iterator (dir))
    n.insert (e.path ().filename ().string ());
  return n;
}

/** The call must throw OutputError naming file, its problem containing needle. */
template <typename Call>
void
expectOutputError (Call call, const std::string& file, const std::string& needle)
{
  try {
    call ();
    ADD_FAILURE () << "no OutputError; expected " << file << ": …" << needle << "…";
  }
  catch (const OutputError& e) {
    EXPECT_EQ (e.file (), file) << e.what ();
    EXPECT_NE (e.problem ().find (needle), std::string::npos) << e.what ();
    EXPECT_EQ (std::string (e.what ()), (file.empty () ? "''" : file) + ": " + e.problem ());
  }
}

} // namespace

TEST (OutputFiles, CommitPublishesEveryFile)
{
  ScratchDir dir ("output_files");
  const std::string out_dir = dir.file ("out/nested");
  const std::string staged = dir.file ("out/nested/.staging");
  {
    OutputFiles out;
    out.makeDirectory (out_dir);
    EXPECT_TRUE (std::filesystem::exists (out_dir + "/.pcl_subsym.lock"));
    const std::string tmp = out.path (out_dir + "/data.txt");
    EXPECT_NE (tmp, out_dir + "/data.txt");
    EXPECT_EQ (std::filesystem::path (tmp).extension (), ".txt"); // PCL's writers go by it
    EXPECT_EQ (out.path (out_dir + "/data.txt"), tmp);
    out.write (out_dir + "/data.txt", [] (const std::string& path) {
      std::ofstream (path) << "data\n";
      return true;
    });
    out.writeText (out_dir + "/report.json", "{}\n");
    out.path (out_dir + "/report.json", true);
    std::filesystem::create_directories (staged);
    appendToFile (staged + "/tile.bin", "ab", 2);
    appendToFile (staged + "/tile.bin", "cd", 2);
    out.adopt (staged + "/tile.bin", out_dir + "/tile.bin");
    // Nothing is published before the commit.
    EXPECT_FALSE (std::filesystem::exists (out_dir + "/data.txt"));
    EXPECT_FALSE (std::filesystem::exists (out_dir + "/report.json"));
    EXPECT_FALSE (std::filesystem::exists (out_dir + "/tile.bin"));
    out.commit ();
    std::filesystem::remove (staged);
  }
  EXPECT_EQ (readText (out_dir + "/data.txt"), "data\n");
  EXPECT_EQ (readText (out_dir + "/report.json"), "{}\n");
  EXPECT_EQ (readText (out_dir + "/tile.bin"), "abcd");
  // No temporary and no lock once the object is gone.
  EXPECT_EQ (names (out_dir), (std::set<std::string>{"data.txt", "report.json", "tile.bin"}));

  // A second result replaces the first, and a file it does not have goes with the old one.
  {
    OutputFiles out;
    out.makeDirectory (out_dir);
    out.writeText (out_dir + "/report.json", "{\"second\": true}\n");
    out.path (out_dir + "/report.json", true);
    out.removeOnCommit (out_dir + "/tile.bin");
    out.commit ();
  }
  EXPECT_EQ (readText (out_dir + "/report.json"), "{\"second\": true}\n");
  EXPECT_EQ (names (out_dir), (std::set<std::string>{"data.txt", "report.json"}));
}

TEST (OutputFiles, WithoutCommitNothingIsLeftBehind)
{
  ScratchDir dir ("output_files");
  // A directory the object created goes with it when it is left empty.
  const std::string fresh = dir.file ("fresh/deeper");
  {
    OutputFiles out;
    out.makeDirectory (fresh);
    out.writeText (fresh + "/report.json", "{}\n");
    out.path (fresh + "/labels.pcd");
  }
  EXPECT_FALSE (std::filesystem::exists (dir.file ("fresh")));

  // In a directory that holds a result, that result stays as it was.
  const std::string kept = dir.file ("kept");
  std::filesystem::create_directories (kept);
  std::ofstream (kept + "/report.json") << "old\n";
  std::filesystem::create_directories (kept + "/.staging");
  {
    OutputFiles out;
    out.makeDirectory (kept);
    out.writeText (kept + "/report.json", "new\n");
    out.path (kept + "/report.json", true);
    appendToFile (kept + "/.staging/tile.bin", "x", 1);
    out.adopt (kept + "/.staging/tile.bin", kept + "/tile.bin");
  }
  EXPECT_EQ (readText (kept + "/report.json"), "old\n");
  EXPECT_EQ (names (kept), (std::set<std::string>{".staging", "report.json"}));
  EXPECT_TRUE (std::filesystem::is_empty (kept + "/.staging"));
}

TEST (OutputFiles, AFileThatCannotBeWrittenIsAnOutputErrorNamingIt)
{
  ScratchDir dir ("output_files");
  const std::string missing = dir.file ("no/such/dir/labels.pcd");
  {
    OutputFiles out;
    expectOutputError ([&] { out.path (missing); }, missing, "output directory '");
    expectOutputError ([&] { out.writeText (missing, "x"); }, missing, "does not exist");
    expectOutputError ([&] { out.path (""); }, "", "not a valid output file (an empty name)");
    expectOutputError ([&] { out.makeDirectory (""); }, "", "not a valid output directory (an empty name)");
    // A target that is a directory cannot be replaced by a file.
    std::filesystem::create_directories (dir.file ("taken"));
    expectOutputError ([&] { out.path (dir.file ("taken")); }, dir.file ("taken"),
                       "exists and is not a regular file (a directory)");
  }
  expectOutputError ([&] { appendToFile (missing, "x", 1); }, missing, "cannot write (No such file or directory)");
  EXPECT_EQ (names (dir.path ()), (std::set<std::string>{"taken"}));

  // A file as the output directory.
  std::ofstream (dir.file ("plain")) << "x";
  {
    OutputFiles out;
    expectOutputError ([&] { out.makeDirectory (dir.file ("plain")); }, dir.file ("plain"),
                       "output path exists and is not a directory");
  }
  // A second run into a directory another one is writing.
  {
    OutputFiles first, second;
    first.makeDirectory (dir.file ("busy"));
    expectOutputError ([&] { second.makeDirectory (dir.file ("busy")); }, dir.file ("busy"),
                       "another pcl_subsym run is writing here (pid " + std::to_string (::getpid ()) + ")");
  }
}

TEST (OutputFiles, AWriterFailureIsOursAndNothingIsPublished)
{
  ScratchDir dir ("output_files");
  const std::string target = dir.file ("labels.txt");
  {
    OutputFiles out;
    // The disk has room: the writer failed on its own, which is a StageError, not the user's.
    EXPECT_THROW (out.write (target, [] (const std::string&) { return false; }), StageError);
    // A writer's own error of ours passes through unchanged.
    EXPECT_THROW (out.write (target,
                             [] (const std::string& path) -> bool {
                               throw OutputError (path, "cannot write LAS: no field 'nope'");
                             }),
                  OutputError);
    // A registered file that was never written cannot be committed.
    EXPECT_THROW (out.commit (), PreconditionError);
  }
  EXPECT_TRUE (std::filesystem::is_empty (dir.path ()));
}
