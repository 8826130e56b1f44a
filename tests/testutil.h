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

/* Nonzero when running under the sanitizer build (slow): tests may shrink sizes, never oracles. */
int tu_sanitized(void);

#endif
