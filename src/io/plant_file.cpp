// Plant files: the fields of plant_fields.hpp through the generic reader/writer of config_toml.hpp.
#include <ddscara/io/plant_fields.hpp>
#include <ddscara/io/plant_file.hpp>

#include "config_toml.hpp"

namespace ddscara {

sim::PlantConfig parse_plant_toml(const std::string& text, const std::string& source, const sim::PlantConfig& base) {
  const toml::table root = io_detail::parse_text(text, source);
  sim::PlantConfig config = base;
  io_detail::read_struct(root, config, source, "");
  return config;  // ranges: PlantConfig::validate (ddscara::sim) when the Plant is built
}

sim::PlantConfig load_plant_config(const std::string& path, const sim::PlantConfig& base) {
  return parse_plant_toml(io_detail::read_file(path, "plant file"), path, base);
}

std::string plant_to_toml(const sim::PlantConfig& config, const std::string& header) {
  std::vector<std::string> lines;
  io_detail::header_lines(header, lines);
  io_detail::write_struct(config, "", lines);
  return io_detail::join_lines(lines);
}

void save_plant_config(const sim::PlantConfig& config, const std::string& path, const std::string& header) {
  io_detail::write_atomically(path, plant_to_toml(config, header));
}

namespace sim {
PlantConfig PlantConfig::load(const std::string& path, const PlantConfig& base) { return load_plant_config(path, base); }
PlantConfig PlantConfig::from_toml(const std::string& text, const PlantConfig& base, const std::string& source) {
  return parse_plant_toml(text, source, base);
}
PlantConfig PlantConfig::load(const std::string& path) { return load_plant_config(path, PlantConfig{}); }
PlantConfig PlantConfig::from_toml(const std::string& text) { return parse_plant_toml(text, "<string>", PlantConfig{}); }
std::string PlantConfig::to_toml(const std::string& header) const { return plant_to_toml(*this, header); }
void PlantConfig::save(const std::string& path, const std::string& header) const { save_plant_config(*this, path, header); }
}  // namespace sim

}  // namespace ddscara
