#define _DEFAULT_SOURCE
#include "testutil.h"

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

char *tu_read_file(const char *path) {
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
  if (buf) buf[n] = '\0';
  return buf;
}
