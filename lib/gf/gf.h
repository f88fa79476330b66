/* gf.h: the C API of libgf for real-time embedding (a 1 kHz force-feedback loop), component
 * gf::capi (libgf_capi.so, which links gf::runtime only). Installed as <gf/gf.h>.
 *
 * A model (gf_model) is the precomputed Green's functions of one elastic object, opened from a file
 * of any runtime storage (dense gf-greens, wavelet gf-wavelet-greens / gf-sparse-greens,
 * hierarchical gf-hier-greens). It is immutable once open: any number of threads may share one.
 * A simulator (gf_simulator) is the state of one contact problem on a model. Each simulator is
 * confined to one thread at a time (no internal locking); give every thread its own. All scratch
 * a simulator needs is reserved when it is created, for at most `max_constraints` constrained
 * vertices of which at most `max_contact_vertices` in contact with the tool.
 *
 * The real-time call is gf_simulator_probe: a rigid sphere (the tool tip) at a position, the
 * elastic body's frictionless contact with it solved by an active set on the capacitance matrix
 * algorithm (docs/algorithms.md §5), and the contact force back. After a warm-up (the first probe
 * calls that reach each size of contact set) it does not allocate, lock, throw or do I/O when it
 * returns GF_OK; tests/capi checks this with a counting allocator. An error return (status other
 * than GF_OK) may have allocated (the message). It evaluates the displacement field only where the
 * contact needs it (the vertices near the tool), never the whole field: the caller asks for that
 * with gf_simulator_displacements, at display rate.
 *
 * Units are the model's: lengths in mesh units, forces in the material's pressure unit times
 * length^2, times in microseconds. Arrays of vectors are row-major n x 3 (x0 y0 z0 x1 ...).
 *
 * Errors: every call that can fail returns a gf_status. Its message is kept per handle for
 * simulator calls (gf_simulator_last_error, valid until the next call on that simulator), and per
 * thread for the calls that have no simulator yet (gf_model_open, gf_simulator_create and the
 * null-handle cases: gf_last_error, valid until the next failing call on that thread).
 * Exceeding a capacity returns GF_ERROR_CAPACITY and leaves the simulator as it was before the
 * call (the C++ Simulator throws gf::CapacityError instead); it never grows its storage silently.
 *
 * Threads and signals: no function here is async-signal-safe. The library starts no threads of
 * its own on the probe path (LAPACK runs only when a simulator is created; set
 * OPENBLAS_NUM_THREADS=1 for a real-time process).
 */
#ifndef GF_GF_H
#define GF_GF_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef enum gf_status {
  GF_OK = 0,
  GF_ERROR_INVALID_ARGUMENT = 1, /* a null pointer, a non-finite number, a size that does not fit */
  GF_ERROR_IO = 2,               /* the file cannot be opened or read */
  GF_ERROR_FORMAT = 3,           /* the file is not a gf model (or a corrupt one) */
  GF_ERROR_CAPACITY = 4,         /* more constraints or contact vertices than the simulator reserved */
  GF_ERROR_SINGULAR = 5,         /* the constraint set was refused as singular / ill-conditioned */
  GF_ERROR_OUT_OF_MEMORY = 6,
  GF_ERROR_INTERNAL = 7 /* anything else; the message says what */
} gf_status;

/* A static English name of a status ("ok", "invalid argument", ...); "unknown status" otherwise. */
const char* gf_status_string(gf_status status);
/* The library version, the project's (CMakeLists.txt), e.g. "0.1.0" (static). */
const char* gf_version(void);
/* The message of the last failing call on this thread that had no simulator to keep it (see
 * above); "" when there was none. Valid until the next such failure on this thread. */
const char* gf_last_error(void);

typedef struct gf_model gf_model;
typedef struct gf_simulator gf_simulator;

/* Opens the model file at `path` (UTF-8). On GF_OK *out is a new reference (release it with
 * gf_model_release); otherwise *out is NULL and gf_last_error() says why (the file named).
 * Errors: GF_ERROR_INVALID_ARGUMENT (null path or out), GF_ERROR_IO (missing or unreadable),
 * GF_ERROR_FORMAT (not a gf model file, a model without GF columns), GF_ERROR_OUT_OF_MEMORY. */
