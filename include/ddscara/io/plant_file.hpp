#pragma once
//! Plant files in TOML: parse, load, write (atomically). Part of ddscara::io (compiled, toml++ stays
//! in src/io; only the PlantConfig struct of ddscara/sim/plant.hpp is used, so ddscara::io does not
//! need SUNDIALS). The keys are the fields of plant_fields.hpp (docs/config.md):
//!   coulomb_width = 0.01 ...; integrator = "Auto"; current_offset = [0.0, 0.0]; encoder_counts_per_rev = [n, n]
//!   [base]  enabled, inertia, stiffness, damping
//!   [[joints]]  compliant, stiffness, damping, transferred_inertia   # joints[0], then joints[1]
//! A file holds the CHANGES to a base configuration (usually PlantConfig::paper_default(model)).
//! Unknown keys and wrong types are errors; the value ranges are checked by PlantConfig::validate()
//! (ddscara::sim) when the Plant is built, as before.

#include <ddscara/io/config_file_error.hpp>
#include <ddscara/sim/plant.hpp>

#include <string>

namespace ddscara {

//! `base` with the TOML text's keys applied; `source` names it in messages. Throws ConfigFileError.
sim::PlantConfig parse_plant_toml(const std::string& text, const std::string& source = "<string>",
                                  const sim::PlantConfig& base = sim::PlantConfig{});

//! Reads a plant file onto `base` (see parse_plant_toml). Throws ConfigFileError.
sim::PlantConfig load_plant_config(const std::string& path, const sim::PlantConfig& base = sim::PlantConfig{});

//! Every field of `config` as TOML text, keys sorted, each with its comment; `header` lines first.
std::string plant_to_toml(const sim::PlantConfig& config, const std::string& header = "");

//! Writes plant_to_toml(config, header) to `path` atomically. Throws ConfigFileError on I/O failure.
void save_plant_config(const sim::PlantConfig& config, const std::string& path, const std::string& header = "");

}  // namespace ddscara
