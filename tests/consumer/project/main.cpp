// A tiny outside program linking ddscara::core and ddscara::io from an installed tree.
#include <ddscara/ddscara.hpp>
#include <ddscara/io/servo_file.hpp>

#include <cmath>
#include <cstdio>

int main() {
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  const ddscara::ScurveTrajectory move(ddscara::JointVec<>(0.0, 0.0), ddscara::JointVec<>(0.0, 1.5707963), 0.4);
  const ddscara::CopperLoss loss = ddscara::copper_loss(model, move);
  const ddscara::JointVec<> i = ddscara::feedforward_current(model, move.sample(0.1).q, move.sample(0.1).v,
                                                             move.sample(0.1).a);
  if (!(loss.total > 0.0) || !i.allFinite()) return 1;
  // The servo file of data/, loaded and run for one tick at rest.
  const ddscara::ServoConfig servo_config = ddscara::load_servo_config(DDSCARA_DATA_DIR "/servo_paper.toml");
  if (servo_config.axes[1].filters.slots[1].schedule.knot_count() != 9) return 2;
  ddscara::Servo servo(model, servo_config);
  ddscara::ServoInput in;
  in.bus_voltage = servo_config.bus_voltage_nominal;
  const ddscara::ServoOutput out = servo.step(in);
  if (!out.pwm_enabled || out.faults != 0) return 3;
  std::printf("copper loss %.6f J, I_FF(0.1 s) = (%.4f, %.4f) A, servo file: Kvp = %.3f A/(rad/s)\nconsumer ok\n",
              loss.total, i(0), i(1), servo_config.axes[0].velocity_gain);
  return 0;
}