gf_status gf_model_open(const char* path, gf_model** out);
/* Drops one reference (NULL: nothing). The model lives on while simulators use it. Thread-safe. */
void gf_model_release(gf_model* model);
/* The number of mesh vertices n (0 for NULL). */
size_t gf_model_num_vertices(const gf_model* model);
/* Rest positions (n x 3, length units) into out, which holds n_vertices x 3 doubles;
 * GF_ERROR_INVALID_ARGUMENT for null pointers or n_vertices != gf_model_num_vertices. */
gf_status gf_model_rest_positions(const gf_model* model, double* out, size_t n_vertices);
/* Outward unit vertex normals of the undeformed surface (n x 3), as the contact uses them. */
gf_status gf_model_vertex_normals(const gf_model* model, double* out, size_t n_vertices);

/* Options of a simulator. Initialise with gf_simulator_options_init, then change fields; the
 * struct_size field lets later versions add fields at the end. */
typedef struct gf_simulator_options {
  uint32_t struct_size;           /* sizeof(gf_simulator_options), set by gf_simulator_options_init */
  int32_t max_constraints;        /* constrained vertices at once (contact included); default 256 */
  int32_t max_contact_vertices;   /* contact vertices at once, <= max_constraints; default 256 */
  int32_t max_contact_iterations; /* active-set rounds per probe; default 60 */
  double contact_tolerance;       /* penetration allowed, relative to the bounding-box diagonal; 1e-9 */
} gf_simulator_options;

void gf_simulator_options_init(gf_simulator_options* options);

/* A simulator on `model` (which it keeps alive), with options (NULL: the defaults). Reserves all
 * scratch for the capacities given; memory is O(n + max_constraints^2). On error *out is NULL
 * and gf_last_error() says why (GF_ERROR_INVALID_ARGUMENT for null pointers, a struct_size
 * smaller than the first version's, capacities < 1 or max_contact_vertices > max_constraints). */
gf_status gf_simulator_create(const gf_model* model, const gf_simulator_options* options, gf_simulator** out);
void gf_simulator_destroy(gf_simulator* sim); /* NULL: nothing */
/* The message of the last failing call on `sim` ("" after a success); valid until the next call. */
const char* gf_simulator_last_error(const gf_simulator* sim);

typedef struct gf_probe_result {
  /* The contact force on the tool (what a device renders), force units: minus the force the
   * contact exerts on the body, so it points out of the body. Zero without contact. */
  double force[3];
  /* The contact vertex nearest the tip (the proxy), -1 without contact. */
  int32_t proxy_vertex;
  /* The constraint level of the contact constraints (the model's finest stored level), -1
   * without contact. */
  int32_t level;
  int32_t contact_vertices; /* contact vertices of the solution */
  int32_t iterations;       /* active-set rounds this call ran */
  int32_t converged;        /* 1: the active set converged; 0: the last round stands */
  double max_penetration;   /* largest remaining penetration near the tool, length units */
  double microseconds;      /* time of the solve, measured inside the call */
} gf_probe_result;

/* The real-time call: a rigid sphere of `radius` (length units, > 0) centred at tip[3] touches
 * the body; solves the contact and fills *result. Warm-started from the previous call (temporal
 * coherence). The field is not evaluated here. GF_OK: result filled; otherwise the simulator
 * keeps its previous solution and result is untouched: GF_ERROR_INVALID_ARGUMENT (null pointers,
 * non-finite tip, radius not positive and finite), GF_ERROR_CAPACITY, GF_ERROR_SINGULAR. */
gf_status gf_simulator_probe(gf_simulator* sim, const double tip[3], double radius, gf_probe_result* result);

/* Lifts the tool: no obstacle, no contact (the next probe starts from an empty contact set). */
gf_status gf_simulator_release_probe(gf_simulator* sim);

/* The displacements of the last solve at every vertex (n x 3 row-major, length units) into out,
 * which holds n_vertices x 3 doubles (n_vertices must equal gf_model_num_vertices). Evaluates the
 * whole field (incrementally: only the GF columns that changed since the last call): call it at
 * display rate, not in the 1 kHz loop. Allocation-free after the first call. */
gf_status gf_simulator_displacements(gf_simulator* sim, double* out, size_t n_vertices);

#ifdef __cplusplus
}
#endif

#endif /* GF_GF_H */
