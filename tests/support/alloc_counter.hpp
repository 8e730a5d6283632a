#pragma once
//! Counting replacement of the global allocation functions, for "never allocates" tests.
//! Include this header in exactly ONE translation unit of a test executable; then wrap the code
//! under test in an AllocationGuard and check count() == 0.

#include <atomic>
#include <cstdlib>
#include <new>

namespace ddscara::test {

inline std::atomic<long>& allocation_counter() {
  static std::atomic<long> n{0};
  return n;
}
inline std::atomic<bool>& counting_enabled() {
  static std::atomic<bool> on{false};
  return on;
}

//! Counts heap allocations made while it is alive (any thread).
class AllocationGuard {
 public:
  AllocationGuard() {
    allocation_counter() = 0;
    counting_enabled() = true;
  }
  ~AllocationGuard() { counting_enabled() = false; }
  AllocationGuard(const AllocationGuard&) = delete;
  AllocationGuard& operator=(const AllocationGuard&) = delete;
  long count() const { return allocation_counter().load(); }
};

}  // namespace ddscara::test

inline void* ddscara_test_counted_alloc(std::size_t n) {
  if (ddscara::test::counting_enabled()) ++ddscara::test::allocation_counter();
  if (void* p = std::malloc(n == 0 ? 1 : n)) return p;
  throw std::bad_alloc();
}

void* operator new(std::size_t n) { return ddscara_test_counted_alloc(n); }
void* operator new[](std::size_t n) { return ddscara_test_counted_alloc(n); }
void* operator new(std::size_t n, std::align_val_t al) {
  if (ddscara::test::counting_enabled()) ++ddscara::test::allocation_counter();
  const std::size_t a = static_cast<std::size_t>(al);
  if (void* p = std::aligned_alloc(a, (n + a - 1) / a * a)) return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n, std::align_val_t al) { return operator new(n, al); }
// The nothrow forms too (std::stable_sort's temporary buffer uses them): left to the runtime, their memory
// would come back through the replaced operator delete above (free), which AddressSanitizer reports as an
// alloc-dealloc mismatch.
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  if (ddscara::test::counting_enabled()) ++ddscara::test::allocation_counter();
  return std::malloc(n == 0 ? 1 : n);
}
void* operator new[](std::size_t n, const std::nothrow_t& t) noexcept { return operator new(n, t); }
void* operator new(std::size_t n, std::align_val_t al, const std::nothrow_t&) noexcept {
  if (ddscara::test::counting_enabled()) ++ddscara::test::allocation_counter();
  const std::size_t a = static_cast<std::size_t>(al);
  return std::aligned_alloc(a, (n + a - 1) / a * a);
}
void* operator new[](std::size_t n, std::align_val_t al, const std::nothrow_t& t) noexcept {
  return operator new(n, al, t);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { std::free(p); }
