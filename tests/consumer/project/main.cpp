// A tiny outside program linking ddscara::core from an installed tree.
#include <ddscara/ddscara.hpp>

#include <cmath>
#include <cstdio>

int main() {
  const ddscara::ScaraModel model(ddscara::paper_ddscara());
  const ddscara::ScurveTrajectory move(ddscara::JointVec<>(0.0, 0.0), ddscara::JointVec<>(0.0, 1.5707963), 0.4);
  const ddscara::CopperLoss loss = ddscara::copper_loss(model, move);
  const ddscara::JointVec<> i = ddscara::feedforward_current(model, move.sample(0.1).q, move.sample(0.1).v,
                                                             move.sample(0.1).a);
  if (!(loss.total > 0.0) || !i.allFinite()) return 1;
  std::printf("copper loss %.6f J, I_FF(0.1 s) = (%.4f, %.4f) A\nconsumer ok\n", loss.total, i(0), i(1));
  return 0;
}
