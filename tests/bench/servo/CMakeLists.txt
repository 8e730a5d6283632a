# Real-time servo benchmarks (per-tick median / p99 / max and share of the 50 µs tick at 20 kHz).
ddscara_add_benchmark(servo_bench servo_bench.cpp)
# TEMPORARY: split servo vs the pre-split header in one process (deleted before the branch is finished).
ddscara_add_benchmark(servo_split_bench ${PROJECT_SOURCE_DIR}/tests/servo/legacy/servo_split_bench.cpp)
