#include <pcl_subsym/io/json.h>

#include <charconv>
#include <cstdio>
#include <cmath>
#include <fstream>
#include <sstream>

namespace pcl_subsym
{
namespace json
{

namespace
{
const char*
typeName (Value::Type t)
{
  switch (t) {
  case Value::Type::Null: return "null";
  case Value::Type::Bool: return "a boolean";
  case Value::Type::Number: return "a number";
  case Value::Type::String: return "a string";
  case Value::Type::Array: return "an array";
  case Value::Type::Object: return "an object";
  }
  return "?";
}

[[noreturn]] void
mismatch (Value::Type want, Value::Type got)
{
  throw Error (std::string ("expected ") + typeName (want) + ", found " + typeName (got));
}

void
escapeTo (std::string& out, const std::string& s)
{
  out += '"';
  for (const unsigned char c : s) {
    switch (c) {
    case '"': out += "\\\""; break;
    case '\\': out += "\\\\"; break;
    case '\n': out += "\\n"; break;
    case '\r': out += "\\r"; break;
    case '\t': out += "\\t"; break;
    case '\b': out += "\\b"; break;
    case '\f': out += "\\f"; break;
    default:
      if (c < 0x20) {
        char buf[8];
        std::snprintf (buf, sizeof buf, "\\u%04x", c);
        out += buf;
      }
      else
        out += static_cast<char> (c);
    }
  }
  out += '"';
}

class Parser
{
public:
  explicit Parser (const std::string& text) : s_ (text) {}

  Value
  document ()
  {
    Value v = value (0);
    ws ();
    if (pos_ != s_.size ())
      fail ("unexpected text after the JSON value");
    return v;
  }

private:
  [[noreturn]] void
  fail (const std::string& what) const
  {
    std::size_t line = 1, col = 1;
    for (std::size_t i = 0; i < pos_ && i < s_.size (); ++i) {
      if (s_[i] == '\n') {
        ++line;
        col = 1;
      }
      else
        ++col;
    }
    throw Error ("line " + std::to_string (line) + ", column " + std::to_string (col) + ": " + what);
  }

  void
  ws ()
  {
    while (pos_ < s_.size () && (s_[pos_] == ' ' || s_[pos_] == '\t' || s_[pos_] == '\n' || s_[pos_] == '\r'))
      ++pos_;
  }

  bool
  literal (const char* word)
  {
    const std::size_t n = std::char_traits<char>::length (word);
    if (s_.compare (pos_, n, word) == 0) {
      pos_ += n;
      return true;
    }
    return false;
  }

  Value
  value (int depth)
  {
    if (depth > 256)
      fail ("nesting too deep");
    ws ();
    if (pos_ >= s_.size ())
      fail ("unexpected end of input");
    const char c = s_[pos_];
    if (c == '{')
      return object (depth);
    if (c == '[')
      return array (depth);
    if (c == '"')
      return Value (string ());
    if (literal ("true"))
      return Value (true);
    if (literal ("false"))
      return Value (false);
    if (literal ("null"))
      return Value ();
    if (c == '-' || (c >= '0' && c <= '9'))
      return Value (number ());
    fail (std::string ("unexpected character '") + c + "'");
  }

  Value
  object (int depth)
  {
    ++pos_; // '{'
    Value v = Value::object ();
    ws ();
    if (pos_ < s_.size () && s_[pos_] == '}') {
      ++pos_;
      return v;
    }
    for (;;) {
      ws ();
      if (pos_ >= s_.size () || s_[pos_] != '"')
        fail ("expected a string key");
      std::string key = string ();
      if (v.contains (key))
        fail ("duplicate key \"" + key + "\"");
      ws ();
      if (pos_ >= s_.size () || s_[pos_] != ':')
        fail ("expected ':' after key \"" + key + "\"");
      ++pos_;
      v[key] = value (depth + 1);
      ws ();
      if (pos_ < s_.size () && s_[pos_] == ',') {
        ++pos_;
        continue;
      }
      if (pos_ < s_.size () && s_[pos_] == '}') {
        ++pos_;
        return v;
      }
      fail ("expected ',' or '}' in object");
    }
  }

  Value
  array (int depth)
  {
    ++pos_; // '['
    Value v = Value::array ();
    ws ();
    if (pos_ < s_.size () && s_[pos_] == ']') {
      ++pos_;
      return v;
    }
    for (;;) {
      v.push_back (value (depth + 1));
      ws ();
      if (pos_ < s_.size () && s_[pos_] == ',') {
        ++pos_;
        continue;
      }
      if (pos_ < s_.size () && s_[pos_] == ']') {
        ++pos_;
        return v;
      }
      fail ("expected ',' or ']' in array");
    }
  }

