// The helpers the planner's sources share (planner_detail.hpp).
#include "planner_detail.hpp"

#include <cctype>
#include <sstream>

namespace ddscara::planner::detail {

[[noreturn]] void fail(const std::string& field, double value, const std::string& limit) {
  std::ostringstream m;
  m.precision(12);
  m << "planner: " << field << " = " << value << " is invalid: must be " << limit;
  throw ConfigError(m.str());
}

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string fmt(double v) {
  std::ostringstream o;
  o.precision(6);
  o << v;
  return o.str();
}

std::mutex& mumps_mutex() {
  static std::mutex m;
  return m;
}

}  // namespace ddscara::planner::detail
