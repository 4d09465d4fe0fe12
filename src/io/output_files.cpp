/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * OutputFiles: temporaries beside their targets, every byte checked and flushed, renamed
 * into place in the order of the completion rule, a lock per output directory.
 */
#include <pcl_subsym/io/output_files.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include <fcntl.h>
#include <signal.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

namespace fs = std::filesystem;

namespace pcl_subsym
{

std::string
fileKind (mode_t mode)
{
  if (S_ISDIR (mode))
    return "a directory";
  if (S_ISFIFO (mode))
    return "a FIFO";
  if (S_ISCHR (mode))
    return "a character device";
  if (S_ISBLK (mode))
    return "a block device";
  if (S_ISSOCK (mode))
    return "a socket";
  return "a special file";
}

namespace
{

/** The lock file of an output directory (a dot file, removed when the run ends). */
const char* const kLockName = ".pcl_subsym.lock";

std::string
errorText (int e)
{
  return std::strerror (e);
}

std::string
lowerExtension (const std::string& path)
{
  std::string ext = fs::path (path).extension ().string ();
  std::transform (ext.begin (), ext.end (), ext.begin (), [] (unsigned char c) { return std::tolower (c); });
  return ext;
}

/** An output target must be absent or a regular file (through symlinks): renaming over a
  * directory fails half way through a commit, over a device replaces the device node. */
void
checkTarget (const std::string& final_path)
{
  struct stat st;
  if (::stat (final_path.c_str (), &st) == 0) {
    if (!S_ISREG (st.st_mode))
      throw OutputError (final_path, "exists and is not a regular file (" + fileKind (st.st_mode) + ")");
    return;
  }
  const int e = errno;
  if (e == ENOENT || (::lstat (final_path.c_str (), &st) == 0 && S_ISLNK (st.st_mode)))
    return; // missing, or a symlink that leads nowhere: the rename replaces the link
  throw OutputError (final_path, "cannot write (" + errorText (e) + ")");
}

bool
processAlive (long pid)
{
  return pid > 0 && (::kill (static_cast<pid_t> (pid), 0) == 0 || errno == EPERM);
}

/** The pid in name when name is stem.tmp.<pid>.ext (OutputFiles' temporaries), else 0. */
long
temporaryPid (const std::string& name, const std::string& stem, const std::string& ext)
{
  const std::string head = stem + ".tmp.";
  if (name.size () <= head.size () + ext.size () || name.compare (0, head.size (), head) != 0 ||
      name.compare (name.size () - ext.size (), ext.size (), ext) != 0)
    return 0;
  const std::string digits = name.substr (head.size (), name.size () - head.size () - ext.size ());
  if (digits.empty () || digits.size () > 9 ||
      !std::all_of (digits.begin (), digits.end (), [] (unsigned char c) { return std::isdigit (c); }))
    return 0;
  return std::stol (digits);
}

/** Write all of text to fd; 0 or the errno of the failure (a short write at a file size
  * limit is followed by one that fails with EFBIG). */
int
writeAll (int fd, const char* data, std::size_t size)
{
  while (size > 0) {
    const ssize_t n = ::write (fd, data, size);
    if (n < 0) {
      if (errno == EINTR)
        continue;
      return errno;
    }
    data += n;
    size -= static_cast<std::size_t> (n);
  }
  return 0;
}

/** Flush a file to the disk: 0 or the errno (a delayed ENOSPC or EIO shows here). */
int
syncFile (const std::string& path)
{
  const int fd = ::open (path.c_str (), O_RDONLY | O_CLOEXEC);
  if (fd < 0)
    return errno;
  int e = ::fsync (fd) == 0 ? 0 : errno;
  if (e == EINVAL || e == EROFS)
    e = 0; // a file system without fsync (a pipe-like special file system): nothing to flush
  if (::close (fd) != 0 && e == 0)
    e = errno;
  return e;
}

/** Why the system refuses a file's bytes after a writer failed: ask for size_hint bytes
  * (at least one more than the file has) and return the errno (ENOSPC, EFBIG, EDQUOT…),
  * or 0 when the space is there (the writer failed for another reason). */
int
diagnoseWrite (const std::string& path, std::uintmax_t size_hint)
{
  const int fd = ::open (path.c_str (), O_WRONLY | O_CLOEXEC);
  if (fd < 0)
    return errno;
  struct stat st;
  off_t have = ::fstat (fd, &st) == 0 ? st.st_size : 0;
  const off_t want = std::max<off_t> (have + 1, size_hint ? static_cast<off_t> (size_hint) : have + (1 << 20));
  int e = ::posix_fallocate (fd, 0, want);
  if (e == EINVAL || e == EOPNOTSUPP) {
    // No fallocate here: write zeros to the same size instead.
    e = 0;
    std::vector<char> zeros (1 << 16, 0);
    if (::lseek (fd, have, SEEK_SET) < 0)
      e = errno;
    while (e == 0 && have < want) {
      const std::size_t n =
          static_cast<std::size_t> (std::min<off_t> (want - have, static_cast<off_t> (zeros.size ())));
      e = writeAll (fd, zeros.data (), n);
      have += static_cast<off_t> (n);
    }
  }
  if (e == 0 && ::fsync (fd) != 0 && errno != EINVAL)
    e = errno;
  ::close (fd);
  return e;
}

/** Read up to max bytes from the start of a file. */
std::string
readHead (const std::string& path, std::size_t max)
{
  std::ifstream in (path, std::ios::binary);
  std::string head (max, '\0');
  in.read (&head[0], static_cast<std::streamsize> (max));
  head.resize (static_cast<std::size_t> (in.gcount ()));
  return head;
}

/** The header's lines (up to and including the line starting with last_key) and the byte
  * offset after them; false when no such line is in head. */
bool
headerLines (const std::string& head, const std::string& last_key, std::vector<std::vector<std::string>>& lines,
             std::size_t& end)
{
  std::size_t pos = 0;
  while (pos < head.size ()) {
    const std::size_t nl = head.find ('\n', pos);
    if (nl == std::string::npos)
      return false;
    std::istringstream words (head.substr (pos, nl - pos));
    std::vector<std::string> line;
    for (std::string w; words >> w;)
      line.push_back (w);
    pos = nl + 1;
    if (!line.empty ())
      lines.push_back (line);
    if (!line.empty () && line[0] == last_key) {
      end = pos;
      return true;
    }
  }
  return false;
}

bool
toNumber (const std::string& s, std::uintmax_t& n)
{
  if (s.empty () || s.size () > 19 ||
      !std::all_of (s.begin (), s.end (), [] (unsigned char c) { return std::isdigit (c); }))
    return false;
  n = std::stoull (s);
  return true;
}

/** Bytes of a binary PCD file as its header announces them; 0 when it cannot tell. */
std::uintmax_t
expectedPcdSize (const std::string& path, const std::string& head, std::string& problem)
{
  std::vector<std::vector<std::string>> lines;
  std::size_t end = 0;
  if (!headerLines (head, "DATA", lines, end)) {
    problem = "the PCD header is incomplete";
    return 0;
  }
  std::vector<std::uintmax_t> sizes, counts;
  std::uintmax_t points = 0;
  std::string data;
  for (const auto& l : lines) {
    std::vector<std::uintmax_t>* into = l[0] == "SIZE" ? &sizes : l[0] == "COUNT" ? &counts : nullptr;
    for (std::size_t i = 1; into && i < l.size (); ++i) {
      std::uintmax_t v = 0;
      if (!toNumber (l[i], v))
        return 0;
      into->push_back (v);
    }
    if (l[0] == "POINTS" && (l.size () < 2 || !toNumber (l[1], points)))
      return 0;
    if (l[0] == "DATA" && l.size () > 1)
      data = l[1];
  }
  if (counts.empty ())
    counts.assign (sizes.size (), 1);
  if (counts.size () != sizes.size ())
    return 0;
  std::uintmax_t row = 0;
  for (std::size_t i = 0; i < sizes.size (); ++i)
    row += sizes[i] * counts[i];
  if (data == "binary")
    return end + points * row;
  if (data == "binary_compressed") {
    std::uint32_t compressed = 0;
    std::ifstream in (path, std::ios::binary);
    in.seekg (static_cast<std::streamoff> (end));
    if (!in.read (reinterpret_cast<char*> (&compressed), 4)) {
      problem = "the compressed PCD data is missing";
      return 0;
    }
    return end + 8 + compressed;
  }
  return 0; // ascii: checked by its last byte
}

/** Bytes of a binary PLY file as its header announces them; 0 when it cannot tell. */
std::uintmax_t
expectedPlySize (const std::string& head, std::string& problem)
{
  std::vector<std::vector<std::string>> lines;
  std::size_t end = 0;
  if (!headerLines (head, "end_header", lines, end)) {
    problem = "the PLY header is incomplete";
    return 0;
  }
  static const std::map<std::string, std::uintmax_t> type_size = {
      {"char", 1},  {"uchar", 1},   {"int8", 1},   {"uint8", 1},  {"short", 2}, {"ushort", 2},
      {"int16", 2}, {"uint16", 2},  {"int", 4},    {"uint", 4},   {"int32", 4}, {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  bool binary = false;
  std::uintmax_t total = end, count = 0;
  for (const auto& l : lines) {
    if (l[0] == "format")
      binary = l.size () > 1 && l[1].rfind ("binary", 0) == 0;
    else if (l[0] == "element") {
      if (l.size () < 3 || !toNumber (l[2], count))
        return 0;
    }
    else if (l[0] == "property" && l.size () >= 3) {
      if (l[1] == "list") {
        if (count > 0)
          return 0; // rows of varying length
        continue;
      }
      const auto t = type_size.find (l[1]);
      if (t == type_size.end ())
        return 0;
      total += count * t->second;
    }
  }
  return binary ? total : 0;
}

/** "" when the file at path holds all that its format says it should, else what is wrong
  * (a writer that lost bytes without saying so: PCL's PLY writer does not check its
  * stream). */
std::string
checkComplete (const std::string& path)
{
  struct stat st;
  if (::stat (path.c_str (), &st) != 0)
    return "the file is gone";
  const auto size = static_cast<std::uintmax_t> (st.st_size);
  if (size == 0)
    return "the file is empty";
  const std::string ext = lowerExtension (path);
  std::string problem;
  std::uintmax_t expected = 0;
  if (ext == ".pcd" || ext == ".ply") {
    const std::string head = readHead (path, 1 << 16);
    expected = ext == ".pcd" ? expectedPcdSize (path, head, problem) : expectedPlySize (head, problem);
    if (!problem.empty ())
      return problem;
    if (expected == 0) {
      // Text data: complete rows end with a newline.
      std::ifstream in (path, std::ios::binary);
      in.seekg (-1, std::ios::end);
      if (in.get () != '\n')
        return "the last row is cut";
      return "";
    }
  }
  else if (ext == ".png") {
    static const char iend[] = {0, 0, 0, 0, 'I', 'E', 'N', 'D', '\xae', '\x42', '\x60', '\x82'};
    std::ifstream in (path, std::ios::binary);
    char tail[12] = {};
    if (size < 20 || !in.seekg (-12, std::ios::end) || !in.read (tail, 12) || !std::equal (tail, tail + 12, iend))
      return "the PNG has no end chunk";
    return "";
  }
  // Shorter is a lost write; longer is allowed (PCL's PCD writer for blobs leaves the
  // padding of its memory map at the end).
  if (expected && size < expected)
    return "the file has " + std::to_string (size) + " bytes, its header announces " + std::to_string (expected);
  return "";
}

/** fsync the directory so the renames survive a crash; a failure here changes nothing. */
void
syncDirectory (const std::string& dir)
{
  const int fd = ::open (dir.c_str (), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    ::fsync (fd);
    ::close (fd);
  }
}

} // namespace

OutputFiles::~OutputFiles ()
{
  if (!committed_)
    for (const auto& f : files_)
      ::unlink (f.tmp.c_str ());
  if (lock_fd_ >= 0) {
    // Unlinked before it is released: a run that opened it meanwhile sees its file
    // replaced once it gets the lock, and takes the new one (lockDirectory).
    ::unlink (lock_path_.c_str ());
    ::close (lock_fd_);
  }
  if (committed_)
    return;
  std::error_code ec;
  for (auto it = created_dirs_.rbegin (); it != created_dirs_.rend (); ++it)
    if (fs::is_directory (*it, ec) && fs::is_empty (*it, ec))
      fs::remove (*it, ec);
}

void
OutputFiles::makeDirectory (const std::string& dir)
{
  if (dir.empty ())
    throw OutputError (dir, "not a valid output directory (an empty name)");
  std::error_code ec;
  if (fs::exists (dir, ec)) {
    if (!fs::is_directory (dir, ec))
      throw OutputError (dir, "output path exists and is not a directory");
  }
  else {
    // Remember every level we create, outermost first, to undo on failure.
    std::vector<fs::path> missing;
    for (fs::path p = fs::absolute (dir, ec); !p.empty () && !fs::exists (p, ec); p = p.parent_path ()) {
      missing.push_back (p);
      if (p == p.parent_path ())
        break;
    }
    if (!fs::create_directories (dir, ec) && ec)
      throw OutputError (dir, "cannot create output directory (" + ec.message () + ")");
    for (auto it = missing.rbegin (); it != missing.rend (); ++it)
      created_dirs_.push_back (it->string ());
  }
  lockDirectory (dir);
}

void
OutputFiles::lockDirectory (const std::string& dir)
{
  const std::string lock = (fs::path (dir) / kLockName).string ();
  for (int attempt = 0; attempt < 16; ++attempt) {
    const int fd = ::open (lock.c_str (), O_RDWR | O_CREAT | O_CLOEXEC, 0666);
    if (fd < 0)
      throw OutputError (dir, "cannot write into this directory (" + errorText (errno) + ")");
    if (::flock (fd, LOCK_EX | LOCK_NB) != 0) {
      const int e = errno;
      if (e == EWOULDBLOCK) {
        char buffer[32] = {};
        const ssize_t n = ::pread (fd, buffer, sizeof (buffer) - 1, 0);
        std::string pid = n > 0 ? std::string (buffer, static_cast<std::size_t> (n)) : std::string ();
        pid.erase (std::remove_if (pid.begin (), pid.end (), [] (unsigned char c) { return !std::isdigit (c); }),
                   pid.end ());
        ::close (fd);
        throw OutputError (dir, "another pcl_subsym run is writing here" + (pid.empty () ? "" : " (pid " + pid + ")"));
      }
      ::close (fd);
      if (e == ENOLCK || e == EOPNOTSUPP || e == EINVAL)
        return; // a file system without locks: run unprotected, as before
      throw OutputError (dir, "cannot lock the directory (" + errorText (e) + ")");
    }
    struct stat held, now;
    if (::fstat (fd, &held) == 0 && ::stat (lock.c_str (), &now) == 0 && held.st_dev == now.st_dev &&
        held.st_ino == now.st_ino) {
      const std::string pid = std::to_string (::getpid ()) + "\n";
      if (::ftruncate (fd, 0) == 0 && ::pwrite (fd, pid.data (), pid.size (), 0) < 0) {
        // The pid only makes the other run's message more helpful.
      }
      lock_fd_ = fd;
      lock_path_ = lock;
      lock_dir_ = dir;
      return;
    }
    ::close (fd); // the run that held it has ended and removed it: lock the new file
  }
  throw OutputError (dir, "another pcl_subsym run is writing here");
}

void
OutputFiles::removeStaleTemporaries (const std::string& dir, const std::string& stem, const std::string& ext) const
{
  std::error_code ec;
  const bool locked = !lock_dir_.empty () && fs::equivalent (dir, lock_dir_, ec);
  for (fs::directory_iterator it (dir, ec), end; !ec && it != end; it.increment (ec)) {
    const long pid = temporaryPid (it->path ().filename ().string (), stem, ext);
    // With the directory's lock no other run writes here; without it, only the
    // temporaries of runs that are gone are theirs no longer.
    if (pid > 0 && (locked || pid == ::getpid () || !processAlive (pid)))
      ::unlink (it->path ().c_str ());
  }
}

std::string
OutputFiles::path (const std::string& final_path, bool marker)
{
  for (auto& f : files_)
    if (f.final == final_path) {
      f.marker = f.marker || marker;
      return f.tmp;
    }
  if (final_path.empty ())
    throw OutputError (final_path, "not a valid output file (an empty name)");
  const fs::path p (final_path);
  if (!p.has_filename () || p.filename () == "." || p.filename () == "..")
    throw OutputError (final_path, "not a file name");
  const fs::path parent = p.has_parent_path () ? p.parent_path () : fs::path (".");
  std::error_code ec;
  if (!fs::is_directory (parent, ec))
    throw OutputError (final_path, "output directory '" + parent.string () + "' does not exist");
  checkTarget (final_path);
  const std::string stem = p.stem ().string (), ext = p.extension ().string ();
  removeStaleTemporaries (parent.string (), stem, ext);
  // name.tmp.<pid>.ext keeps the extension, which PCL's writers dispatch on. Created now,
  // so that a directory we cannot write into fails the run before its work.
  const std::string tmp = (parent / (stem + ".tmp." + std::to_string (::getpid ()) + ext)).string ();
  int fd = ::open (tmp.c_str (), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0 && errno == EEXIST && ::unlink (tmp.c_str ()) == 0)
    fd = ::open (tmp.c_str (), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
  if (fd < 0)
    throw OutputError (final_path, "cannot write (" + errorText (errno) + ")");
  ::close (fd);
  File f;
  f.tmp = tmp;
  f.final = final_path;
  f.marker = marker;
  files_.push_back (f);
  return tmp;
}

OutputFiles::File&
OutputFiles::file (const std::string& final_path)
{
  path (final_path);
  for (auto& f : files_)
    if (f.final == final_path)
      return f;
  throw PreconditionError ("OutputFiles: " + final_path + " not registered");
}

void
OutputFiles::write (const std::string& final_path, const std::function<bool (const std::string&)>& writer,
                    std::uintmax_t size_hint)
{
  File& f = file (final_path);
  f.written = false;
  bool ok = false;
  std::string problem;
  try {
    ok = writer (f.tmp);
  }
  catch (const std::bad_alloc&) {
    throw;
  }
  catch (const Error&) {
    throw; // our own reason (writeLas refusing what it cannot store) says more
  }
  catch (const std::exception& e) {
    // PCL's PCD writer throws pcl::IOException when it cannot open or allocate the file.
    problem = e.what ();
  }
  if (ok)
    problem = checkComplete (f.tmp);
  else if (problem.empty ())
    problem = "the writer failed";
  int e = problem.empty () ? syncFile (f.tmp) : diagnoseWrite (f.tmp, size_hint);
  if (e)
    throw OutputError (final_path, "cannot write (" + errorText (e) + ")");
  if (!problem.empty ())
    throw StageError ("cannot write " + final_path + ": " + problem);
  f.written = true;
}

void
OutputFiles::writeText (const std::string& final_path, const std::string& text)
{
  File& f = file (final_path);
  f.written = false;
  const int fd = ::open (f.tmp.c_str (), O_WRONLY | O_TRUNC | O_CLOEXEC);
  int e = fd < 0 ? errno : writeAll (fd, text.data (), text.size ());
  if (fd >= 0 && e == 0 && ::fsync (fd) != 0 && errno != EINVAL)
    e = errno;
  if (fd >= 0 && ::close (fd) != 0 && e == 0)
    e = errno;
  if (e)
    throw OutputError (final_path, "cannot write (" + errorText (e) + ")");
  f.written = true;
}

void
OutputFiles::adopt (const std::string& written_path, const std::string& final_path)
{
  File f;
  f.tmp = written_path;
  f.final = final_path;
  f.written = true;
  // In files_ before the flush, so that the file is deleted with the others if it fails.
  files_.push_back (f);
  if (const int e = syncFile (written_path))
    throw OutputError (written_path, "cannot write (" + errorText (e) + ")");
}

void
OutputFiles::removeOnCommit (const std::string& final_path)
{
  removed_.push_back (final_path);
}

void
OutputFiles::commit ()
{
  // Everything that can fail without changing the directory comes first.
  for (const auto& f : files_) {
    if (!f.written)
      throw PreconditionError ("internal: " + f.final + " was never written");
    checkTarget (f.final);
  }
  const auto remove = [] (const std::string& path) {
    struct stat st;
    if (::lstat (path.c_str (), &st) == 0 && (S_ISREG (st.st_mode) || S_ISLNK (st.st_mode)) &&
        ::unlink (path.c_str ()) != 0 && errno != ENOENT)
      throw OutputError (path, "cannot replace (" + errorText (errno) + ")");
  };
  // The old marker goes first: from here until the new one is in place the directory
  // says "incomplete", which is true.
  for (const auto& f : files_)
    if (f.marker)
      remove (f.final);
  for (const auto& r : removed_)
    remove (r);
  for (int pass = 0; pass < 2; ++pass)
    for (const auto& f : files_)
      if (f.marker == (pass == 1) && ::rename (f.tmp.c_str (), f.final.c_str ()) != 0)
        throw OutputError (f.final, "cannot replace (" + errorText (errno) + ")");
  committed_ = true;
  std::vector<std::string> dirs;
  for (const auto& f : files_) {
    const fs::path p (f.final);
    const std::string dir = p.has_parent_path () ? p.parent_path ().string () : ".";
    if (std::find (dirs.begin (), dirs.end (), dir) == dirs.end ())
      dirs.push_back (dir);
  }
  for (const auto& d : dirs)
    syncDirectory (d);
}

void
appendToFile (const std::string& path, const char* data, std::size_t size)
{
  const int fd = ::open (path.c_str (), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0666);
  int e = fd < 0 ? errno : writeAll (fd, data, size);
  if (fd >= 0 && ::close (fd) != 0 && e == 0)
    e = errno;
  if (e)
    throw OutputError (path, "cannot write (" + errorText (e) + ")");
}

} // namespace pcl_subsym
