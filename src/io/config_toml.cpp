// Shared pieces of the servo and plant file readers/writers (see config_toml.hpp).
#include "config_toml.hpp"

#include "atomic_write.hpp"

#include <ddscara/io/servo_fields.hpp>

#include <charconv>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace ddscara::io_detail {

void fail(const std::string& source, const std::string& what) { throw ConfigFileError(source + ": " + what); }

std::string format_double(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  // Shortest round-trip digits, as "d.ddde±X".
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, std::abs(v), std::chars_format::scientific);
  const std::string sci(buf, r.ptr);
  const std::size_t e = sci.find('e');
  std::string digits = sci.substr(0, 1) + (e > 2 ? sci.substr(2, e - 2) : std::string());
  const int exp10 = std::stoi(sci.substr(e + 1));
  std::string out = std::signbit(v) ? "-" : "";
  const int decpt = exp10 + 1;  // digits before the decimal point
  if (decpt > -4 && decpt <= 16) {  // Python's repr: fixed notation
    if (decpt <= 0) {
      out.append("0.").append(static_cast<std::size_t>(-decpt), '0').append(digits);
    } else if (static_cast<std::size_t>(decpt) >= digits.size()) {
      out += digits + std::string(static_cast<std::size_t>(decpt) - digits.size(), '0') + ".0";
    } else {
      out += digits.substr(0, static_cast<std::size_t>(decpt)) + "." + digits.substr(static_cast<std::size_t>(decpt));
    }
    return out;
  }
  out += digits.substr(0, 1);
  if (digits.size() > 1) out.append(".").append(digits, 1, std::string::npos);
  char ex[16];
  std::snprintf(ex, sizeof ex, "e%c%02d", exp10 < 0 ? '-' : '+', std::abs(exp10));
  return out + ex;
}

std::string describe(const toml::node& node) {
  if (auto s = node.value_exact<std::string>()) return "\"" + *s + "\"";
  if (auto b = node.value_exact<bool>()) return *b ? "true" : "false";
  if (auto i = node.value_exact<std::int64_t>()) return std::to_string(*i);
  if (auto d = node.value_exact<double>()) return format_double(*d);
  if (const toml::array* a = node.as_array()) {
    std::string s = "[";
    for (std::size_t i = 0; i < a->size(); ++i) s.append(i ? ", " : "").append(describe((*a)[i]));
    return s + "]";
  }
  if (node.is_table()) return "(a table)";
  std::ostringstream o;
  o << node.type();
  return o.str();
}

toml::table parse_text(const std::string& text, const std::string& source) {
  try {
    return toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    std::ostringstream m;
    m << "line " << e.source().begin.line << ", column " << e.source().begin.column << ": " << e.description();
    fail(source, m.str());
  }
}

std::string read_file(const std::string& path, const char* what) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) fail(path, "cannot open file for reading: file not found");
  if (fs::is_directory(st)) fail(path, std::string("is a directory, not a ") + what);
  if (!fs::is_regular_file(st))
    fail(path, std::string("is not a regular file (a device, FIFO or socket): expected a TOML ") + what);
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open file for reading (permission denied?)");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_atomically(const std::string& path, const std::string& text) {
  io::detail::write_atomically(path, text, [](const std::string& p, const std::string& what) { fail(p, what); });
}

void header_lines(const std::string& header, std::vector<std::string>& lines) {
  if (header.empty()) return;
  std::istringstream in(header);
  for (std::string line; std::getline(in, line);) lines.push_back(line.empty() ? "#" : "# " + line);
}

std::string join_lines(const std::vector<std::string>& lines) {
  std::string s;
  for (std::size_t i = 0; i < lines.size(); ++i) s += (i ? "\n" : "") + lines[i];
  const std::size_t first = s.find_first_not_of('\n');
  if (first == std::string::npos) return "\n";
  s = s.substr(first, s.find_last_not_of('\n') - first + 1);
  return s + "\n";
}

namespace {

constexpr std::string_view kCoefficientsComment =
    "rows wz [rad/s], xz [-], wp [rad/s], xp [-]: coefficients of ascending powers of theta2 [rad] (Polynomial)";

//! Rows of `width` finite numbers (at least `min_rows`); `what` describes a row for messages.
std::vector<std::vector<double>> read_rows(const toml::node& node, std::size_t width, std::size_t min_rows,
                                           const std::string& source, const std::string& path, const char* what) {
  const toml::array* a = node.as_array();
  const std::string expected = path + ": expected rows " + what;
  if (a == nullptr || a->size() < min_rows) fail(source, expected);
  std::vector<std::vector<double>> rows;
  for (const toml::node& r : *a) {
    const toml::array* row = r.as_array();
    if (row == nullptr || row->size() != width) fail(source, expected);
    std::vector<double> v;
    for (const toml::node& x : *row) {
      if (!x.is_integer() && !x.is_floating_point()) fail(source, expected);
      v.push_back(*x.value<double>());
      if (!std::isfinite(v.back())) fail(source, path + ": values must be finite");
    }
    rows.push_back(std::move(v));
  }
  return rows;
}

std::string rows_value(const std::vector<std::vector<double>>& rows) {
  if (rows.empty()) return "[]";
  std::string s = "[\n";
  for (const auto& r : rows) {
    s += "  [";
    for (std::size_t i = 0; i < r.size(); ++i) s += (i ? ", " : "") + format_double(r[i]);
    s += "],\n";
  }
  return s + "]";
}

}  // namespace

