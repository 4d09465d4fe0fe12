/*
 * pcl_subsym — subspace symmetries on the Point Cloud Library.
 *
 * A small JSON value type for the configuration files, the reports and the ground
 * truth of the synthetic scenes. None of our dependencies (PCL, Eigen, Boost 1.74)
 * brings a JSON library that reads *and* writes typed numbers (Boost.PropertyTree
 * turns everything into strings), so we keep this one small and strict: RFC 8259,
 * objects keep their insertion order, numbers are doubles written back in the
 * shortest form that reads back to the same double.
 */
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace pcl_subsym
{
namespace json
{

/** \brief Thrown by Value::parse on malformed text, and by the typed accessors on a
  * type mismatch. what() says where ("line 3, column 14: …") or what was expected. */
class Error : public std::runtime_error
{
public:
  explicit Error (const std::string& what) : std::runtime_error (what) {}
};

/** \brief A JSON value: null, bool, number, string, array or object.
  *
  * Holds its children by value; copies are deep. Not thread-safe for concurrent
  * mutation; const access is thread-safe.
  */
class Value
{
public:
  enum class Type { Null, Bool, Number, String, Array, Object };

  using Member = std::pair<std::string, Value>;

  Value () = default;
  Value (std::nullptr_t) {}
  Value (bool b) : type_ (Type::Bool), bool_ (b) {}
  Value (double d) : type_ (Type::Number), number_ (d) {}
  Value (float f) : type_ (Type::Number), number_ (static_cast<double> (f)) {}
  Value (int i) : type_ (Type::Number), number_ (i) {}
  Value (unsigned i) : type_ (Type::Number), number_ (i) {}
  Value (long i) : type_ (Type::Number), number_ (static_cast<double> (i)) {}
  Value (unsigned long i) : type_ (Type::Number), number_ (static_cast<double> (i)) {}
  Value (long long i) : type_ (Type::Number), number_ (static_cast<double> (i)) {}
  Value (unsigned long long i) : type_ (Type::Number), number_ (static_cast<double> (i)) {}
  Value (const char* s) : type_ (Type::String), string_ (s) {}
  Value (std::string s) : type_ (Type::String), string_ (std::move (s)) {}

  /** \brief An empty array. */
  static Value
  array ();
  /** \brief An empty object. */
  static Value
  object ();
  /** \brief An array of numbers. */
  template <typename Range> static Value
  numbers (const Range& r)
  {
    Value v = array ();
    for (const auto& x : r)
      v.push_back (Value (static_cast<double> (x)));
    return v;
  }

  Type type () const { return type_; }
  bool isNull () const { return type_ == Type::Null; }
  bool isBool () const { return type_ == Type::Bool; }
  bool isNumber () const { return type_ == Type::Number; }
  bool isString () const { return type_ == Type::String; }
  bool isArray () const { return type_ == Type::Array; }
  bool isObject () const { return type_ == Type::Object; }

  /** \brief Typed reads; throw Error naming the expected type on mismatch. */
  bool asBool () const;
  double asNumber () const;
  /** \brief The number as an integer; throws if it is not integral. */
  long long asInt () const;
  const std::string& asString () const;

  /** \brief Number of elements (array) or members (object), 0 otherwise. */
  std::size_t size () const;

  /** \brief Array access; throws Error when out of range or not an array. */
  const Value& operator[] (std::size_t i) const;
  Value& operator[] (std::size_t i);
  /** \brief Append to an array (a null value becomes an empty array first). */
  Value& push_back (Value v);
  const std::vector<Value>& elements () const;

  /** \brief Object access. The non-const form inserts a null member when absent
    * (a null value becomes an empty object first); the const form throws. */
  Value& operator[] (const std::string& key);
  const Value& at (const std::string& key) const;
  bool contains (const std::string& key) const;
  /** \brief Pointer to a member, or nullptr. */
  const Value* find (const std::string& key) const;
  const std::vector<Member>& members () const;

  /** \brief Serialise. indent < 0 gives one line; otherwise pretty-printed with
    * that many spaces. Non-finite numbers are written as null (JSON has no NaN).
    * Short arrays of numbers stay on one line so matrices read as matrices. */
  std::string dump (int indent = 2) const;

  /** \brief Parse text; throws Error with line and column on malformed input,
    * including trailing garbage. */
  static Value parse (const std::string& text);

private:
  void dumpTo (std::string& out, int indent, int depth) const;

  Type type_ = Type::Null;
  bool bool_ = false;
  double number_ = 0.0;
  std::string string_;
  std::vector<Value> array_;
  std::vector<Member> object_;
};

/** \brief Read and parse a file; throws Error("FILE: …") on I/O or syntax errors. */
Value
parseFile (const std::string& path);

/** \brief Format a double in the shortest form that reads back exactly. */
std::string
formatNumber (double d);

} // namespace json
} // namespace pcl_subsym
