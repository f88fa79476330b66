/* haptic_loop: a simulated force-feedback device on the C API (gf/gf.h, docs/c-api.md).
 *
 *   haptic_loop MODEL [SECONDS]
 *
 * A device thread runs at 1 kHz (absolute deadlines, clock_nanosleep): each tick it moves a
 * spherical tool tip sinusoidally (1 Hz) in and out of the model along the outward normal at its
 * top vertex, calls gf_simulator_probe and "renders" the force. About 60 times a second it also
 * writes the displacement field into a lock-free triple buffer (C11 atomics) that a display thread
 * reads at ~60 Hz. At the end it prints the tick-time percentiles (the device thread's work per
 * tick: the probe, and on display ticks the field too), the probe's own solve times, and the
 * deadline misses (ticks whose work ended after the next tick's deadline).
 * Exit status: 0 on success, 1 when the model cannot be used, 2 for bad arguments.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <gf/gf.h>

enum { kRateHz = 1000, kDisplayEvery = 16 /* ticks: ~60 Hz */ };
static const int64_t kPeriodNs = 1000000000 / kRateHz;

/* Triple buffer: the writer fills `back`, then swaps it with the shared middle index (marked
 * fresh); the reader swaps its `front` with the middle when that is fresh. Neither ever waits. */
typedef struct {
  double* slot[3];
  atomic_uint middle; /* index | kFresh */
  unsigned back, front;
} TripleBuffer;
enum { kFresh = 4u };

static void tb_publish(TripleBuffer* tb) { tb->back = atomic_exchange(&tb->middle, tb->back | kFresh) & 3u; }
static int tb_acquire(TripleBuffer* tb) { /* 1 when a new frame is in front */
  if (!(atomic_load(&tb->middle) & kFresh)) return 0;
  tb->front = atomic_exchange(&tb->middle, tb->front) & 3u;
  return 1;
}

typedef struct {
  gf_simulator* sim;
  size_t n;
  double top[3], normal[3], radius, in, out;
  double seconds;
  TripleBuffer tb;
  atomic_int done;
  /* Results (device thread). */
  double* tick_us;
  double* solve_us;
  long ticks, misses, touching, failures;
  double max_force;
  char error[256];
  /* Display thread. */
  long frames;
  double max_displacement;
} Loop;

static int64_t now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (int64_t)t.tv_sec * 1000000000 + t.tv_nsec;
}
static struct timespec to_timespec(int64_t ns) {
  struct timespec t;
  t.tv_sec = (time_t)(ns / 1000000000);
  t.tv_nsec = (long)(ns % 1000000000);
  return t;
}

static void* device(void* arg) {
  Loop* L = (Loop*)arg;
  const long total = (long)(L->seconds * kRateHz);
  int64_t next = now_ns() + kPeriodNs;
  for (long t = 0; t < total; ++t) {
    const struct timespec deadline = to_timespec(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, NULL) == EINTR) {
    }
    const int64_t start = now_ns();
    const double phase = 2 * M_PI * (double)t / kRateHz; /* 1 Hz */
    const double depth = -L->out + (L->in + L->out) * 0.5 * (1 - cos(phase));
    double tip[3];
    for (int a = 0; a < 3; ++a) tip[a] = L->top[a] + L->normal[a] * (L->radius - depth);
    gf_probe_result r;
    const gf_status s = gf_simulator_probe(L->sim, tip, L->radius, &r);
    if (s != GF_OK) {
      if (!L->failures++)
        snprintf(L->error, sizeof L->error, "%s: %s", gf_status_string(s), gf_simulator_last_error(L->sim));
      r.microseconds = 0;
      r.contact_vertices = 0;
      r.force[0] = r.force[1] = r.force[2] = 0;
    }
    /* The device would render r.force here. */
    const double f = sqrt(r.force[0] * r.force[0] + r.force[1] * r.force[1] + r.force[2] * r.force[2]);
    if (f > L->max_force) L->max_force = f;
    if (r.contact_vertices > 0) ++L->touching;
    if (t % kDisplayEvery == 0 && gf_simulator_displacements(L->sim, L->tb.slot[L->tb.back], L->n) == GF_OK)
      tb_publish(&L->tb);
    const int64_t end = now_ns();
    L->tick_us[t] = (double)(end - start) / 1000.0;
    L->solve_us[t] = r.microseconds;
    L->ticks = t + 1;
    if (end > next + kPeriodNs) ++L->misses; /* the next tick's deadline has passed */
    next += kPeriodNs;
    while (next <= end) next += kPeriodNs; /* a late tick: on to the next deadline still ahead */
  }
  atomic_store(&L->done, 1);
  return NULL;
}

