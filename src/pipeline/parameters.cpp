#include <pcl_subsym/pipeline/parameters.h>

#include <nlohmann/json.hpp>

#include <cmath>

namespace pcl_subsym
{

namespace
{
std::string
rangeText (double min, double max)
{
  return "[" + json::formatNumber (min) + ", " + (std::isinf (max) ? std::string ("inf") : json::formatNumber (max)) +
         "]";
}

void
checkRange (const std::string& name, double v, double min, double max)
{
  if (!(v >= min && v <= max))
    throw ParameterError (name + ": value " + json::formatNumber (v) + " is out of range " + rangeText (min, max));
}

/** Sets one parameter from its JSON value: booleans from true or false, integers from an
  * integral number (3 or 3.0; the range check and the conversion go through the double),
  * doubles from any number; the range is checked before anything is stored. */
void
assign (const std::string& name, bool& value, const nlohmann::ordered_json& v, double, double)
{
  if (!v.is_boolean ())
    throw ParameterError (name + ": expected true or false");
  value = v.get<bool> ();
}

void
assign (const std::string& name, int& value, const nlohmann::ordered_json& v, double min, double max)
{
  const double number = v.is_number () ? v.get<double> () : 0.0;
  if (!v.is_number () || std::floor (number) != number)
    throw ParameterError (name + ": expected an integer");
  checkRange (name, number, min, max);
  value = static_cast<int> (number);
}

void
assign (const std::string& name, double& value, const nlohmann::ordered_json& v, double min, double max)
{
  if (!v.is_number ())
    throw ParameterError (name + ": expected a number");
  checkRange (name, v.get<double> (), min, max);
  value = v.get<double> ();
}
} // namespace

void
Parameters::apply (const nlohmann::ordered_json& config)
{
  if (!config.is_object ())
    throw ParameterError ("the configuration must be a JSON object of groups");
  for (const auto& group : config.items ()) {
    const std::string& group_name = group.key ();
    bool group_known = false;
    forEach (*this, [&] (const char* g, const char*, auto&, double, double, const char*) {
      group_known = group_known || group_name == g;
    });
    if (!group_known)
      throw ParameterError ("unknown parameter group '" + group_name + "'");
    if (!group.value ().is_object ())
      throw ParameterError (group_name + ": expected an object of parameters");
    for (const auto& item : group.value ().items ()) {
      bool found = false;
      forEach (*this, [&] (const char* g, const char* key, auto& value, double min, double max, const char*) {
        if (found || group_name != g || item.key () != key)
          return;
        found = true;
        assign (group_name + "." + key, value, item.value (), min, max);
      });
      if (!found)
        throw ParameterError ("unknown parameter '" + group_name + "." + item.key () + "'");
    }
  }
}

void
Parameters::loadFile (const std::string& path)
{
  const nlohmann::ordered_json v = json::parseFile (path);
  try {
    apply (v);
  }
  catch (const ParameterError& e) {
    throw ParameterError (path + ": " + e.what ());
  }
}

nlohmann::ordered_json
Parameters::toJson () const
{
  nlohmann::ordered_json out = nlohmann::ordered_json::object ();
  forEach (*this, [&out] (const char* group, const char* key, const auto& value, double, double, const char*) {
    out[group][key] = value;
  });
  return out;
}

void
Parameters::validate () const
{
  forEach (*this, [] (const char* group, const char* key, const auto& value, double min, double max, const char*) {
    if constexpr (!std::is_same_v<std::decay_t<decltype (value)>, bool>)
      checkRange (std::string (group) + "." + key, static_cast<double> (value), min, max);
  });
}

} // namespace pcl_subsym
