/* Reading benchmark behind issue 11 ("reading at the limit"): the floor of this machine against
 * deapfit's reader on one CSV file. Not a test; tools/bench_read.sh runs it together with
 * pandas.read_csv on the same file.
 *
 *   build/bench_read FILE.csv [REPEATS]
 *
 * Per repeat (default 7), each of:
 *   pass    read(2) in 1 MiB chunks + memchr for every '\n': the I/O and scan floor
 *   strtod  the same pass, then strtod on every field of every line after the first (fields
 *           split by memchr for ',' and '\n' in a buffer holding the whole file): the floor of
 *           parsing the numbers with the C library
 *   sha256  deap_sha256_file: the digest every read also computes (on a second thread for large
 *           chunks), the floor of the provenance hash
 *   reader  deap_record_read (tensile, default options): what deapfit pays, checks included
 *   stream  deap_record_stream with a callback that only counts: the reader without the arrays
 *           (what a purely hyperelastic `deapfit fit` pays before its fold)
 * Output: one "key=value ..." line per measurement with min, median and max wall seconds over
 * the repeats, bytes/s at the minimum, and the minimum CPU seconds of the process (user +
 * system; on a shared, overloaded machine the CPU time is the steadier figure). */
#define _POSIX_C_SOURCE 200809L
#include "deapfit/deapfit.h"

#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define MAX_REPEATS 64