static void* display(void* arg) {
  Loop* L = (Loop*)arg;
  int64_t next = now_ns();
  const int64_t period = 1000000000 / 60;
  while (!atomic_load(&L->done)) {
    if (tb_acquire(&L->tb)) {
      const double* u = L->tb.slot[L->tb.front];
      double worst = 0;
      for (size_t i = 0; i < L->n; ++i) {
        const double m = sqrt(u[3 * i] * u[3 * i] + u[3 * i + 1] * u[3 * i + 1] + u[3 * i + 2] * u[3 * i + 2]);
        if (m > worst) worst = m;
      }
      if (worst > L->max_displacement) L->max_displacement = worst;
      ++L->frames; /* a renderer would draw rest positions + u here */
    }
    next += period;
    const struct timespec deadline = to_timespec(next);
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, NULL) == EINTR) {
    }
  }
  return NULL;
}

static int compare(const void* a, const void* b) {
  const double x = *(const double*)a, y = *(const double*)b;
  return (x > y) - (x < y);
}
static double percentile(const double* sorted, long n, double p) {
  if (n <= 0) return 0;
  long i = (long)ceil(p / 100.0 * (double)n) - 1;
  if (i < 0) i = 0;
  if (i >= n) i = n - 1;
  return sorted[i];
}
static void print_percentiles(const char* what, double* v, long n) {
  qsort(v, (size_t)n, sizeof *v, compare);
  printf("%-10s p50 %8.2f us  p99 %8.2f us  p99.9 %8.2f us  max %8.2f us\n", what, percentile(v, n, 50),
         percentile(v, n, 99), percentile(v, n, 99.9), n ? v[n - 1] : 0.0);
}

static void usage(FILE* to) {
  fprintf(to,
          "usage: haptic_loop MODEL [SECONDS]\n"
          "  A simulated 1 kHz haptic device probing MODEL (any gf model file) with a sphere moving in and\n"
          "  out of its top, and a ~60 Hz display thread reading the displacements through a lock-free\n"
          "  triple buffer. Prints tick-time percentiles and deadline misses. SECONDS defaults to 5.\n"
          "example:\n"
          "  haptic_loop ico.greens.h5 10\n");
}