PostureSchedule read_schedule(const toml::node& node, const std::string& source, const std::string& path) {
  const toml::table* t = node.as_table();
  if (t == nullptr) fail(source, path + ": expected a table with mode and knots");
  for (const auto& [k, v] : *t) {
    const std::string_view key = k.str();
    if (key != "mode" && key != "knots" && key != "coefficients" && key != "theta_min" && key != "theta_max")
      fail(source, path + "." + std::string(key) +
                       ": unknown key (expected mode, knots; with mode = \"Polynomial\": coefficients, theta_min, theta_max)");
  }
  std::string mode = "Pchip";
  if (const toml::node* m = t->get("mode")) {
    auto s = m->value_exact<std::string>();
    if (!s) fail(source, path + ".mode = " + describe(*m) + " is invalid: expected \"Constant\", \"Pchip\" or \"Polynomial\"");
    mode = *s;
  }
  try {
    if (mode == "Polynomial") {
      if (t->contains("knots")) fail(source, path + ".knots: not used with mode = \"Polynomial\" (give coefficients)");
      const toml::node* c = t->get("coefficients");
      if (c == nullptr) fail(source, path + ".coefficients: missing (required with mode = \"Polynomial\")");
      const auto rows = read_rows(*c, kMaxScheduleDegree + 1, 4, source, path + ".coefficients",
                                  "[c0, c1, ...] of wz, xz, wp, xp (4 rows of 7 coefficients)");
      if (rows.size() != 4) fail(source, path + ".coefficients: expected 4 rows (wz, xz, wp, xp)");
      std::array<std::array<double, kMaxScheduleDegree + 1>, 4> coeffs{};
      for (std::size_t j = 0; j < 4; ++j) std::copy(rows[j].begin(), rows[j].end(), coeffs[j].begin());
      double range[2];
      const char* names[2] = {"theta_min", "theta_max"};
      for (int i = 0; i < 2; ++i) {
        const toml::node* n = t->get(names[i]);
        if (n == nullptr) fail(source, path + "." + names[i] + ": missing (required with mode = \"Polynomial\")");
        read_scalar(*n, range[i], source, path + "." + names[i]);
      }
      return PostureSchedule::polynomial(coeffs, range[0], range[1]);
    }
    if (mode != "Constant" && mode != "Pchip")
      fail(source, path + ".mode = \"" + mode + "\" is invalid: expected \"Constant\", \"Pchip\" or \"Polynomial\"");
    for (const char* k : {"coefficients", "theta_min", "theta_max"})
      if (t->contains(k)) fail(source, path + "." + k + ": only with mode = \"Polynomial\"");
    const toml::node* kn = t->get("knots");
    if (kn == nullptr) fail(source, path + ".knots: missing (rows [theta2, wz, xz, wp, xp])");
    const auto rows = read_rows(*kn, 5, 1, source, path + ".knots",
                                "[theta2, wz, xz, wp, xp] (rad, rad/s, -, rad/s, -)");
    std::vector<ScheduleKnot> knots;
    for (const auto& r : rows) knots.push_back(ScheduleKnot{r[0], BiquadParams{r[1], r[2], r[3], r[4]}});
    if (mode == "Constant") return PostureSchedule::constant(knots.front().params);
    return PostureSchedule::pchip(knots);
  } catch (const ConfigFileError&) {
    throw;
  } catch (const ConfigError& e) {  // PostureSchedule's own checks (knot count, increasing θ2, range)
    fail(source, path + ": " + e.what());
  }
}

void write_schedule(const PostureSchedule& s, std::vector<std::string>& lines) {
  const auto line = [&](std::string_view key, const std::string& value, std::string_view comment) {
    lines.push_back(std::string(key) + " = " + value + comment_suffix(comment));
  };
  if (s.mode() == ScheduleMode::Polynomial) {
    std::vector<std::vector<double>> rows;
    for (const auto& r : s.polynomial_coefficients()) rows.emplace_back(r.begin(), r.end());
    line("coefficients", rows_value(rows), kCoefficientsComment);
    line("mode", "\"Polynomial\"", "polynomial in θ2 per parameter, held outside [theta_min, theta_max]");
    line("theta_max", format_double(s.theta_max()), "[rad]");
    line("theta_min", format_double(s.theta_min()), "[rad]");
    return;
  }
  std::vector<std::vector<double>> rows;
  for (const ScheduleKnot& k : s.knots()) rows.push_back({k.theta2, k.params.wz, k.params.xz, k.params.wp, k.params.xp});
  line("knots", rows_value(rows), kScheduleKnotsComment);
  line("mode", std::string("\"").append(enum_name(s.mode())).append("\""), kScheduleModeComment);
}

}  // namespace ddscara::io_detail
