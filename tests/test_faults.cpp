/*
 * Faults the tools must survive, run as a user would run them: a run killed with
 * SIGKILL, a full disk or a file size limit, a second run into the same OUTDIR, targets
 * that are directories or FIFOs, paths the user cannot write, inputs that are not
 * regular files, damaged files given to pcl_subsym_render, and running out of memory.
 * The rule under test: exit 2 with one `error: PATH: …` line for the user's faults, exit
 * 1 for internal ones, never a signal; and an OUTDIR always holds either its previous
 * complete result or a new complete one (report.json present ⇔ complete).
 */
#include <gtest/gtest.h>

#include "tool_runner.h"

#include <pcl_subsym/io/json_util.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <thread>
#include <vector>

#include <fcntl.h>
#include <grp.h>
#include <sys/inotify.h>
#include <sys/mount.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

using namespace pcl_subsym;
using namespace pcl_subsym::test;
namespace fs = std::filesystem;

namespace
{

/** How a child tool ended. */
struct Outcome
{
  int exit_code = -1; // -1 when killed by a signal
  int signal = 0;
  bool timed_out = false;
  std::string out, err;
};

/** Limits put on the child between fork and exec. */
struct Limits
{
  rlim_t file_size = RLIM_INFINITY;     // RLIMIT_FSIZE, bytes
  rlim_t address_space = RLIM_INFINITY; // RLIMIT_AS, bytes
  bool unprivileged = false;            // as root: run as nobody (65534)
};

/** Exit code of a child that could not drop its privileges. */
constexpr int kCannotDropRoot = 126;

/** A tool started in the background: PCL_SUBSYM_TOOL_DIR/tool args…, stdin /dev/null,
  * stdout and stderr to files read back by wait (). Killed and reaped on destruction. */
class Child
{
public:
  Child (const std::string& tool, const std::vector<std::string>& args, const Limits& limits = Limits ())
  {
    static int counter = 0;
    const std::string base = (fs::temp_directory_path () /
                              ("pcl_subsym_faults_" + std::to_string (::getpid ()) + "_" + std::to_string (counter++)))
                                 .string ();
    out_ = base + ".out";
    err_ = base + ".err";
    const std::string exe = std::string (PCL_SUBSYM_TOOL_DIR) + "/" + tool;
    std::vector<std::string> words{exe};
    words.insert (words.end (), args.begin (), args.end ());
    std::vector<char*> argv;
    for (auto& w : words)
      argv.push_back (&w[0]);
    argv.push_back (nullptr);
    pid_ = ::fork ();
    if (pid_ == 0) {
      const int in = ::open ("/dev/null", O_RDONLY);
      const int out = ::open (out_.c_str (), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int err = ::open (err_.c_str (), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      if (in < 0 || out < 0 || err < 0)
        ::_exit (127);
      ::dup2 (in, 0);
      ::dup2 (out, 1);
      ::dup2 (err, 2);
      // The default SIGXFSZ (kill the process): the tool must ask for EFBIG itself.
      ::signal (SIGXFSZ, SIG_DFL);
      if (limits.file_size != RLIM_INFINITY) {
        const rlimit r{limits.file_size, limits.file_size};
        ::setrlimit (RLIMIT_FSIZE, &r);
      }
      if (limits.address_space != RLIM_INFINITY) {
        const rlimit r{limits.address_space, limits.address_space};
        ::setrlimit (RLIMIT_AS, &r);
      }
      if (limits.unprivileged && ::geteuid () == 0 &&
          (::setgroups (0, nullptr) != 0 || ::setgid (65534) != 0 || ::setuid (65534) != 0))
        ::_exit (kCannotDropRoot);
      ::execv (argv[0], argv.data ());
      ::_exit (127);
    }
  }

  ~Child ()
  {
    if (pid_ > 0 && !reaped_) {
      ::kill (pid_, SIGKILL);
      int status = 0;
      ::waitpid (pid_, &status, 0);
    }
    std::error_code ec;
    fs::remove (out_, ec);
    fs::remove (err_, ec);
  }

  pid_t
  pid () const
  {
    return pid_;
  }

  /** \brief True while the child has not exited (it is not reaped by this). */
  bool
  running () const
  {
    siginfo_t info{};
    return !reaped_ && ::waitid (P_PID, static_cast<id_t> (pid_), &info, WEXITED | WNOHANG | WNOWAIT) == 0 &&
           info.si_pid == 0;
  }

  void
  kill9 ()
  {
    ::kill (pid_, SIGKILL);
  }

  /** \brief Wait for the child (SIGKILL after timeout_s) and read its output. */
  Outcome
  wait (double timeout_s = 300.0)
  {
    Outcome o;
    const auto deadline = std::chrono::steady_clock::now () + std::chrono::duration<double> (timeout_s);
    int status = 0;
    while (::waitpid (pid_, &status, WNOHANG) == 0) {
      if (std::chrono::steady_clock::now () > deadline) {
        o.timed_out = true;
        ::kill (pid_, SIGKILL);
        ::waitpid (pid_, &status, 0);
        break;
      }
      std::this_thread::sleep_for (std::chrono::milliseconds (2));
    }
    reaped_ = true;
    if (WIFEXITED (status))
      o.exit_code = WEXITSTATUS (status);
    else if (WIFSIGNALED (status))
      o.signal = WTERMSIG (status);
    o.out = readAll (out_);
    o.err = readAll (err_);
    return o;
  }

private:
  pid_t pid_ = -1;
  bool reaped_ = false;
  std::string out_, err_;
};

Outcome
run (const std::string& tool, const std::vector<std::string>& args, const Limits& limits = Limits (),
     double timeout_s = 300.0)
{
  Child child (tool, args, limits);
  return child.wait (timeout_s);
}

std::string
describe (const Outcome& o)
{
  return "exit " + std::to_string (o.exit_code) + ", signal " + std::to_string (o.signal) +
         (o.timed_out ? " (timed out)" : "") + "\nstderr: " + o.err;
}

/** Exit 2 and exactly the line `error: <path>: <problem…>` (problem a prefix). */
void
expectUserError (const Outcome& o, const std::string& path, const std::string& problem)
{
  EXPECT_EQ (o.exit_code, 2) << describe (o);
  const std::string head = "error: " + path + ": " + problem;
  EXPECT_EQ (o.err.substr (0, head.size ()), head) << describe (o);
  EXPECT_EQ (std::count (o.err.begin (), o.err.end (), '\n'), 1) << describe (o);
}

/** Names in a directory (not recursive), sorted. */
std::set<std::string>
entries (const std::string& dir)
{
  std::set<std::string> names;
  std::error_code ec;
  for (fs::directory_iterator it (dir, ec), end; !ec && it != end; it.increment (ec))
    names.insert (it->path ().filename ().string ());
  return names;
}

bool
isTemporary (const std::string& name)
{
  return name.find (".tmp.") != std::string::npos;
}

void
writeFile (const std::string& path, const std::string& bytes)
{
  std::ofstream (path, std::ios::binary | std::ios::trunc) << bytes;
}

/** The files of a pcl_subsym_detect OUTDIR. */
struct DetectState
{
  bool has_report = false;
  std::string pcd, ply, report; // bytes ("" when missing)
  std::string report_core;      // report.json without its timings, one line
};

DetectState
readState (const std::string& outdir)
{
  DetectState s;
  s.pcd = readAll (outdir + "/labels.pcd");
  s.ply = readAll (outdir + "/labels.ply");
  s.has_report = fs::is_regular_file (outdir + "/report.json");
  if (!s.has_report)
    return s;
  s.report = readAll (outdir + "/report.json");
  try {
    const nlohmann::ordered_json v = json::parse (s.report);
    nlohmann::ordered_json core = nlohmann::ordered_json::object ();
    for (const auto& m : json::object (v).items ())
      if (m.key () != "timings_s")
        core[m.key ()] = m.value ();
    s.report_core = json::dump (core, -1);
  }
  catch (const json::Error&) {
    s.report_core = "unparsable";
  }
  return s;
}

void
restoreState (const std::string& outdir, const DetectState& s)
{
  writeFile (outdir + "/labels.pcd", s.pcd);
  writeFile (outdir + "/labels.ply", s.ply);
  writeFile (outdir + "/report.json", s.report);
}

bool
sameBytes (const DetectState& a, const DetectState& b)
{
  return a.has_report == b.has_report && a.pcd == b.pcd && a.ply == b.ply && a.report == b.report;
}

/** The same run's result (timings aside). */
bool
sameResult (const DetectState& a, const DetectState& b)
{
  return a.has_report && b.has_report && a.pcd == b.pcd && a.ply == b.ply && a.report_core == b.report_core;
}

/** Poll until path exists with more than min_size bytes, or the child has exited. */
void
waitForFile (const Child& child, const std::string& path, off_t min_size = 0)
{
  const auto deadline = std::chrono::steady_clock::now () + std::chrono::seconds (120);
  struct stat st;
  while (child.running () && std::chrono::steady_clock::now () < deadline) {
    if (::stat (path.c_str (), &st) == 0 && st.st_size > min_size)
      return;
    std::this_thread::sleep_for (std::chrono::microseconds (100));
  }
}

/** Two small synthetic scenes, an earlier result of scene A in old_ and the result the
  * runs under test produce (scene B) in fresh_, made once for all tests. */
class Faults : public ::testing::Test
{
protected:
  static void
  SetUpTestSuite ()
  {
    dir_ = new ScratchDir ("faults");
    ::chmod (dir_->path ().c_str (), 0755); // readable by the unprivileged runs
    a_ = dir_->file ("a.pcd");
    b_ = dir_->file ("b.pcd");
    for (const auto& [path, seed] : {std::make_pair (a_, "2"), std::make_pair (b_, "1")}) {
      const Outcome o = run ("pcl_subsym_synth", {"--scene", "facade", "--points", "8000", "--seed", seed, "-o", path,
                                                  "--truth", path.substr (0, path.size () - 4) + "_truth"});
      ASSERT_EQ (o.exit_code, 0) << describe (o);
    }
    const std::string old_dir = dir_->file ("old"), ref_dir = dir_->file ("ref");
    Outcome o = run ("pcl_subsym_detect", {a_, "-o", old_dir});
    ASSERT_EQ (o.exit_code, 0) << describe (o);
    o = run ("pcl_subsym_detect", {b_, "-o", ref_dir});
    ASSERT_EQ (o.exit_code, 0) << describe (o);
    old_ = readState (old_dir);
    fresh_ = readState (ref_dir);
    ref_dir_ = ref_dir;
  }

  static void
  TearDownTestSuite ()
  {
    delete dir_;
    dir_ = nullptr;
  }

  void
  SetUp () override
  {
    ASSERT_TRUE (dir_ && old_.has_report && fresh_.has_report) << "the scenes or their results are missing";
    ASSERT_FALSE (sameResult (old_, fresh_));
  }

  /** A new OUTDIR holding the earlier complete result (scene A). */
  static std::string
  outdirWithOldResult (const std::string& name)
  {
    const std::string out = dir_->file (name);
    fs::remove_all (out);
    fs::create_directories (out);
    restoreState (out, old_);
    return out;
  }

  static ScratchDir* dir_;
  static std::string a_, b_, ref_dir_;
  static DetectState old_, fresh_;
};

ScratchDir* Faults::dir_ = nullptr;
std::string Faults::a_, Faults::b_, Faults::ref_dir_;
DetectState Faults::old_, Faults::fresh_;

} // namespace

// ------------------------------------------------------------------ the output transaction

TEST_F (Faults, TargetThatIsNotARegularFileChangesNothing)
{
  for (const char* target : {"labels.pcd", "labels.ply", "report.json"}) {
    const std::string out = outdirWithOldResult (std::string ("target_dir_") + target);
    fs::remove (out + "/" + target);
    fs::create_directories (out + "/" + target + "/inside");
    const auto before = entries (out);
    const Outcome o = run ("pcl_subsym_detect", {b_, "-o", out, "-v"});
    expectUserError (o, out + "/" + target, "exists and is not a regular file (a directory)");
    EXPECT_EQ (entries (out), before) << target;
    const DetectState s = readState (out);
    const std::string t = target;
    EXPECT_TRUE (t == "labels.pcd" || s.pcd == old_.pcd) << target;
    EXPECT_TRUE (t == "labels.ply" || s.ply == old_.ply) << target;
    EXPECT_TRUE (t == "report.json" || s.report == old_.report) << target;
  }
  // A FIFO target: renaming over it would replace it, writing through it would block.
  const std::string out = outdirWithOldResult ("target_fifo");
  fs::remove (out + "/labels.ply");
  ASSERT_EQ (::mkfifo ((out + "/labels.ply").c_str (), 0644), 0);
  expectUserError (run ("pcl_subsym_detect", {b_, "-o", out}, Limits (), 60), out + "/labels.ply",
                   "exists and is not a regular file (a FIFO)");
  EXPECT_EQ (readAll (out + "/labels.pcd"), old_.pcd);
  EXPECT_EQ (readAll (out + "/report.json"), old_.report);
  // The single-output tools check their target the same way.
  fs::create_directories (dir_->file ("denoised.ply"));
  expectUserError (run ("pcl_subsym_denoise", {b_, "--result", ref_dir_, "-o", dir_->file ("denoised.ply")}),
                   dir_->file ("denoised.ply"), "exists and is not a regular file (a directory)");
  fs::remove_all (dir_->file ("denoised.ply"));
}

TEST_F (Faults, CommitRemovesTheOldReportFirstAndMovesTheNewOneLast)
{
  const std::string out = outdirWithOldResult ("commit_order");
  const int fd = ::inotify_init1 (IN_NONBLOCK | IN_CLOEXEC);
  ASSERT_GE (fd, 0) << std::strerror (errno);
  ASSERT_GE (::inotify_add_watch (fd, out.c_str (), IN_DELETE | IN_MOVED_TO), 0) << std::strerror (errno);
  const Outcome o = run ("pcl_subsym_detect", {b_, "-o", out});
  ASSERT_EQ (o.exit_code, 0) << describe (o);
  std::vector<std::string> events;
  alignas (inotify_event) char buffer[1 << 16];
  for (ssize_t n; (n = ::read (fd, buffer, sizeof (buffer))) > 0;)
    for (char* p = buffer; p < buffer + n;) {
      const auto* e = reinterpret_cast<const inotify_event*> (p);
      if (e->len)
        events.push_back (std::string (e->mask & IN_DELETE ? "delete " : "move ") + e->name);
      p += sizeof (inotify_event) + e->len;
    }
  ::close (fd);
  const auto at = [&] (const std::string& event) {
    return std::find (events.begin (), events.end (), event) - events.begin ();
  };
  std::string sequence;
  for (const auto& e : events)
    sequence += e + "; ";
  const auto n = static_cast<long> (events.size ());
  ASSERT_LT (at ("delete report.json"), n) << sequence;
  ASSERT_LT (at ("move report.json"), n) << sequence;
  ASSERT_LT (at ("move labels.pcd"), n) << sequence;
  ASSERT_LT (at ("move labels.ply"), n) << sequence;
  EXPECT_LT (at ("delete report.json"), at ("move labels.pcd")) << sequence;
  EXPECT_LT (at ("delete report.json"), at ("move labels.ply")) << sequence;
  EXPECT_LT (at ("move labels.pcd"), at ("move report.json")) << sequence;
  EXPECT_LT (at ("move labels.ply"), at ("move report.json")) << sequence;
  EXPECT_TRUE (sameResult (readState (out), fresh_));
}

TEST_F (Faults, KilledRunLeavesThePreviousOrTheNewResultAndIsCleanedUp)
{
  const std::string out = outdirWithOldResult ("killed");
  struct Moment
  {
    double delay_s;
    std::string file; // kill once this temporary has bytes (the write phase)
  };
  const std::vector<Moment> moments = {{0.0, ""}, {0.2, ""},           {0.5, ""},           {1.0, ""},
                                       {1.5, ""}, {0.0, "labels.pcd"}, {0.0, "labels.ply"}, {0.0, "report.json"}};
  int previous = 0, fresh = 0, unmarked = 0;
  for (const auto& m : moments) {
    const std::string when = m.file.empty () ? "after " + std::to_string (m.delay_s) + " s" : "writing " + m.file;
    restoreState (out, old_);
    Child child ("pcl_subsym_detect", {b_, "-o", out});
    if (m.file.empty ())
      std::this_thread::sleep_for (std::chrono::duration<double> (m.delay_s));
    else {
      const fs::path f (m.file);
      waitForFile (child, out + "/" + f.stem ().string () + ".tmp." + std::to_string (child.pid ()) +
                              f.extension ().string ());
    }
    child.kill9 ();
    const Outcome o = child.wait ();
    const DetectState s = readState (out);
    if (o.exit_code == 0)
      EXPECT_TRUE (sameResult (s, fresh_)) << when << ": the run finished, its result is not the new one";
    else
      EXPECT_EQ (o.signal, SIGKILL) << when << ": " << describe (o);
    if (s.has_report) {
      // A report.json says the files beside it are one complete result.
      const bool is_previous = sameBytes (s, old_), is_fresh = sameResult (s, fresh_);
      EXPECT_TRUE (is_previous || is_fresh) << when << ": a mix of two runs beside report.json";
      previous += is_previous;
      fresh += is_fresh;
    }
    else {
      // Killed inside the commit: no report.json (incomplete), and no torn data file.
      ++unmarked;
      EXPECT_TRUE (s.pcd.empty () || s.pcd == old_.pcd || s.pcd == fresh_.pcd) << when;
      EXPECT_TRUE (s.ply.empty () || s.ply == old_.ply || s.ply == fresh_.ply) << when;
    }
    for (const auto& name : entries (out))
      EXPECT_TRUE (name == "labels.pcd" || name == "labels.ply" || name == "report.json" ||
                   name == ".pcl_subsym.lock" || isTemporary (name))
          << when << ": unexpected " << name;
  }
  std::cout << "[          ] killed runs left " << previous << " previous, " << fresh << " new and " << unmarked
            << " unmarked results" << std::endl;
  EXPECT_GT (previous, 0);

  // The next run into the directory removes what the killed ones left behind.
  const Outcome o = run ("pcl_subsym_detect", {b_, "-o", out});
  ASSERT_EQ (o.exit_code, 0) << describe (o);
  EXPECT_TRUE (sameResult (readState (out), fresh_));
  EXPECT_EQ (entries (out), (std::set<std::string>{"labels.pcd", "labels.ply", "report.json"}));
}

TEST_F (Faults, SecondRunIntoOneOutdirRefusesWhileTheFirstFinishes)
{
  const std::string out = outdirWithOldResult ("concurrent");
  Child first ("pcl_subsym_detect", {b_, "-o", out});
  const std::string lock = out + "/.pcl_subsym.lock";
  const std::string pid = std::to_string (first.pid ());
  const auto deadline = std::chrono::steady_clock::now () + std::chrono::seconds (60);
  while (first.running () && readAll (lock).rfind (pid, 0) != 0 && std::chrono::steady_clock::now () < deadline)
    std::this_thread::sleep_for (std::chrono::milliseconds (1));
  ASSERT_TRUE (first.running ()) << "the first run ended before the second could start";
  const Outcome second = run ("pcl_subsym_detect", {a_, "-o", out, "-v"});
  EXPECT_TRUE (first.running ()) << "the first run ended while the second ran: the test proves nothing";
  EXPECT_EQ (second.exit_code, 2) << describe (second);
  EXPECT_EQ (second.err, "error: " + out + ": another pcl_subsym run is writing here (pid " + pid + ")\n");
  const Outcome o = first.wait ();
  ASSERT_EQ (o.exit_code, 0) << describe (o);
  EXPECT_TRUE (sameResult (readState (out), fresh_));
  EXPECT_EQ (entries (out), (std::set<std::string>{"labels.pcd", "labels.ply", "report.json"}));
  // The lock went with the first run: a third run succeeds.
  EXPECT_EQ (run ("pcl_subsym_detect", {a_, "-o", out}).exit_code, 0);
}

// ------------------------------------------------------------------ a full disk

TEST_F (Faults, FullDiskLeavesThePreviousResultAndNoTemporaries)
{
  // A file size limit makes every write past it fail with EFBIG, as a full disk fails
  // with ENOSPC: labels.pcd (256 kB) cannot be written, report.json (13 kB) could.
  Limits small;
  small.file_size = 64 << 10;
  const std::string out = outdirWithOldResult ("full");
  Outcome o = run ("pcl_subsym_detect", {b_, "-o", out}, small);
  EXPECT_EQ (o.err, "error: " + out + "/labels.pcd: cannot write (File too large)\n") << describe (o);
  EXPECT_EQ (o.exit_code, 2);
  EXPECT_TRUE (sameBytes (readState (out), old_));
  EXPECT_EQ (entries (out), (std::set<std::string>{"labels.pcd", "labels.ply", "report.json"}));

  // PCL's PLY writer loses the bytes past the limit without saying so.
  o = run ("pcl_subsym_denoise", {b_, "--result", ref_dir_, "-o", dir_->file ("denoised.ply")}, small);
  expectUserError (o, dir_->file ("denoised.ply"), "cannot write (File too large)");
  o = run ("pcl_subsym_features", {b_, "-o", dir_->file ("features")}, small);
  expectUserError (o, dir_->file ("features") + "/curvature.pcd", "cannot write (File too large)");
  EXPECT_FALSE (fs::exists (dir_->file ("features")));
  o = run (
      "pcl_subsym_synth",
      {"--scene", "facade", "--points", "8000", "-o", dir_->file ("synth.pcd"), "--truth", dir_->file ("synth_truth")},
      small);
  expectUserError (o, dir_->file ("synth.pcd"), "cannot write (File too large)");
  small.file_size = 1 << 10;
  o = run ("pcl_subsym_render", {b_, "-o", dir_->file ("picture.png"), "--size", "400x300"}, small);
  expectUserError (o, dir_->file ("picture.png"), "cannot write (File too large)");
  for (const auto& name : entries (dir_->path ().string ()))
    EXPECT_TRUE (!isTemporary (name) && name.rfind ("denoised", 0) != 0 && name.rfind ("synth", 0) != 0 &&
                 name.rfind ("picture", 0) != 0)
        << "left behind: " << name;

  // A real full disk, where we may mount a small tmpfs (root).
  const std::string mnt = dir_->file ("tmpfs");
  fs::create_directories (mnt);
  if (::geteuid () != 0 || ::mount ("tmpfs", mnt.c_str (), "tmpfs", 0, "size=520k") != 0) {
    std::cout << "[          ] no tmpfs (not root or no mount permission): ENOSPC tested through EFBIG only"
              << std::endl;
    return;
  }
  restoreState (mnt, old_); // about 390 kB of 520 kB: no room for a second labels.pcd
  o = run ("pcl_subsym_detect", {b_, "-o", mnt});
  EXPECT_EQ (o.err, "error: " + mnt + "/labels.pcd: cannot write (No space left on device)\n") << describe (o);
  EXPECT_EQ (o.exit_code, 2);
  EXPECT_TRUE (sameBytes (readState (mnt), old_));
  EXPECT_EQ (entries (mnt), (std::set<std::string>{"labels.pcd", "labels.ply", "report.json"}));
  ::umount (mnt.c_str ());
}

// ------------------------------------------------------------------ the user's paths

TEST_F (Faults, OutputPathsTheUserCannotWriteAreExit2BeforeTheWork)
{
  // -v: a load would print a line; one stderr line shows that the run stopped first.
  Outcome o = run ("pcl_subsym_detect", {b_, "-o", "", "-v"});
  expectUserError (o, "''", "not a valid output directory");
  o = run ("pcl_subsym_denoise", {b_, "--result", ref_dir_, "-o", "", "-v"});
  expectUserError (o, "''", "not a valid output file");
  o = run ("pcl_subsym_detect", {b_, "-o", "/proc/self", "-v"});
  expectUserError (o, "/proc/self", "cannot write into this directory (");
  o = run ("pcl_subsym_denoise", {b_, "--result", ref_dir_, "-o", "/proc/self/denoised.ply", "-v"});
  expectUserError (o, "/proc/self/denoised.ply", "cannot write (");
  o = run ("pcl_subsym_render", {b_, "-o", "/proc/self/picture.png"});
  expectUserError (o, "/proc/self/picture.png", "cannot write (");

  // Permissions: as root, the runs drop to nobody, whom root's directories refuse.
  const std::string ro = dir_->file ("read_only");
  fs::create_directories (ro);
  ::chmod (ro.c_str (), 0555);
  Limits nobody;
  nobody.unprivileged = true;
  o = run ("pcl_subsym_detect", {b_, "-o", ro, "-v"}, nobody);
  if (o.exit_code == kCannotDropRoot) {
    ::chmod (ro.c_str (), 0755);
    GTEST_SKIP () << "cannot run as an unprivileged user here";
  }
  expectUserError (o, ro, "cannot write into this directory (Permission denied)");
  expectUserError (run ("pcl_subsym_detect", {b_, "-o", "/", "-v"}, nobody), "/",
                   "cannot write into this directory (Permission denied)");
  expectUserError (run ("pcl_subsym_detect", {b_, "-o", ro + "/sub", "-v"}, nobody), ro + "/sub",
                   "cannot create output directory (Permission denied)");
  expectUserError (run ("pcl_subsym_denoise", {b_, "--result", ref_dir_, "-o", ro + "/denoised.ply", "-v"}, nobody),
                   ro + "/denoised.ply", "cannot write (Permission denied)");
  expectUserError (run ("pcl_subsym_features", {b_, "-o", ro, "-v"}, nobody), ro,
                   "cannot write into this directory (Permission denied)");
  EXPECT_TRUE (entries (ro).empty ());
  ::chmod (ro.c_str (), 0755);
}

TEST_F (Faults, ConfigAndSeedsMustBeSmallRegularFiles)
{
  const std::string out = dir_->file ("config_out");
  const std::string big = dir_->file ("big.json");
  {
    std::ofstream f (big);
  }
  fs::resize_file (big, 17u << 20);
  fs::create_directories (dir_->file ("config_dir.json"));
  expectUserError (run ("pcl_subsym_detect", {b_, "-o", out, "--config", "/dev/zero"}), "/dev/zero",
                   "not a regular file (a character device)");
  expectUserError (run ("pcl_subsym_detect", {b_, "-o", out, "--config", big}), big,
                   "too large for a configuration file (17825792 bytes, at most 16 MiB)");
  expectUserError (run ("pcl_subsym_detect", {b_, "-o", out, "--config", dir_->file ("config_dir.json")}),
                   dir_->file ("config_dir.json"), "not a regular file (a directory)");
  expectUserError (run ("pcl_subsym_detect", {b_, "-o", out, "--seeds", "/dev/zero"}), "/dev/zero",
                   "not a regular file (a character device)");
  expectUserError (run ("pcl_subsym_detect", {b_, "-o", out, "--seeds", big}), big, "too large for a seeds file");
  expectUserError (run ("pcl_subsym_denoise", {b_, "-o", dir_->file ("d.ply"), "--seeds", "/dev/urandom"}),
                   "/dev/urandom", "not a regular file (a character device)");
  EXPECT_FALSE (fs::exists (out));
  fs::remove (big);
}

TEST_F (Faults, NonRegularInputsFailFast)
{
  const std::string fifo = dir_->file ("fifo.pcd"), link = dir_->file ("link.pcd");
  ASSERT_EQ (::mkfifo (fifo.c_str (), 0644), 0);
  fs::create_symlink (fifo, link);
  const std::string out = dir_->file ("fifo_out");
  // A FIFO without a writer blocks its reader forever: the timeout catches a hang.
  const double timeout = 60;
  expectUserError (run ("pcl_subsym_detect", {fifo, "-o", out}, Limits (), timeout), fifo,
                   "not a regular file (a FIFO)");
  expectUserError (run ("pcl_subsym_detect", {link, "-o", out}, Limits (), timeout), link,
                   "not a regular file (a FIFO)");
  expectUserError (run ("pcl_subsym_features", {fifo, "-o", out}, Limits (), timeout), fifo,
                   "not a regular file (a FIFO)");
  expectUserError (run ("pcl_subsym_denoise", {fifo, "-o", dir_->file ("d.ply")}, Limits (), timeout), fifo,
                   "not a regular file (a FIFO)");
  expectUserError (run ("pcl_subsym_complete", {fifo, "-o", dir_->file ("c.ply")}, Limits (), timeout), fifo,
                   "not a regular file (a FIFO)");
  expectUserError (run ("pcl_subsym_transfer", {fifo, "--from", "1", "-o", dir_->file ("t.ply")}, Limits (), timeout),
                   fifo, "not a regular file (a FIFO)");
  expectUserError (run ("pcl_subsym_render", {fifo, "-o", dir_->file ("r.png")}, Limits (), timeout), fifo,
                   "not a regular file (a FIFO)");
  for (const char* device : {"/dev/zero", "/dev/urandom"})
    expectUserError (run ("pcl_subsym_detect", {device, "-o", out}, Limits (), timeout), device,
                     "not a regular file (a character device)");
  expectUserError (run ("pcl_subsym_detect", {b_, "-o", out, "--config", fifo}, Limits (), timeout), fifo,
                   "not a regular file (a FIFO)");
  expectUserError (run ("pcl_subsym_detect", {b_, "-o", out, "--seeds", fifo}, Limits (), timeout), fifo,
                   "not a regular file (a FIFO)");
  expectUserError (run ("pcl_subsym_render", {b_, "-o", dir_->file ("r.png"), "--graph", fifo}, Limits (), timeout),
                   fifo, "not a regular file (a FIFO)");
  // --result: a FIFO in place of labels.pcd or report.json.
  for (const char* name : {"labels.pcd", "report.json"}) {
    const std::string result = dir_->file (std::string ("fifo_result_") + name);
    fs::create_directories (result);
    restoreState (result, fresh_);
    fs::remove (result + "/" + name);
    ASSERT_EQ (::mkfifo ((result + "/" + name).c_str (), 0644), 0);
    expectUserError (
        run ("pcl_subsym_denoise", {b_, "--result", result, "-o", dir_->file ("d.ply")}, Limits (), timeout),
        result + "/" + name, "not a regular file (a FIFO)");
  }
  // A result without report.json is an unfinished one.
  const std::string unfinished = dir_->file ("unfinished");
  fs::create_directories (unfinished);
  restoreState (unfinished, fresh_);
  fs::remove (unfinished + "/report.json");
  expectUserError (run ("pcl_subsym_denoise", {b_, "--result", unfinished, "-o", dir_->file ("d.ply")}),
                   unfinished + "/report.json", "missing");
  EXPECT_FALSE (fs::exists (out));
  EXPECT_FALSE (fs::exists (dir_->file ("d.ply")));
}

// ------------------------------------------------------------------ pcl_subsym_render

TEST_F (Faults, RenderReadsThroughTheCheckedLoadersAndBoundsItsWork)
{
  const std::string png = dir_->file ("render.png");
  std::string random (5000, '\0');
  unsigned state = 12345;
  for (auto& c : random)
    c = static_cast<char> ((state = state * 1103515245u + 12345u) >> 16);
  const std::map<std::string, std::string> damaged = {
      {"random.pcd", random},
      {"prose.pcd", "It was the best of times, it was the worst of times, it was the age of wisdom.\n"},
      {"nul.pcd", std::string ("# .PCD v0.7\nVERSION 0.7\nFIELDS x y") + '\0' +
                      " z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\nWIDTH 2\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
                      "POINTS 2\nDATA ascii\n1 2 3\n4 5 6\n"},
      {"huge.ply", "ply\nformat binary_little_endian 1.0\nelement vertex 4611686018427387904\nproperty float x\n"
                   "property float y\nproperty float z\nend_header\n"}};
  for (const auto& [name, bytes] : damaged) {
    writeFile (dir_->file (name), bytes);
    const Outcome o = run ("pcl_subsym_render", {dir_->file (name), "-o", png}, Limits (), 60);
    expectUserError (o, dir_->file (name), "");
  }
  for (const char* size : {"1e6", "0", "65", "-3"})
    expectUserError (run ("pcl_subsym_render", {b_, "-o", png, "--point-size", size}), "option '--point-size'", "");
  for (const char* size : {"100000x100", "10x10", "100x100x", "-5x100", "x", "400"})
    expectUserError (run ("pcl_subsym_render", {b_, "-o", png, "--size", size}), std::string ("--size ") + size, "");
  EXPECT_FALSE (fs::exists (png));

  // The largest splats finish; a graph point far outside the picture costs nothing.
  Outcome o = run ("pcl_subsym_render", {b_, "-o", png, "--size", "400x300", "--point-size", "64"}, Limits (), 120);
  EXPECT_EQ (o.exit_code, 0) << describe (o);
  writeFile (dir_->file ("far.json"),
             R"({"nodes": [{"id": 0, "position": [0, 0, 0]}, {"id": 1, "position": [1e30, 1e30, 0]}],)"
             R"( "edges": [{"id": 0, "source": 0, "target": 1, "kind": 1, "curvature": 1, "length": 1,)"
             R"( "polyline": [[0, 0, 0], [1e30, 1e30, 0]]}]})");
  o = run ("pcl_subsym_render", {b_, "-o", png, "--size", "400x300", "--graph", dir_->file ("far.json")}, Limits (),
           60);
  EXPECT_EQ (o.exit_code, 0) << describe (o);
  writeFile (dir_->file ("not_graph.json"), R"({"nodes": 3})");
  o = run ("pcl_subsym_render", {b_, "-o", png, "--graph", dir_->file ("not_graph.json")});
  expectUserError (o, dir_->file ("not_graph.json"), "not a feature graph");
}

// ------------------------------------------------------------------ memory

TEST_F (Faults, OutOfMemoryIsAnInternalErrorNotACrash)
{
  // 256 MiB of address space runs the tool but not a 8192 x 8192 canvas (470 MB).
  Limits tight;
  tight.address_space = 256u << 20;
  const std::string png = dir_->file ("huge.png");
  Outcome o = run ("pcl_subsym_render", {b_, "-o", dir_->file ("small.png"), "--size", "400x300"}, tight);
  ASSERT_EQ (o.exit_code, 0) << "the limit is too tight for the tool itself: " << describe (o);
  fs::remove (dir_->file ("small.png"));
  o = run ("pcl_subsym_render", {b_, "-o", png, "--size", "8192x8192"}, tight);
  EXPECT_EQ (o.exit_code, 1) << describe (o);
  EXPECT_EQ (o.err, "error: internal: out of memory\n");
  // A header that claims a billion values a point: refused or out of memory, never a crash.
  const std::string claim = dir_->file ("claim.pcd");
  writeFile (claim, "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1000000000 1 1\n"
                    "WIDTH 30\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 30\nDATA binary\n" +
                        std::string (30 * 12, '\0'));
  for (const char* tool : {"pcl_subsym_detect", "pcl_subsym_render"}) {
    o = run (tool, {claim, "-o", std::string (tool) == "pcl_subsym_render" ? png : dir_->file ("claim_out")}, tight);
    EXPECT_TRUE (o.exit_code == 1 || o.exit_code == 2) << tool << ": " << describe (o);
    EXPECT_EQ (o.err.rfind ("error: ", 0), 0u) << tool << ": " << describe (o);
    EXPECT_EQ (std::count (o.err.begin (), o.err.end (), '\n'), 1) << tool << ": " << describe (o);
  }
  EXPECT_FALSE (fs::exists (png));
  EXPECT_FALSE (fs::exists (dir_->file ("claim_out")));
}
