// The probe path allocates nothing after warm-up: a counting allocator (global operator new and
// delete in every variant, and malloc, calloc, realloc and the aligned allocators, which Eigen
// and the C library use) counts every allocation the probing thread makes over 10,000 probe calls
// moving in and out of a dense and a wavelet model, with display-rate field evaluations among them.
// The sanitizers own malloc: under them the counter is not installed and the test skips.
#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <new>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "capi_models.h"
#include "capi_probe.h"

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define GF_COUNTING_ALLOCATOR 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
#define GF_COUNTING_ALLOCATOR 0
#endif
#endif
#ifndef GF_COUNTING_ALLOCATOR
#define GF_COUNTING_ALLOCATOR 1
#endif

namespace {
// Counted on the thread that turned counting on only (OpenBLAS or gtest threads do not count).
thread_local bool t_counting = false;
// GF_ALLOCATION_TRAP=1: stop at the first counted allocation (SIGTRAP), for a debugger's backtrace.
bool g_trap = std::getenv("GF_ALLOCATION_TRAP") != nullptr;
inline void count(std::atomic<long>& counter) {
  if (!t_counting) return;
  ++counter;
  if (g_trap) std::raise(SIGTRAP);
}
std::atomic<long> g_news{0}, g_mallocs{0};
}  // namespace

#if GF_COUNTING_ALLOCATOR
extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);

void* malloc(std::size_t n) {
  count(g_mallocs);
  return __libc_malloc(n);
}
void* calloc(std::size_t a, std::size_t b) {
  count(g_mallocs);
  return __libc_calloc(a, b);
}
void* realloc(void* p, std::size_t n) {
  count(g_mallocs);
  return __libc_realloc(p, n);
}
void* memalign(std::size_t alignment, std::size_t n) {
  count(g_mallocs);
  return __libc_memalign(alignment, n);
}
void* aligned_alloc(std::size_t alignment, std::size_t n) {
  count(g_mallocs);
  return __libc_memalign(alignment, n);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t n) {
  count(g_mallocs);
  *out = __libc_memalign(alignment, n);
  return *out ? 0 : ENOMEM;
}
void free(void* p) { __libc_free(p); }
}

namespace {
void* counted_new(std::size_t n) {
  count(g_news);
  if (void* p = __libc_malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
void* counted_new_aligned(std::size_t n, std::align_val_t a) {
  count(g_news);
  if (void* p = __libc_memalign(static_cast<std::size_t>(a), n ? n : 1)) return p;
  throw std::bad_alloc();
}
}  // namespace

void* operator new(std::size_t n) { return counted_new(n); }
void* operator new[](std::size_t n) { return counted_new(n); }
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t n, const std::nothrow_t&) noexcept {
  try {
    return counted_new(n);
  } catch (...) {
    return nullptr;
  }
}
void* operator new(std::size_t n, std::align_val_t a) { return counted_new_aligned(n, a); }
void* operator new[](std::size_t n, std::align_val_t a) { return counted_new_aligned(n, a); }
void operator delete(void* p) noexcept { __libc_free(p); }
void operator delete[](void* p) noexcept { __libc_free(p); }
void operator delete(void* p, std::size_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::size_t) noexcept { __libc_free(p); }
void operator delete(void* p, std::align_val_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { __libc_free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { __libc_free(p); }
#endif

namespace gf::test {
namespace {

struct Counts {
  long news = 0, mallocs = 0;
  std::set<int> contact_counts;  // the distinct contact set sizes seen while counting (filled after)
};

Counts probe_and_count(const std::string& path) {
  Counts c;
  ModelHandle model;
  EXPECT_EQ(gf_model_open(path.c_str(), &model.p), GF_OK) << gf_last_error();
  if (!model.p) return c;
  SimulatorHandle sim;
  EXPECT_EQ(gf_simulator_create(model.p, nullptr, &sim.p), GF_OK) << gf_last_error();
  if (!sim.p) return c;
  ProbePath path_ = probe_path(model.p);
  path_.radius = 0.6;  // a wide tool pressed deep: contact sets of 0 to about 15 vertices on this mesh
  path_.in = 0.2;
  const std::size_t n = gf_model_num_vertices(model.p);
  std::vector<double> u(3 * n);
  gf_probe_result r;
  double tip[3];
  // Warm-up: several periods (every contact set size the path reaches, a capacitance
  // refactorisation, the accumulators' rebuilds), and the display's first evaluations.
  for (long t = 0; t < 4 * path_.period; ++t) {
    path_.tip(t, tip);
    EXPECT_EQ(gf_simulator_probe(sim.p, tip, path_.radius, &r), GF_OK) << gf_simulator_last_error(sim.p);
    if (t % 50 == 0) {
      EXPECT_EQ(gf_simulator_displacements(sim.p, u.data(), n), GF_OK);
    }
  }
  g_news = 0;
  g_mallocs = 0;
  bool ok = true;
  std::vector<int> contacts(10000);  // allocated before counting starts
  t_counting = true;
  for (long t = 0; t < 10000; ++t) {
    path_.tip(t, tip);
    ok &= gf_simulator_probe(sim.p, tip, path_.radius, &r) == GF_OK;
    contacts[static_cast<std::size_t>(t)] = r.contact_vertices;
    if (t % 100 == 0) ok &= gf_simulator_displacements(sim.p, u.data(), n) == GF_OK;
  }
  t_counting = false;
  EXPECT_TRUE(ok) << gf_simulator_last_error(sim.p);
  c.contact_counts.insert(contacts.begin(), contacts.end());
  c.news = g_news;
  c.mallocs = g_mallocs;
  return c;
}

void expect_no_allocations(const std::string& path) {
  if (!GF_COUNTING_ALLOCATOR) GTEST_SKIP() << "a sanitizer owns malloc: the counting allocator is not installed";
  const Counts c = probe_and_count(path);
  EXPECT_EQ(c.news, 0) << "operator new calls over 10,000 probes";
  EXPECT_EQ(c.mallocs, 0) << "malloc-family calls over 10,000 probes";
  // The probe went in and out: no contact, and several contact set sizes.
  EXPECT_TRUE(c.contact_counts.count(0));
  EXPECT_GE(c.contact_counts.size(), 3u);
}

TEST(CapiAllocations, TenThousandProbesAfterWarmUpAllocateNothingOnADenseModel) {
  expect_no_allocations(capi_sphere_files(2).dense);
}

TEST(CapiAllocations, TenThousandProbesAfterWarmUpAllocateNothingOnAWaveletModel) {
  expect_no_allocations(capi_sphere_files(2).sparse);
}

TEST(CapiAllocations, TheCounterSeesAnAllocation) {
  if (!GF_COUNTING_ALLOCATOR) GTEST_SKIP() << "a sanitizer owns malloc: the counting allocator is not installed";
  g_news = 0;
  g_mallocs = 0;
  t_counting = true;
  static std::vector<double>* volatile v;  // volatile: the pairs below cannot be elided
  static void* volatile m;
  v = new std::vector<double>(100);
  m = std::malloc(16);
  t_counting = false;
  std::free(m);
  delete v;
  EXPECT_GE(g_news.load(), 1);
  EXPECT_GE(g_mallocs.load(), 1);
}

}  // namespace
}  // namespace gf::test
