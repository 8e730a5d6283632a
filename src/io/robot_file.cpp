#include <ddscara/core/presets.hpp>
#include <ddscara/io/robot_file.hpp>

#include "atomic_write.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <unistd.h>

namespace ddscara {
namespace {

struct Field {
  const char* key;
  double JointParams::*member;
  const char* unit;
};

constexpr Field kJointFields[] = {
    {"link_length", &JointParams::link_length, "m"},
    {"com_distance", &JointParams::com_distance, "m"},
    {"link_mass", &JointParams::link_mass, "kg"},
    {"link_inertia", &JointParams::link_inertia, "kg·m², about the link's centre of mass"},
    {"rotor_inertia", &JointParams::rotor_inertia, "kg·m², motor side"},
    {"ratio", &JointParams::ratio, "-, reduction ratio N (1 = direct drive)"},
    {"viscous", &JointParams::viscous, "N·m·s/rad, motor side"},
    {"coulomb", &JointParams::coulomb, "N·m, motor side"},
    {"torque_constant", &JointParams::torque_constant, "N·m/A"},
    {"resistance", &JointParams::resistance, "Ω, phase"},
    {"inductance", &JointParams::inductance, "H, phase"},
    {"continuous_current", &JointParams::continuous_current, "A"},
    {"peak_current", &JointParams::peak_current, "A"},
    {"torque_limit", &JointParams::torque_limit, "N·m, motor side"},
    {"position_min", &JointParams::position_min, "rad, link side"},
    {"position_max", &JointParams::position_max, "rad, link side"},
};

[[noreturn]] void fail(const std::string& source, const std::string& what) {
  throw RobotFileError(source + ": " + what);
}

double read_number(const toml::node& node, const std::string& source, const std::string& path) {
  if (auto v = node.value<double>()) {
    if (!std::isfinite(*v)) fail(source, path + " = " + std::to_string(*v) + " is invalid: must be finite");
    return *v;
  }
  std::ostringstream m;
  m << path << " (line " << node.source().begin.line << "): expected a number, got " << node.type();
  fail(source, m.str());
}

void read_body(const toml::table& t, const std::string& source, const std::string& name, LumpedBody* body) {
  for (const auto& [k, node] : t) {
    const std::string key(k.str());
    const std::string path = name + "." + key;
    if (key == "mass") body->mass = read_number(node, source, path);
    else if (key == "inertia") body->inertia = read_number(node, source, path);
    else fail(source, path + ": unknown key (expected mass or inertia)");
  }
}

void read_joint(const toml::table& t, const std::string& source, const std::string& name, JointParams* j,
                bool all_required) {
  if (all_required) {
    for (const Field& f : kJointFields)
      if (!t.contains(f.key))
        fail(source, name + "." + f.key + ": missing (every joint key is required with preset = \"none\")");
  }
  for (const auto& [k, node] : t) {
    const std::string key(k.str());
    bool found = false;
    for (const Field& f : kJointFields) {
      if (key == f.key) {
        j->*(f.member) = read_number(node, source, name + "." + key);
        found = true;
        break;
      }
    }
    if (!found) fail(source, name + "." + key + ": unknown key");
  }
}

}  // namespace

RobotParams parse_robot_toml(const std::string& text, const std::string& source, const RobotFileOptions& options) {
  toml::table root;
  try {
    root = toml::parse(text, source);
  } catch (const toml::parse_error& e) {
    std::ostringstream m;
    m << "line " << e.source().begin.line << ", column " << e.source().begin.column << ": " << e.description();
    fail(source, m.str());
  }
  RobotParams p = paper_ddscara();
  bool from_scratch = false;
  if (auto preset = root["preset"]) {
    auto name = preset.value<std::string>();
    if (!name) fail(source, "preset: expected a string (\"paper_ddscara\", \"paper_reducer\" or \"none\")");
    if (*name == "paper_ddscara") p = paper_ddscara();
    else if (*name == "paper_reducer") p = paper_reducer(100.0);
    else if (*name == "none") {
      p = RobotParams{};
      from_scratch = true;
    }
    else fail(source, "preset = \"" + *name + "\" is invalid: must be \"paper_ddscara\", \"paper_reducer\" or \"none\"");
  }
  for (const auto& [k, node] : root) {
    const std::string key(k.str());
    if (key == "preset") continue;
    if (key == "copper_loss_phase_factor") {
      p.copper_loss_phase_factor = read_number(node, source, key);
    } else if (key == "joint0" || key == "joint1") {
      const toml::table* t = node.as_table();
      if (t == nullptr) fail(source, key + ": expected a table [" + key + "]");
      read_joint(*t, source, key, &p.joints[key == "joint0" ? 0 : 1], from_scratch);
    } else if (key == "elbow_body" || key == "payload") {
      const toml::table* t = node.as_table();
      if (t == nullptr) fail(source, key + ": expected a table [" + key + "]");
      read_body(*t, source, key, key == "elbow_body" ? &p.elbow_body : &p.payload);
    } else {
      fail(source, key + ": unknown key (expected preset, copper_loss_phase_factor, joint0, joint1, elbow_body, payload)");
    }
  }
  if (from_scratch) {
    for (const char* j : {"joint0", "joint1"})
      if (!root.contains(j)) fail(source, std::string(j) + ": missing table (required with preset = \"none\")");
  }
  // Messages use joints[i]; the file says joint<i>.
  const auto file_names = [](std::string why) {
    for (const char* i : {"0", "1"}) {
      const std::string from = std::string("joints[") + i + "].", to = std::string("joint") + i + ".";
      for (std::size_t pos; (pos = why.find(from)) != std::string::npos;) why.replace(pos, from.size(), to);
    }
    return why;
  };
  std::string why;
  if (!p.validate<false>(&why)) fail(source, file_names(why));
  if (!options.allow_implausible) {
    try {
      check_plausible(p, options.bounds);
    } catch (const ConfigError& e) {
      fail(source, file_names(e.what()));
    }
  }
  return p;
}

RobotParams load_robot(const std::string& path, const RobotFileOptions& options) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (!fs::exists(st)) fail(path, "cannot open file for reading: file not found");
  if (fs::is_directory(st)) fail(path, "is a directory, not a robot file");
  if (!fs::is_regular_file(st)) fail(path, "is not a regular file (a device, FIFO or socket): expected a TOML robot file");
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open file for reading (permission denied?)");
  std::ostringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  if (text.find_first_not_of(" \t\r\n") == std::string::npos)
    fail(path, "is empty: expected a TOML robot file (write preset = \"paper_ddscara\" for the default robot)");
  return parse_robot_toml(text, path, options);
}

