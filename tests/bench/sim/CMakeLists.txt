# Simulator benchmarks: real-time factor of the square task (Fig. 15) per integrator, plant tick,
# frequency response and filter placement.
ddscara_add_benchmark(sim_bench sim_bench.cpp LIBS ddscara_sim)
