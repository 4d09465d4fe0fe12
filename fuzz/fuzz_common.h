/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * Shared pieces of the libFuzzer harnesses: a scratch file per process for the loaders
 * that take a path, the rule that tells correct rejections from findings, and how the
 * cloud harnesses run loadCloud.
 */
#pragma once

#include <pcl_subsym/io/cloud_io.h>

#include <pcl/console/print.h>

#include <omp.h>

#include <cxxabi.h>
#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <fstream>
#include <new>
#include <string>
#include <typeinfo>

namespace pcl_subsym_fuzz
{

/** \brief Print what went wrong and abort, so libFuzzer saves the input as a crash
  * artifact. */
[[noreturn]] inline void
finding (const std::string& what)
{
  std::fprintf (stderr, "==FINDING== %s\n", what.c_str ());
  std::fflush (stderr);
  std::abort ();
}

/** \brief The demangled dynamic type of an exception, for the report. */
inline std::string
typeName (const std::type_info& t)
{
  int status = 0;
  char* name = abi::__cxa_demangle (t.name (), nullptr, nullptr, &status);
  const std::string out = status == 0 && name ? name : t.name ();
  std::free (name);
  return out;
}

/** \brief True when PCL_SUBSYM_FUZZ_VERBOSE is set: each call then says whether it
  * accepted or rejected the input (to check a seed corpus, or to triage a reproducer:
  * `PCL_SUBSYM_FUZZ_VERBOSE=1 fuzz_pcd FILE`). */
inline bool
verbose ()
{
  static const bool on = std::getenv ("PCL_SUBSYM_FUZZ_VERBOSE") != nullptr;
  return on;
}

/** \brief The message of the exception p. */
inline std::string
message (const std::exception_ptr& p)
{
  try {
    std::rethrow_exception (p);
  }
  catch (const std::exception& e) {
    return e.what ();
  }
  catch (...) {
    return "?";
  }
}

/** \brief True when the exception p is an E (or derived from it). */
template <typename E>
bool
isA (const std::exception_ptr& p)
{
  try {
    std::rethrow_exception (p);
  }
  catch (const E&) {
    return true;
  }
  catch (...) {
    return false;
  }
}

/** \brief Run f; the exception types listed are how the API rejects bad input and pass
  * silently, anything else escaping is a finding. std::bad_alloc is always a finding:
  * a loader must check the sizes a file announces before it allocates for them.
  * \param[in] label what f calls, for the report */
template <typename... Accepted, typename F>
bool
expect (const char* label, F&& f)
{
  try {
    f ();
    if (verbose ())
      std::fprintf (stderr, "%s: accepted\n", label);
    return true;
  }
  catch (const std::bad_alloc& e) {
    finding (std::string (label) + ": std::bad_alloc escaped (an allocation sized by the input): " + e.what ());
  }
  catch (...) {
    const std::exception_ptr p = std::current_exception ();
    if ((isA<Accepted> (p) || ...)) {
      if (verbose ())
        std::fprintf (stderr, "%s: rejected: %s\n", label, message (p).c_str ());
      return false;
    }
    try {
      std::rethrow_exception (p);
    }
    catch (const std::exception& e) {
      finding (std::string (label) + ": undocumented exception " + typeName (typeid (e)) + " escaped: " + e.what ());
    }
    catch (...) {
      finding (std::string (label) + ": an exception that is not a std::exception escaped");
    }
  }
}

/** \brief A file under $TMPDIR (or /tmp) named with a fixed extension and this process's
  * id, rewritten with each input and removed when the process ends. The loaders pick
  * the format by extension, and parallel fuzzing jobs must not share a file. */
class ScratchFile
{
public:
  explicit ScratchFile (const std::string& extension)
  {
    const char* dir = std::getenv ("TMPDIR");
    path_ = std::string (dir && *dir ? dir : "/tmp") + "/pcl_subsym_fuzz_" + std::to_string (::getpid ()) + extension;
  }
  ~ScratchFile () { std::remove (path_.c_str ()); }
  ScratchFile (const ScratchFile&) = delete;
  ScratchFile&
  operator= (const ScratchFile&) = delete;

  /** \brief Replace the file's contents with the input; returns the path. */
  const std::string&
  write (const std::uint8_t* data, std::size_t size)
  {
    std::ofstream out (path_, std::ios::binary | std::ios::trunc);
    out.write (reinterpret_cast<const char*> (data), static_cast<std::streamsize> (size));
    out.close ();
    if (!out)
      finding ("harness: cannot write the scratch file " + path_);
    return path_;
  }

  /** \brief Remove the file (between inputs, so none outlives a run). */
  void
  remove () const
  {
    std::remove (path_.c_str ());
  }

  const std::string&
  path () const
  {
    return path_;
  }

private:
  std::string path_;
};

/** \brief Silence PCL's console messages: every rejected input prints some, and the
  * terminal output would dominate the time per input. */
inline void
quietPcl ()
{
  pcl::console::setVerbosityLevel (pcl::console::L_ALWAYS);
}

/** \brief LLVMFuzzerInitialize of the harnesses that load clouds: PCL quiet, and one
  * OpenMP thread: the fuzzer runs one input at a time, and a thread pool per input only
  * costs time (and hides which thread faulted). */
inline void
initialiseCloudHarness ()
{
  quietPcl ();
  omp_set_num_threads (1);
}

/** \brief loadCloud of path on one thread; InputError is the documented rejection, and
  * check (called with the LoadedCloud) tests what loadCloud returned for a file it accepts.
  * \return whether loadCloud accepted the file */
template <typename F>
bool
expectLoadCloud (const std::string& path, F&& check)
{
  pcl_subsym::LoadOptions options;
  options.threads = 1;
  return expect<pcl_subsym::InputError> ("loadCloud", [&] { check (pcl_subsym::loadCloud (path, options)); });
}

} // namespace pcl_subsym_fuzz
