# Real-time servo benchmarks (per-tick median / p99 / max and share of the 50 µs tick at 20 kHz).
ddscara_add_benchmark(servo_bench servo_bench.cpp)