static double clock_s(clockid_t id) {
  struct timespec ts;
  clock_gettime(id, &ts);
  return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
static double now(void) { return clock_s(CLOCK_MONOTONIC); }
static double cpu_now(void) { return clock_s(CLOCK_PROCESS_CPUTIME_ID); }

static double min_of(const double *t, int n) {
  double m = t[0];
  for (int i = 1; i < n; ++i) m = t[i] < m ? t[i] : m;
  return m;
}

/* read(2) + memchr for newlines; returns the line count (so the work cannot be dropped). */
static size_t plain_pass(const char *path) {
  static char chunk[1 << 20];
  int fd = open(path, O_RDONLY);
  if (fd < 0) return 0;
  size_t lines = 0;
  ssize_t got;
  while ((got = read(fd, chunk, sizeof chunk)) > 0) {
    const char *p = chunk, *end = chunk + got;
    while ((p = memchr(p, '\n', (size_t)(end - p)))) ++lines, ++p;
  }
  close(fd);
  return lines;
}

/* The whole file into memory (read(2)), NUL-terminated; NULL on failure. */
static char *slurp(const char *path, size_t *len) {
  struct stat st;
  int fd = open(path, O_RDONLY);
  if (fd < 0 || fstat(fd, &st) != 0) return NULL;
  char *buf = malloc((size_t)st.st_size + 1);
  size_t n = 0;
  ssize_t got;
  while (buf && (got = read(fd, buf + n, (size_t)st.st_size - n)) > 0) n += (size_t)got;
  close(fd);
  if (buf) buf[n] = '\0';
  *len = n;
  return buf;
}

/* slurp + strtod over every field after the header line; returns the sum of the values. */
static double strtod_pass(const char *path, size_t *count) {
  size_t len = 0;
  char *buf = slurp(path, &len);
  if (!buf) return 0;
  double sum = 0;
  size_t n = 0;
  const char *p = memchr(buf, '\n', len);
  const char *end = buf + len;
  for (p = p ? p + 1 : end; p < end;) {
    const char *eol = memchr(p, '\n', (size_t)(end - p));
    if (!eol) eol = end;
    while (p < eol) {
      const char *comma = memchr(p, ',', (size_t)(eol - p));
      const char *fe = comma ? comma : eol;
      sum += strtod(p, NULL);
      ++n;
      p = fe + 1;
    }
    p = eol + 1;
  }
  free(buf);
  *count = n;
  return sum;
}

static int count_row(const deap_row *row, void *user) {
  (void)row;
  ++*(size_t *)user;
  return 0;
}

static int cmp_double(const void *a, const void *b) {
  double x = *(const double *)a, y = *(const double *)b;
  return (x > y) - (x < y);
}

static void report(const char *what, double *t, const double *cpu, int reps, size_t bytes,
                   const char *extra) {
  qsort(t, (size_t)reps, sizeof *t, cmp_double);
  double c = min_of(cpu, reps);
  printf("bench=read what=%s bytes=%zu repeats=%d min_s=%.4f median_s=%.4f max_s=%.4f "
         "MB_per_s=%.1f cpu_min_s=%.4f cpu_MB_per_s=%.1f %s\n",
         what, bytes, reps, t[0], t[reps / 2], t[reps - 1], (double)bytes / t[0] / 1e6, c,
         (double)bytes / c / 1e6, extra);
}

int main(int argc, char **argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s FILE.csv [REPEATS]\n", argv[0]);
    return 2;
  }
  const char *path = argv[1];
  int reps = argc > 2 ? atoi(argv[2]) : 7;
  if (reps < 1 || reps > MAX_REPEATS) reps = 7;
  struct stat st;
  if (stat(path, &st) != 0) {
    perror(path);
    return 1;
  }
  size_t bytes = (size_t)st.st_size;
  double tp[MAX_REPEATS], ts[MAX_REPEATS], tr[MAX_REPEATS], tt[MAX_REPEATS], th[MAX_REPEATS];
  double cp[MAX_REPEATS], cs[MAX_REPEATS], cr[MAX_REPEATS], ct[MAX_REPEATS], ch[MAX_REPEATS];
  char hex[65] = "";
  size_t lines = 0, fields = 0, rows = 0, streamed = 0;
  double sum = 0;
  for (int k = 0; k < reps; ++k) {
    double t0 = now(), c0 = cpu_now();
    lines = plain_pass(path);
    tp[k] = now() - t0, cp[k] = cpu_now() - c0;
    t0 = now(), c0 = cpu_now();
    sum += strtod_pass(path, &fields);
    ts[k] = now() - t0, cs[k] = cpu_now() - c0;
    deap_read_options opt = deap_read_default_options();
    deap_record *rec = NULL;
    deap_error err;
    t0 = now(), c0 = cpu_now();
    if (deap_sha256_file(path, hex, &err)) {
      fprintf(stderr, "bench_read: %s\n", err.message);
      return 1;
    }
    th[k] = now() - t0, ch[k] = cpu_now() - c0;
    t0 = now(), c0 = cpu_now();
    if (deap_record_read(path, &opt, &rec, &err)) {
      fprintf(stderr, "bench_read: %s\n", err.message);
      return 1;
    }
    tr[k] = now() - t0, cr[k] = cpu_now() - c0;
    rows = rec->n;
    deap_record_free(rec);
    streamed = 0;
    t0 = now(), c0 = cpu_now();
    if (deap_record_stream(path, &opt, count_row, &streamed, NULL, &err)) {
      fprintf(stderr, "bench_read: %s\n", err.message);
      return 1;
    }
    tt[k] = now() - t0, ct[k] = cpu_now() - c0;
  }
  char extra[96];
  snprintf(extra, sizeof extra, "lines=%zu", lines);
  report("pass", tp, cp, reps, bytes, extra);
  snprintf(extra, sizeof extra, "numbers=%zu checksum=%.6g", fields, sum);
  report("strtod", ts, cs, reps, bytes, extra);
  snprintf(extra, sizeof extra, "sha256=%.16s", hex);
  report("sha256", th, ch, reps, bytes, extra);
  snprintf(extra, sizeof extra, "rows=%zu", rows);
  report("reader", tr, cr, reps, bytes, extra);
  snprintf(extra, sizeof extra, "rows=%zu", streamed);
  report("stream", tt, ct, reps, bytes, extra);
  return 0;
}
