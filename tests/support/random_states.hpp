#pragma once
//! Seeded random states and models for property tests. DDSCARA_TEST_SEED / DDSCARA_TEST_COUNT
//! override the seed and the number of samples.

#include <ddscara/core/presets.hpp>
#include <ddscara/core/types.hpp>

#include <cstdlib>
#include <random>

namespace ddscara::test {

inline unsigned seed() {
  const char* s = std::getenv("DDSCARA_TEST_SEED");
  return s ? static_cast<unsigned>(std::strtoul(s, nullptr, 10)) : 42u;
}
inline int sample_count(int fallback = 200) {
  const char* s = std::getenv("DDSCARA_TEST_COUNT");
  return s ? std::atoi(s) : fallback;
}

class Randomizer {
 public:
  explicit Randomizer(unsigned s = seed()) : gen_(s) {}
  double uniform(double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(gen_); }
  JointVec<> joint(double lo, double hi) { return JointVec<>(uniform(lo, hi), uniform(lo, hi)); }
  //! A random but physically valid arm (random N in [1, 150] when geared).
  RobotParams robot(bool geared) {
    RobotParams p = paper_ddscara();
    for (auto& j : p.joints) {
      j.link_length = uniform(0.1, 0.5);
      j.com_distance = uniform(0.02, j.link_length);
      j.link_mass = uniform(0.2, 5.0);
      j.link_inertia = uniform(0.0, 0.05);
      j.rotor_inertia = uniform(0.0, 0.01);
      j.ratio = geared ? uniform(1.0, 150.0) : 1.0;
      j.viscous = uniform(0.0, 0.1);
      j.coulomb = uniform(0.0, 0.5);
      j.torque_constant = uniform(0.2, 3.0);
      j.resistance = uniform(0.2, 3.0);
    }
    p.elbow_body = LumpedBody{uniform(0.0, 3.0), uniform(0.0, 0.01)};
    p.payload = LumpedBody{uniform(0.0, 3.0), uniform(0.0, 0.01)};
    return p;
  }

 private:
  std::mt19937_64 gen_;
};

}  // namespace ddscara::test