  unsigned
  hex4 ()
  {
    if (pos_ + 4 > s_.size ())
      fail ("truncated \\u escape");
    unsigned u = 0;
    for (int i = 0; i < 4; ++i) {
      const char h = s_[pos_++];
      u <<= 4;
      if (h >= '0' && h <= '9')
        u |= static_cast<unsigned> (h - '0');
      else if (h >= 'a' && h <= 'f')
        u |= static_cast<unsigned> (h - 'a' + 10);
      else if (h >= 'A' && h <= 'F')
        u |= static_cast<unsigned> (h - 'A' + 10);
      else
        fail ("bad hex digit in \\u escape");
    }
    return u;
  }

  static void
  utf8 (std::string& out, unsigned cp)
  {
    if (cp < 0x80)
      out += static_cast<char> (cp);
    else if (cp < 0x800) {
      out += static_cast<char> (0xC0 | (cp >> 6));
      out += static_cast<char> (0x80 | (cp & 0x3F));
    }
    else if (cp < 0x10000) {
      out += static_cast<char> (0xE0 | (cp >> 12));
      out += static_cast<char> (0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char> (0x80 | (cp & 0x3F));
    }
    else {
      out += static_cast<char> (0xF0 | (cp >> 18));
      out += static_cast<char> (0x80 | ((cp >> 12) & 0x3F));
      out += static_cast<char> (0x80 | ((cp >> 6) & 0x3F));
      out += static_cast<char> (0x80 | (cp & 0x3F));
    }
  }

  std::string
  string ()
  {
    ++pos_; // opening quote
    std::string out;
    for (;;) {
      if (pos_ >= s_.size ())
        fail ("unterminated string");
      const char c = s_[pos_++];
      if (c == '"')
        return out;
      if (static_cast<unsigned char> (c) < 0x20)
        fail ("control character in string");
      if (c != '\\') {
        out += c;
        continue;
      }
      if (pos_ >= s_.size ())
        fail ("unterminated escape");
      const char e = s_[pos_++];
      switch (e) {
      case '"': out += '"'; break;
      case '\\': out += '\\'; break;
      case '/': out += '/'; break;
      case 'b': out += '\b'; break;
      case 'f': out += '\f'; break;
      case 'n': out += '\n'; break;
      case 'r': out += '\r'; break;
      case 't': out += '\t'; break;
      case 'u': {
        unsigned cp = hex4 ();
        if (cp >= 0xD800 && cp < 0xDC00) {
          if (!literal ("\\u"))
            fail ("unpaired surrogate");
          const unsigned lo = hex4 ();
          if (lo < 0xDC00 || lo >= 0xE000)
            fail ("bad low surrogate");
          cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
        }
        utf8 (out, cp);
        break;
      }
      default: fail (std::string ("bad escape '\\") + e + "'");
      }
    }
  }

  double
  number ()
  {
    const std::size_t start = pos_;
    if (s_[pos_] == '-')
      ++pos_;
    auto digits = [&] {
      const std::size_t b = pos_;
      while (pos_ < s_.size () && s_[pos_] >= '0' && s_[pos_] <= '9')
        ++pos_;
      return pos_ - b;
    };
    if (pos_ < s_.size () && s_[pos_] == '0')
      ++pos_;
    else if (digits () == 0)
      fail ("bad number");
    if (pos_ < s_.size () && s_[pos_] == '.') {
      ++pos_;
      if (digits () == 0)
        fail ("bad number: digits expected after '.'");
    }
    if (pos_ < s_.size () && (s_[pos_] == 'e' || s_[pos_] == 'E')) {
      ++pos_;
      if (pos_ < s_.size () && (s_[pos_] == '+' || s_[pos_] == '-'))
        ++pos_;
      if (digits () == 0)
        fail ("bad number: digits expected in exponent");
    }
    double d = 0.0;
    const auto res = std::from_chars (s_.data () + start, s_.data () + pos_, d);
    if (res.ec != std::errc ())
      fail ("number out of range");
    return d;
  }

  const std::string& s_;
  std::size_t pos_ = 0;
};
} // namespace

Value
Value::array ()
{
  Value v;
  v.type_ = Type::Array;
  return v;
}

Value
Value::object ()
{
  Value v;
  v.type_ = Type::Object;
  return v;
}

bool
Value::asBool () const
{
  if (type_ != Type::Bool)
    mismatch (Type::Bool, type_);
  return bool_;
}

double
Value::asNumber () const
{
  if (type_ != Type::Number)
    mismatch (Type::Number, type_);
  return number_;
}

long long
Value::asInt () const
{
  const double d = asNumber ();
  if (!(std::abs (d) < 9.0e15) || std::floor (d) != d)
    throw Error ("expected an integer, found " + formatNumber (d));
  return static_cast<long long> (d);
}

const std::string&
Value::asString () const
{
  if (type_ != Type::String)
    mismatch (Type::String, type_);
  return string_;
}

std::size_t
Value::size () const
{
  if (type_ == Type::Array)
    return array_.size ();
  if (type_ == Type::Object)
    return object_.size ();
  return 0;
}

const Value&
Value::operator[] (std::size_t i) const
{
  if (type_ != Type::Array)
    mismatch (Type::Array, type_);
  if (i >= array_.size ())
    throw Error ("index " + std::to_string (i) + " out of range (size " + std::to_string (array_.size ()) + ")");
  return array_[i];
}

Value&
Value::operator[] (std::size_t i)
{
  return const_cast<Value&> (static_cast<const Value&> (*this)[i]);
}

Value&
Value::push_back (Value v)
{
  if (type_ == Type::Null)
    type_ = Type::Array;
  if (type_ != Type::Array)
    mismatch (Type::Array, type_);
  array_.push_back (std::move (v));
  return array_.back ();
}

const std::vector<Value>&
Value::elements () const
{
  if (type_ != Type::Array)
    mismatch (Type::Array, type_);
  return array_;
}

Value&
Value::operator[] (const std::string& key)
{
  if (type_ == Type::Null)
    type_ = Type::Object;
  if (type_ != Type::Object)
    mismatch (Type::Object, type_);
  for (auto& m : object_)
    if (m.first == key)
      return m.second;
  object_.emplace_back (key, Value ());
  return object_.back ().second;
}

const Value*
Value::find (const std::string& key) const
{
  if (type_ != Type::Object)
    return nullptr;
  for (const auto& m : object_)
    if (m.first == key)
      return &m.second;
  return nullptr;
}

const Value&
Value::at (const std::string& key) const
{
  if (type_ != Type::Object)
    mismatch (Type::Object, type_);
  const Value* v = find (key);
  if (!v)
    throw Error ("missing key \"" + key + "\"");
  return *v;
}

bool
Value::contains (const std::string& key) const
{
  return find (key) != nullptr;
}

const std::vector<Value::Member>&
Value::members () const
{
  if (type_ != Type::Object)
    mismatch (Type::Object, type_);
  return object_;
}

std::string
formatNumber (double d)
{
  if (!std::isfinite (d))
    return "null";
  if (d == 0.0)
    return "0"; // also for -0
  char buf[64];
  // Integral values print as integers (to_chars would write 100000 as 1e+05, which
  // readers such as Python's json take for a float).
  if (std::abs (d) < 1e15 && std::floor (d) == d) {
    const auto res = std::to_chars (buf, buf + sizeof buf, static_cast<long long> (d));
    return std::string (buf, res.ptr);
  }
  const auto res = std::to_chars (buf, buf + sizeof buf, d);
  return std::string (buf, res.ptr);
}

void
Value::dumpTo (std::string& out, int indent, int depth) const
{
  const auto newline = [&] (int d) {
    if (indent < 0)
      return;
    out += '\n';
    out.append (static_cast<std::size_t> (indent * d), ' ');
  };
  switch (type_) {
  case Type::Null: out += "null"; break;
  case Type::Bool: out += bool_ ? "true" : "false"; break;
  case Type::Number: out += formatNumber (number_); break;
  case Type::String: escapeTo (out, string_); break;
  case Type::Array: {
    if (array_.empty ()) {
      out += "[]";
      break;
    }
    bool flat = array_.size () <= 16;
    for (const auto& e : array_)
      flat = flat && (e.type_ == Type::Number || e.type_ == Type::Null || e.type_ == Type::Bool);
    out += '[';
    for (std::size_t i = 0; i < array_.size (); ++i) {
      if (i)
        out += flat && indent >= 0 ? ", " : ",";
      if (!flat)
        newline (depth + 1);
      array_[i].dumpTo (out, indent, depth + 1);
    }
    if (!flat)
      newline (depth);
    out += ']';
    break;
  }
  case Type::Object: {
    if (object_.empty ()) {
      out += "{}";
      break;
    }
    out += '{';
    for (std::size_t i = 0; i < object_.size (); ++i) {
      if (i)
        out += ',';
      newline (depth + 1);
      escapeTo (out, object_[i].first);
      out += indent >= 0 ? ": " : ":";
      object_[i].second.dumpTo (out, indent, depth + 1);
    }
    newline (depth);
    out += '}';
    break;
  }
  }
}

std::string
Value::dump (int indent) const
{
  std::string out;
  dumpTo (out, indent, 0);
  return out;
}

Value
Value::parse (const std::string& text)
{
  return Parser (text).document ();
}

Value
parseFile (const std::string& path)
{
  std::ifstream in (path, std::ios::binary);
  if (!in)
    throw Error (path + ": cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf ();
  try {
    return Value::parse (ss.str ());
  }
  catch (const Error& e) {
    throw Error (path + ": " + e.what ());
  }
}

} // namespace json
} // namespace pcl_subsym
