// Servo files: the fields of servo_fields.hpp through the generic reader/writer of config_toml.hpp.
#include <ddscara/io/servo_file.hpp>
#include <ddscara/io/servo_fields.hpp>

#include "config_toml.hpp"

namespace ddscara {

ServoConfig parse_servo_toml(const std::string& text, const std::string& source, const ServoConfig& base) {
  const toml::table root = io_detail::parse_text(text, source);
  ServoConfig config = base;
  io_detail::read_struct(root, config, source, "");
  // The range checks of the servo itself; its messages name "ServoConfig.<key path>", the file's
  // keys are the key paths.
  std::string why;
  if (!config.validate<false>(&why)) {
    const std::string prefix = "ServoConfig.";
    for (std::size_t pos; (pos = why.find(prefix)) != std::string::npos;) why.erase(pos, prefix.size());
    io_detail::fail(source, why);
  }
  return config;
}

ServoConfig load_servo_config(const std::string& path, const ServoConfig& base) {
  return parse_servo_toml(io_detail::read_file(path, "servo file"), path, base);
}

std::string servo_to_toml(const ServoConfig& config, const std::string& header) {
  std::vector<std::string> lines;
  io_detail::header_lines(header, lines);
  io_detail::write_struct(config, "", lines);
  return io_detail::join_lines(lines);
}

void save_servo_config(const ServoConfig& config, const std::string& path, const std::string& header) {
  io_detail::write_atomically(path, servo_to_toml(config, header));
}

ServoConfig ServoConfig::load(const std::string& path, const ServoConfig& base) { return load_servo_config(path, base); }
ServoConfig ServoConfig::from_toml(const std::string& text, const ServoConfig& base, const std::string& source) {
  return parse_servo_toml(text, source, base);
}
ServoConfig ServoConfig::load(const std::string& path) { return load_servo_config(path, ServoConfig{}); }
ServoConfig ServoConfig::from_toml(const std::string& text) { return parse_servo_toml(text, "<string>", ServoConfig{}); }
std::string ServoConfig::to_toml(const std::string& header) const { return servo_to_toml(*this, header); }
void ServoConfig::save(const std::string& path, const std::string& header) const { save_servo_config(*this, path, header); }

}  // namespace ddscara
