#pragma once
// Private to ddscara::io: the TOML reader and writer of configuration structs described by
// ConfigFields (include/ddscara/io/config_fields.hpp), shared by servo_file.cpp and plant_file.cpp.
//
// Reading applies a table's keys onto an existing struct (a file holds changes to a base): scalars
// by type (bool, integer with a range check, finite number, enum by name), fixed-size numeric
// vectors (exactly N values), nested structs (a table), std::array of structs (an array of tables
// changing the first elements; more than N is an error), posture schedules. Unknown keys are errors
// naming the key. Writing emits, per struct, its scalars sorted by key and then its tables and
// arrays of tables sorted by key, each with its file comment — the layout of the Python writer this
// replaces (python/ddscara/config.py before 2026-12), so the written files are unchanged.
#include <ddscara/core/posture_schedule.hpp>
#include <ddscara/io/config_fields.hpp>
#include <ddscara/io/config_file_error.hpp>

#include <Eigen/Core>
#include <toml++/toml.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace ddscara::io_detail {

[[noreturn]] void fail(const std::string& source, const std::string& what);

//! Python's repr() of a double (shortest round-trip digits; fixed notation for exponents in [-4, 16),
//! else d.ddde±XX), with ".0" added to integral values: how the files have always spelled numbers.
std::string format_double(double v);
//! A TOML value for messages: strings quoted, numbers as format_double, arrays in TOML syntax.
std::string describe(const toml::node& node);
//! Parses TOML text; parse errors become ConfigFileError "<source>: line L, column C: ...".
toml::table parse_text(const std::string& text, const std::string& source);
//! Reads a whole file; missing file, directory and non-regular file are ConfigFileError. `what`
//! names the expected content ("servo file").
std::string read_file(const std::string& path, const char* what);
//! Writes text to a temporary file beside `path` and renames it over `path`.
void write_atomically(const std::string& path, const std::string& text);
//! "# line" per header line ("#" for an empty one).
void header_lines(const std::string& header, std::vector<std::string>& lines);
//! Joins lines with "\n", trims leading and trailing blank lines, ends with one "\n".
std::string join_lines(const std::vector<std::string>& lines);

//! A posture schedule from its table (see servo_file.hpp) / written into `lines`.
PostureSchedule read_schedule(const toml::node& node, const std::string& source, const std::string& path);
void write_schedule(const PostureSchedule& schedule, std::vector<std::string>& lines);

template <typename T>
struct IsStdArray : std::false_type {};
template <typename E, std::size_t N>
struct IsStdArray<std::array<E, N>> : std::true_type {};

template <typename T>
struct IsColumnVector : std::false_type {};
template <int N>
struct IsColumnVector<Eigen::Matrix<double, N, 1>> : std::true_type {};

//! Written as a table (struct, schedule) or an array of tables (std::array of structs).
template <typename M>
constexpr bool is_table() {
  if constexpr (DescribedStruct<M> || std::is_same_v<M, PostureSchedule>) return true;
  else if constexpr (IsStdArray<M>::value) return DescribedStruct<typename M::value_type>;
  else return false;
}

//! N of a std::array<E, N> or an Eigen N-vector.
template <typename M>
constexpr std::size_t static_size() {
  if constexpr (IsStdArray<M>::value) return std::tuple_size_v<M>;
  else return static_cast<std::size_t>(M::RowsAtCompileTime);
}

template <typename M>
void read_value(const toml::node& node, M& out, const std::string& source, const std::string& path);

template <DescribedStruct T>
void read_struct(const toml::table& table, T& obj, const std::string& source, const std::string& prefix) {
  for (const auto& [k, node] : table) {
    const std::string key(k.str());
    bool found = false;
    for_each_field<T>([&](const auto& f) {
      if (!found && f.key == key) {
        read_value(node, obj.*(f.member), source, prefix + key);
        found = true;
      }
    });
    if (!found) {
      std::vector<std::string> keys;
      for_each_field<T>([&](const auto& f) { keys.emplace_back(f.key); });
      std::sort(keys.begin(), keys.end());
      std::string list;
      for (const auto& n : keys) list += (list.empty() ? "" : ", ") + n;
      fail(source, prefix + key + ": unknown key (expected one of " + list + ")");
    }
  }
}

