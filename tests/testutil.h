/* Helpers shared by the cmocka test programs. */
#ifndef DEAP_TESTUTIL_H
#define DEAP_TESTUTIL_H

#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <cmocka.h>

/* Path to ../shared/data/<rel> if the shared data exist, else NULL (the caller then skip()s). */
const char *tu_shared_data(const char *rel, char *buf, size_t n);

/* |a-b| / max(|b|, tiny). */
double tu_relerr(double a, double b);

/* Assert |a-b| <= tol*max(|b|,1e-300) with a message naming what. */
#define TU_ASSERT_REL(a, b, tol, what)                                                         \
  do {                                                                                         \
    double tu_a_ = (a), tu_b_ = (b);                                                           \
    if (!(tu_relerr(tu_a_, tu_b_) <= (tol)))                                                   \
      fail_msg("%s: got %.17g, expected %.17g (rel err %.3g > %.3g)", (what), tu_a_, tu_b_,    \
               tu_relerr(tu_a_, tu_b_), (double)(tol));                                        \
  } while (0)

/* A fresh temporary directory (mkdtemp) for output files; caller removes with tu_rmtree. */
char *tu_tempdir(void);
void tu_rmtree(const char *dir);

/* Run a shell command, capture stdout+stderr into out (size n); returns the exit status. */
int tu_run(const char *cmd, char *out, size_t n);

/* The whole file as a NUL-terminated string (caller frees); NULL if it cannot be read. */
char *tu_read_file(const char *path);
/* The same with its length in bytes (len may be NULL). */
char *tu_read_file_len(const char *path, size_t *len);

/* Nonzero when running under the sanitizer build (slow): tests may shrink sizes, never oracles. */
int tu_sanitized(void);

/* Nonzero when the least-squares backend is compiled in (deap_lsq_backend_find): a build with
 * DEAP_WITH_CERES=OFF skips only the "ceres" cases. */
int tu_has_backend(const char *name);

/* The compiled backends ("gsl", "ceres", "lm" or without Ceres "gsl", "lm"), in the library's
 * table order, and their count. */
const char *const *tu_backends(void);
size_t tu_n_backends(void);

/* A fixture owning a fresh temporary directory (cmocka setup/teardown), and a file written into
 * it: path of the file (in the fixture, valid until the next write). */
typedef struct tu_dir_fixture {
  char *dir;
  char path[1024];
} tu_dir_fixture;
int tu_dir_setup(void **state);
int tu_dir_teardown(void **state);
const char *tu_write_file(tu_dir_fixture *fx, const char *name, const char *bytes, size_t len);
#define TU_WRITE(fx, name, lit) tu_write_file((fx), (name), (lit), sizeof(lit) - 1)

/* deap_record_read that must succeed (fails the test with the reader's message otherwise). */
struct deap_record;
struct deap_read_options;
struct deap_record *tu_read_record(const char *path, const struct deap_read_options *opt);

/* A virtual test of mat (deap_synth with o) as a record named name; fails the test on error. */
struct deap_material;
struct deap_synth_options;
struct deap_record *tu_synth_named(const struct deap_material *mat, const char *name,
                                   const struct deap_synth_options *o);

#endif
