#define _DEFAULT_SOURCE
#include "testutil.h"
#include "deapfit/lsq.h"
#include "deapfit/record.h"
#include "deapfit/synth.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

const char *tu_shared_data(const char *rel, char *buf, size_t n) {
  snprintf(buf, n, "%s/data/%s", DEAP_SHARED_DIR, rel);
  struct stat st;
  if (stat(buf, &st) != 0) return NULL;
  return buf;
}

double tu_relerr(double a, double b) {
  double d = fabs(b);
  if (d < 1e-300) d = 1e-300;
  return fabs(a - b) / d;
}

char *tu_tempdir(void) {
  char tmpl[] = "/tmp/deapfit-test-XXXXXX";
  char *d = mkdtemp(tmpl);
  return d ? strdup(d) : NULL;
}

void tu_rmtree(const char *dir) {
  if (!dir) return;
  char cmd[1024];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
  if (system(cmd) != 0) { /* best effort */ }
}

int tu_run(const char *cmd, char *out, size_t n) {
  char full[8192];
  snprintf(full, sizeof full, "%s 2>&1", cmd);
  FILE *p = popen(full, "r");
  if (!p) return -1;
  size_t used = 0;
  if (out && n) out[0] = '\0';
  char chunk[4096];
  size_t got;
  while ((got = fread(chunk, 1, sizeof chunk, p)) > 0) {
    if (out && used + 1 < n) {
      size_t take = got < n - 1 - used ? got : n - 1 - used;
      memcpy(out + used, chunk, take);
      used += take;
      out[used] = '\0';
    }
  }
  int st = pclose(p);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

int tu_sanitized(void) { return getenv("DEAP_SANITIZED") != NULL; }

char *tu_read_file_len(const char *path, size_t *len) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  size_t cap = 4096, n = 0, got;
  char *buf = malloc(cap);
  while (buf && (got = fread(buf + n, 1, cap - n - 1, f)) > 0) {
    n += got;
    if (n + 1 >= cap) {
      char *nb = realloc(buf, cap *= 2);
      if (!nb) free(buf);
      buf = nb;
    }
  }
  fclose(f);
  if (!buf) return NULL;
  buf[n] = '\0';
  if (len) *len = n;
  return buf;
}

char *tu_read_file(const char *path) { return tu_read_file_len(path, NULL); }

int tu_dir_setup(void **state) {
  tu_dir_fixture *fx = calloc(1, sizeof *fx);
  if (!fx || !(fx->dir = tu_tempdir())) {
    free(fx);
    return -1;
  }
  *state = fx;
  return 0;
}

int tu_dir_teardown(void **state) {
  tu_dir_fixture *fx = *state;
  tu_rmtree(fx->dir);
  free(fx->dir);
  free(fx);
  return 0;
}

const char *tu_write_file(tu_dir_fixture *fx, const char *name, const char *bytes, size_t len) {
  snprintf(fx->path, sizeof fx->path, "%s/%s", fx->dir, name);
  FILE *f = fopen(fx->path, "wb");
  assert_non_null(f);
  assert_int_equal(fwrite(bytes, 1, len, f), len);
  fclose(f);
  return fx->path;
}

deap_record *tu_read_record(const char *path, const deap_read_options *opt) {
  deap_record *rec = NULL;
  deap_error err;
  int rc = deap_record_read(path, opt, &rec, &err);
  char msg[2048];
  if (rc) fail_msg("%s", deap_error_format(&err, msg, sizeof msg));
  assert_non_null(rec);
  return rec;
}

int tu_has_backend(const char *name) { return deap_lsq_backend_find(name) != NULL; }

#define TU_MAX_BACKENDS 8

const char *const *tu_backends(void) {
  static const char *names[TU_MAX_BACKENDS];
  for (size_t i = 0; i < TU_MAX_BACKENDS && deap_lsq_backend_at(i); i++)
    names[i] = deap_lsq_backend_at(i)->name;
  return names;
}

size_t tu_n_backends(void) {
  size_t n = 0;
  while (n < TU_MAX_BACKENDS && deap_lsq_backend_at(n)) n++;
  return n;
}

deap_record *tu_synth_named(const deap_material *mat, const char *name,
                            const deap_synth_options *o) {
  deap_record *raw = NULL, *rec = NULL;
  deap_error err;
  if (deap_synth(mat, o, &raw, &err)) fail_msg("synth %s: %s", name, err.message);
  if (deap_record_from_arrays(name, raw->kind, raw->mode, raw->n, raw->time, raw->stretch,
                              raw->stress, &rec, &err))
    fail_msg("record %s: %s", name, err.message);
  deap_record_free(raw);
  return rec;
}