int main(int argc, char** argv) {
  if (argc >= 2 && (!strcmp(argv[1], "--help") || !strcmp(argv[1], "-h"))) {
    usage(stdout);
    return 0;
  }
  if (argc >= 2 && !strcmp(argv[1], "--version")) {
    printf("haptic_loop (gf %s)\n", gf_version());
    return 0;
  }
  if (argc < 2 || argc > 3) {
    usage(stderr);
    return 2;
  }
  double seconds = 5;
  if (argc == 3) {
    char* end = NULL;
    seconds = strtod(argv[2], &end);
    if (!end || *end || !(seconds > 0) || seconds > 86400) {
      fprintf(stderr, "haptic_loop: SECONDS must be a number in (0, 86400], not '%s'\n", argv[2]);
      usage(stderr);
      return 2;
    }
  }
  gf_model* model = NULL;
  gf_status s = gf_model_open(argv[1], &model);
  if (s != GF_OK) {
    fprintf(stderr, "haptic_loop: %s (%s)\n", gf_last_error(), gf_status_string(s));
    return 1;
  }
  Loop L;
  memset(&L, 0, sizeof L);
  L.seconds = seconds;
  L.n = gf_model_num_vertices(model);
  double* V = malloc(3 * L.n * sizeof *V);
  double* N = malloc(3 * L.n * sizeof *N);
  const long total = (long)(seconds * kRateHz);
  L.tick_us = calloc((size_t)total + 1, sizeof *L.tick_us);
  L.solve_us = calloc((size_t)total + 1, sizeof *L.solve_us);
  for (int i = 0; i < 3; ++i) L.tb.slot[i] = calloc(3 * L.n, sizeof(double));
  if (!V || !N || !L.tick_us || !L.solve_us || !L.tb.slot[0] || !L.tb.slot[1] || !L.tb.slot[2]) {
    fprintf(stderr, "haptic_loop: out of memory\n");
    return 1;
  }
  gf_model_rest_positions(model, V, L.n);
  gf_model_vertex_normals(model, N, L.n);
  /* The top vertex and the model's size set the tool and the stroke. */
  size_t top = 0;
  double lo[3] = {V[0], V[1], V[2]}, hi[3] = {V[0], V[1], V[2]};
  for (size_t i = 0; i < L.n; ++i) {
    if (V[3 * i + 2] > V[3 * top + 2]) top = i;
    for (int a = 0; a < 3; ++a) {
      if (V[3 * i + (size_t)a] < lo[a]) lo[a] = V[3 * i + (size_t)a];
      if (V[3 * i + (size_t)a] > hi[a]) hi[a] = V[3 * i + (size_t)a];
    }
  }
  const double size =
      sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) + (hi[2] - lo[2]) * (hi[2] - lo[2]));
  for (int a = 0; a < 3; ++a) {
    L.top[a] = V[3 * top + (size_t)a];
    L.normal[a] = N[3 * top + (size_t)a];
  }
  L.radius = 0.05 * size;
  L.in = 0.01 * size;
  L.out = 0.005 * size;
  s = gf_simulator_create(model, NULL, &L.sim);
  if (s != GF_OK) {
    fprintf(stderr, "haptic_loop: %s (%s)\n", gf_last_error(), gf_status_string(s));
    return 1;
  }
  L.tb.back = 0;
  L.tb.front = 1;
  atomic_init(&L.tb.middle, 2u);
  atomic_init(&L.done, 0);
  printf("haptic_loop: %s, %zu vertices, tool radius %.4g, stroke %.4g in / %.4g out, %.1f s at %d Hz\n", argv[1], L.n,
         L.radius, L.in, L.out, seconds, kRateHz);
  pthread_t dev, disp;
  if (pthread_create(&dev, NULL, device, &L) || pthread_create(&disp, NULL, display, &L)) {
    fprintf(stderr, "haptic_loop: cannot start threads\n");
    return 1;
  }
  pthread_join(dev, NULL);
  pthread_join(disp, NULL);
  print_percentiles("tick", L.tick_us, L.ticks);
  print_percentiles("solve", L.solve_us, L.ticks);
  printf(
      "ticks %ld, deadline misses %ld, ticks in contact %ld, largest force %.4g, display frames %ld, "
      "largest displacement %.4g\n",
      L.ticks, L.misses, L.touching, L.max_force, L.frames, L.max_displacement);
  int status = 0;
  if (L.failures) {
    fprintf(stderr, "haptic_loop: %ld probe calls failed; the first: %s\n", L.failures, L.error);
    status = 1;
  }
  gf_simulator_destroy(L.sim);
  gf_model_release(model);
  for (int i = 0; i < 3; ++i) free(L.tb.slot[i]);
  free(L.tick_us);
  free(L.solve_us);
  free(V);
  free(N);
  return status;
}
