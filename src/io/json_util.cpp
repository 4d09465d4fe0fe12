#include <pcl_subsym/io/json_util.h>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <unordered_set>
#include <vector>

namespace pcl_subsym
{
namespace json
{

using nlohmann::ordered_json;

namespace
{

/** Deeper documents are refused (a file of ours nests five levels). */
constexpr int kMaxDepth = 256;

/** A char iterator over the text that records how far the parser has read, so that the
  * errors nlohmann reports without a position (a number out of range) and ours (from the
  * parse callback) can say where they are. */
class TrackingIterator
{
public:
  using iterator_category = std::forward_iterator_tag;
  using value_type = char;
  using difference_type = std::ptrdiff_t;
  using pointer = const char*;
  using reference = const char&;

  TrackingIterator (const char* p, const char** furthest) : p_ (p), furthest_ (furthest) {}

  reference
  operator* () const
  {
    return *p_;
  }
  TrackingIterator&
  operator++ ()
  {
    ++p_;
    if (p_ > *furthest_)
      *furthest_ = p_;
    return *this;
  }
  TrackingIterator
  operator++ (int)
  {
    TrackingIterator before = *this;
    ++*this;
    return before;
  }
  bool
  operator== (const TrackingIterator& o) const
  {
    return p_ == o.p_;
  }
  bool
  operator!= (const TrackingIterator& o) const
  {
    return p_ != o.p_;
  }

private:
  const char* p_;
  const char** furthest_;
};

/** "line L, column C: " of the character at offset (1-based, columns in bytes). */
std::string
where (const std::string& text, std::size_t offset)
{
  std::size_t line = 1, col = 1;
  for (std::size_t i = 0; i < offset && i < text.size (); ++i) {
    if (text[i] == '\n') {
      ++line;
      col = 1;
    }
    else
      ++col;
  }
  return "line " + std::to_string (line) + ", column " + std::to_string (col) + ": ";
}

/** nlohmann's parse_error text without its "[json.exception…] parse error at line L,
  * column C: " head (we say where ourselves), and the "last read: '…'" excerpt cut to
  * its end, so that an unterminated megabyte string does not make a megabyte message. */
std::string
parseErrorDetail (const std::string& what)
{
  std::string detail = what;
  const std::size_t head = what.find ("parse error");
  if (head != std::string::npos) {
    const std::size_t colon = what.find (": ", head);
    if (colon != std::string::npos)
      detail = what.substr (colon + 2);
  }
  const std::string tag = "last read: '";
  const std::size_t open = detail.find (tag);
  if (open != std::string::npos) {
    const std::size_t begin = open + tag.size ();
    const std::size_t close = detail.rfind ('\'');
    constexpr std::size_t kKeep = 40;
    if (close != std::string::npos && close > begin && close - begin > kKeep) {
      std::size_t from = close - kKeep;
      while (from < close && (static_cast<unsigned char> (detail[from]) & 0xC0) == 0x80)
        ++from; // not inside a UTF-8 sequence
      detail = detail.substr (0, begin) + "..." + detail.substr (from);
    }
  }
  return detail;
}

/** The number that ends at or just before offset (the parser reads one character past a
  * number) has a non-zero digit before its exponent: a double that read as 0 came from
  * a value too small for a double (1e-400), not from a zero. */
bool
underflows (const std::string& text, std::size_t offset)
{
  const auto part = [] (char c) {
    return (c >= '0' && c <= '9') || c == '.' || c == 'e' || c == 'E' || c == '+' || c == '-';
  };
  std::size_t end = std::min (offset, text.size ());
  if (end > 0 && !part (text[end - 1]))
    --end;
  std::size_t start = end;
  while (start > 0 && part (text[start - 1]))
    --start;
  for (std::size_t i = start; i < end && text[i] != 'e' && text[i] != 'E'; ++i)
    if (text[i] >= '1' && text[i] <= '9')
      return true;
  return false;
}

[[noreturn]] void
mismatch (const char* want, const ordered_json& got)
{
  throw Error (std::string ("expected ") + want + ", found " + typeName (got));
}

void
dumpTo (std::string& out, const ordered_json& v, int indent, int depth)
{
  const auto newline = [&] (int d) {
    if (indent < 0)
      return;
    out += '\n';
    out.append (static_cast<std::size_t> (indent) * static_cast<std::size_t> (d), ' ');
  };
  const auto scalar = [&] (const ordered_json& s) {
    out += s.dump (-1, ' ', false, ordered_json::error_handler_t::replace);
  };
  if (v.is_array ()) {
    if (v.empty ()) {
      out += "[]";
      return;
    }
    bool flat = v.size () <= 16;
    for (const auto& e : v)
      flat = flat && (e.is_number () || e.is_null () || e.is_boolean ());
    if (flat) {
      // Numbers, booleans and nulls only: no comma but the separators.
      const std::string one_line = v.dump ();
      for (const char c : one_line) {
        out += c;
        if (c == ',' && indent >= 0)
          out += ' ';
      }
      return;
    }
    out += '[';
    bool first = true;
    for (const auto& e : v) {
      if (!first)
        out += ',';
      first = false;
      newline (depth + 1);
      dumpTo (out, e, indent, depth + 1);
    }
    newline (depth);
    out += ']';
    return;
  }
  if (v.is_object ()) {
    if (v.empty ()) {
      out += "{}";
      return;
    }
    out += '{';
    bool first = true;
    for (auto it = v.begin (); it != v.end (); ++it) {
      if (!first)
        out += ',';
      first = false;
      newline (depth + 1);
      scalar (ordered_json (it.key ()));
      out += indent >= 0 ? ": " : ":";
      dumpTo (out, it.value (), indent, depth + 1);
    }
    newline (depth);
    out += '}';
    return;
  }
  scalar (v);
}

} // namespace

ordered_json
parse (const std::string& text)
{
  if (text.compare (0, 3, "\xEF\xBB\xBF") == 0) // nlohmann would skip it
    throw Error (where (text, 0) + "unexpected byte order mark (the file must be plain UTF-8)");
  const char* begin = text.data ();
  const char* furthest = begin;
  // The position of the last character the parser read.
  const auto here = [&] {
    return where (text, furthest > begin ? static_cast<std::size_t> (furthest - begin) - 1 : 0);
  };
  // Keys seen in each object being read, innermost last.
  std::vector<std::unordered_set<std::string>> keys;
  const ordered_json::parser_callback_t check = [&] (int depth, ordered_json::parse_event_t event,
                                                     ordered_json& parsed) {
    switch (event) {
    case ordered_json::parse_event_t::object_start:
    case ordered_json::parse_event_t::array_start:
    case ordered_json::parse_event_t::value:
      if (depth > kMaxDepth)
        throw Error (here () + "nesting too deep (more than " + std::to_string (kMaxDepth) + " levels)");
      if (event == ordered_json::parse_event_t::object_start)
        keys.emplace_back ();
      else if (event == ordered_json::parse_event_t::value && parsed.is_number_float () &&
               parsed.get<double> () == 0.0 && underflows (text, static_cast<std::size_t> (furthest - begin)))
        throw Error (here () + "number out of range");
      break;
    case ordered_json::parse_event_t::key:
      if (!keys.back ().insert (parsed.get_ref<const std::string&> ()).second)
        throw Error (here () + "duplicate key \"" + parsed.get_ref<const std::string&> () + "\"");
      break;
    case ordered_json::parse_event_t::object_end:
      keys.pop_back ();
      break;
    case ordered_json::parse_event_t::array_end:
      break;
    }
    return true;
  };
  try {
    return ordered_json::parse (TrackingIterator (begin, &furthest), TrackingIterator (begin + text.size (), &furthest),
                                check);
  }
  catch (const ordered_json::parse_error& e) {
    throw Error (where (text, e.byte > 0 ? e.byte - 1 : 0) + parseErrorDetail (e.what ()));
  }
  catch (const ordered_json::out_of_range&) {
    // 406: a number that overflows a double (1e999).
    throw Error (here () + "number out of range");
  }
}

ordered_json
parseFile (const std::string& path)
{
  std::ifstream in (path, std::ios::binary);
  if (!in)
    throw Error (path + ": cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf ();
  try {
    return parse (ss.str ());
  }
  catch (const Error& e) {
    throw Error (path + ": " + e.what ());
  }
}

std::string
dump (const ordered_json& value, int indent)
{
  std::string out;
  dumpTo (out, value, indent, 0);
  return out;
}

std::string
formatNumber (double d)
{
  if (!std::isfinite (d))
    return "null";
  if (d == 0.0)
    return "0"; // also for -0
  char buf[64];
  // Integral values print as integers (to_chars would write 100000 as 1e+05).
  if (std::abs (d) < 1e15 && std::floor (d) == d) {
    const auto res = std::to_chars (buf, buf + sizeof buf, static_cast<long long> (d));
    return std::string (buf, res.ptr);
  }
  const auto res = std::to_chars (buf, buf + sizeof buf, d);
  return std::string (buf, res.ptr);
}

const char*
typeName (const ordered_json& value)
{
  switch (value.type ()) {
  case nlohmann::json::value_t::null:
    return "null";
  case nlohmann::json::value_t::boolean:
    return "a boolean";
  case nlohmann::json::value_t::number_integer:
  case nlohmann::json::value_t::number_unsigned:
  case nlohmann::json::value_t::number_float:
    return "a number";
  case nlohmann::json::value_t::string:
    return "a string";
  case nlohmann::json::value_t::array:
    return "an array";
  case nlohmann::json::value_t::object:
    return "an object";
  case nlohmann::json::value_t::binary:
    return "binary data";
  case nlohmann::json::value_t::discarded:
    break;
  }
  return "a discarded value";
}

const ordered_json&
at (const ordered_json& object, const std::string& key)
{
  if (!object.is_object ())
    mismatch ("an object", object);
  const auto it = object.find (key);
  if (it == object.end ())
    throw Error ("missing key \"" + key + "\"");
  return *it;
}

const ordered_json&
at (const ordered_json& array, std::size_t index)
{
  if (!array.is_array ())
    mismatch ("an array", array);
  if (index >= array.size ())
    throw Error ("index " + std::to_string (index) + " out of range (size " + std::to_string (array.size ()) + ")");
  return array[index];
}

const ordered_json*
find (const ordered_json& object, const std::string& key)
{
  if (!object.is_object ())
    return nullptr;
  const auto it = object.find (key);
  return it == object.end () ? nullptr : &*it;
}

const ordered_json&
array (const ordered_json& value)
{
  if (!value.is_array ())
    mismatch ("an array", value);
  return value;
}

const ordered_json&
object (const ordered_json& value)
{
  if (!value.is_object ())
    mismatch ("an object", value);
  return value;
}

bool
asBool (const ordered_json& value)
{
  if (!value.is_boolean ())
    mismatch ("a boolean", value);
  return value.get<bool> ();
}

double
asNumber (const ordered_json& value)
{
  if (!value.is_number ())
    mismatch ("a number", value);
  return value.get<double> ();
}

long long
asInt (const ordered_json& value)
{
  if (value.is_number_unsigned ()) {
    const std::uint64_t u = value.get<std::uint64_t> ();
    if (u > static_cast<std::uint64_t> (std::numeric_limits<long long>::max ()))
      throw Error ("expected an integer, found " + std::to_string (u) + " (out of range)");
    return static_cast<long long> (u);
  }
  if (value.is_number_integer ())
    return value.get<std::int64_t> ();
  if (value.is_number_float ()) {
    // A double with an integral value is taken (1e2, 3.0), as long as it is exact.
    const double d = value.get<double> ();
    if (!(std::abs (d) < 9.0e15) || std::floor (d) != d)
      throw Error ("expected an integer, found " + formatNumber (d));
    return static_cast<long long> (d);
  }
  mismatch ("an integer", value);
}

std::uint64_t
asUnsigned (const ordered_json& value)
{
  if (value.is_number_unsigned ())
    return value.get<std::uint64_t> ();
  const long long i = asInt (value);
  if (i < 0)
    throw Error ("expected a non-negative integer, found " + std::to_string (i));
  return static_cast<std::uint64_t> (i);
}

const std::string&
asString (const ordered_json& value)
{
  if (!value.is_string ())
    mismatch ("a string", value);
  return value.get_ref<const std::string&> ();
}

} // namespace json
} // namespace pcl_subsym