template <typename M>
void read_scalar(const toml::node& node, M& out, const std::string& source, const std::string& path) {
  const auto invalid = [&](const std::string& why) { fail(source, path + " = " + describe(node) + " is invalid: " + why); };
  if constexpr (std::is_same_v<M, bool>) {
    if (!node.is_boolean()) invalid("expected true or false");
    out = *node.value<bool>();
  } else if constexpr (std::is_integral_v<M>) {
    if (!node.is_integer()) invalid("expected an integer");
    const std::int64_t v = *node.value<std::int64_t>();
    constexpr auto lo = std::numeric_limits<M>::min();
    constexpr auto hi = std::numeric_limits<M>::max();
    bool fits = false;
    if constexpr (std::is_signed_v<M>) fits = v >= static_cast<std::int64_t>(lo) && v <= static_cast<std::int64_t>(hi);
    else fits = v >= 0 && static_cast<std::uint64_t>(v) <= static_cast<std::uint64_t>(hi);
    if (!fits) invalid("must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    out = static_cast<M>(v);
  } else if constexpr (std::is_floating_point_v<M>) {
    if (!node.is_integer() && !node.is_floating_point())
      invalid("expected a number (units are fixed, see docs/config.md; do not write them into values)");
    const double v = *node.value<double>();
    if (!std::isfinite(v)) invalid("must be finite");
    out = static_cast<M>(v);
  } else if constexpr (NamedEnum<M>) {
    std::string names;
    for (const auto& [name, value] : EnumNames<M>::values) names += (names.empty() ? "" : ", ") + std::string(name);
    const auto s = node.value<std::string>();
    if (!s) invalid("expected one of " + names);
    for (const auto& [name, value] : EnumNames<M>::values)
      if (name == *s) {
        out = value;
        return;
      }
    invalid("expected one of " + names);
  } else {
    static_assert(sizeof(M) == 0, "no TOML reader for this field type");
  }
}

template <typename M>
void read_value(const toml::node& node, M& out, const std::string& source, const std::string& path) {
  if constexpr (std::is_same_v<M, PostureSchedule>) {
    out = read_schedule(node, source, path);
  } else if constexpr (DescribedStruct<M>) {
    const toml::table* t = node.as_table();
    if (t == nullptr) fail(source, path + ": expected a table [" + path + "]");
    read_struct(*t, out, source, path + ".");
  } else if constexpr (IsStdArray<M>::value || IsColumnVector<M>::value) {
    constexpr std::size_t n = static_size<M>();
    const toml::array* a = node.as_array();
    if constexpr (IsColumnVector<M>::value) {  // n numbers, e.g. one per axis
      const std::string expected = "expected " + std::to_string(n) + " numbers";
      const auto invalid = [&](const std::string& why) { fail(source, path + " = " + describe(node) + " is invalid: " + why); };
      if (a == nullptr) invalid(expected);
      for (const toml::node& x : *a)
        if (!x.is_integer() && !x.is_floating_point()) invalid(expected);
      if (a->size() != n) fail(source, path + ": " + expected + ", got " + std::to_string(a->size()));
      for (std::size_t i = 0; i < n; ++i) {
        out(static_cast<Eigen::Index>(i)) = *(*a)[i].value<double>();
        if (!std::isfinite(out(static_cast<Eigen::Index>(i)))) invalid("values must be finite");
      }
      return;
    }
    if (a == nullptr) fail(source, path + ": expected an array");
    if constexpr (is_table<M>()) {
      if (a->size() > n)
        fail(source, path + ": at most " + std::to_string(n) + " entries, got " + std::to_string(a->size()));
      for (std::size_t i = 0; i < a->size(); ++i) {
        const std::string p = path + "[" + std::to_string(i) + "]";
        const toml::table* t = (*a)[i].as_table();
        if (t == nullptr) fail(source, p + ": expected a table");
        read_struct(*t, out[i], source, p + ".");
      }
    } else {
      if (a->size() != n) fail(source, path + ": expected exactly " + std::to_string(n) + " values");
      for (std::size_t i = 0; i < n; ++i) read_scalar((*a)[i], out[i], source, path + "[" + std::to_string(i) + "]");
    }
  } else {
    read_scalar(node, out, source, path);
  }
}

template <typename M>
std::string format_scalar(const M& v) {
  if constexpr (std::is_same_v<M, bool>) return v ? "true" : "false";
  else if constexpr (std::is_integral_v<M>) return std::to_string(v);
  else if constexpr (std::is_floating_point_v<M>) return format_double(static_cast<double>(v));
  else if constexpr (NamedEnum<M>) return "\"" + std::string(enum_name(v)) + "\"";
  else if constexpr (IsStdArray<M>::value || IsColumnVector<M>::value) {
    std::string s = "[";
    for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(v.size()); ++i) {
      if constexpr (IsStdArray<M>::value) s += (i ? ", " : "") + format_scalar(v[static_cast<std::size_t>(i)]);
      else s += (i ? ", " : "") + format_scalar(v(i));
    }
    return s + "]";
  } else {
    static_assert(sizeof(M) == 0, "no TOML writer for this field type");
  }
}

inline std::string comment_suffix(std::string_view comment) {
  return comment.empty() ? std::string() : "  # " + std::string(comment);
}

template <DescribedStruct T>
void write_struct(const T& obj, const std::string& prefix, std::vector<std::string>& lines) {
  std::vector<std::string_view> keys;
  for_each_field<T>([&](const auto& f) { keys.push_back(f.key); });
  std::sort(keys.begin(), keys.end());
  for (const std::string_view key : keys)
    for_each_field<T>([&](const auto& f) {
      using M = std::remove_cvref_t<decltype(obj.*(f.member))>;
      if constexpr (!is_table<M>())
        if (f.key == key) lines.push_back(std::string(key) + " = " + format_scalar(obj.*(f.member)) + comment_suffix(f.comment));
    });
  for (const std::string_view key : keys)
    for_each_field<T>([&](const auto& f) {
      using M = std::remove_cvref_t<decltype(obj.*(f.member))>;
      if constexpr (is_table<M>()) {
        if (f.key != key) return;
        const std::string name = prefix + std::string(key);
        if constexpr (IsStdArray<M>::value) {
          for (std::size_t i = 0; i < std::tuple_size_v<M>; ++i) {
            lines.emplace_back();
            lines.push_back("[[" + name + "]]  # " + std::string(key) + "[" + std::to_string(i) + "]" +
                            (f.comment.empty() ? std::string() : ": " + std::string(f.comment)));
            write_struct((obj.*(f.member))[i], name + ".", lines);
          }
        } else {
          lines.emplace_back();
          lines.push_back("[" + name + "]" + comment_suffix(f.comment));
          if constexpr (std::is_same_v<M, PostureSchedule>) write_schedule(obj.*(f.member), lines);
          else write_struct(obj.*(f.member), name + ".", lines);
        }
      }
    });
}

}  // namespace ddscara::io_detail