std::string robot_to_toml(const RobotParams& p) {
  p.validate<true>();
  std::ostringstream o;
  o << std::setprecision(17);
  o << "# ddscara robot file (SI units). Joint 0 = shoulder (axis 0), joint 1 = elbow (axis 1).\n";
  o << "preset = \"none\"\n";
  o << "copper_loss_phase_factor = " << p.copper_loss_phase_factor
    << "  # 1 = eq. (29) as printed; 3 = three-phase motor with Kt in N·m/A_rms\n";
  for (int i = 0; i < kNumJoints; ++i) {
    o << "\n[joint" << i << "]\n";
    for (const Field& f : kJointFields) {
      o << f.key << " = " << std::showpoint << p.joints[static_cast<std::size_t>(i)].*(f.member) << std::noshowpoint
        << "  # [" << f.unit << "]\n";
    }
  }
  o << "\n[elbow_body]  # carried at the end of link 0 (the elbow motor)\n";
  o << "mass = " << std::showpoint << p.elbow_body.mass << "  # [kg]\ninertia = " << p.elbow_body.inertia
    << "  # [kg·m²]\n";
  o << "\n[payload]  # carried at the tool point\n";
  o << "mass = " << p.payload.mass << "  # [kg]\ninertia = " << p.payload.inertia << std::noshowpoint
    << "  # [kg·m²]\n";
  return o.str();
}

void save_robot(const RobotParams& params, const std::string& path) {
  io::detail::write_atomically(path, robot_to_toml(params), [](const std::string& p, const std::string& what) { fail(p, what); });
}

}  // namespace ddscara
