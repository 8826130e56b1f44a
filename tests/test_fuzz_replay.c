/* Replays every file under tests/corpus (the reader's cases, the parameter and scene seeds, and
 * every input a fuzz run found: tests/corpus/fuzz/) through the four fuzz targets' libFuzzer
 * entry points, built here without libFuzzer (tools/fuzz.sh runs them with it). An entry point
 * aborts when its parser breaks its contract, so a regression fails this test under any build,
 * the ASan/UBSan one included; the file is named on stdout before each call. */
#define _DEFAULT_SOURCE
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

int deap_fuzz_entry_record(const uint8_t *data, size_t size);
int deap_fuzz_entry_params(const uint8_t *data, size_t size);
int deap_fuzz_entry_scene(const uint8_t *data, size_t size);
int deap_fuzz_entry_dma(const uint8_t *data, size_t size);

typedef struct paths {
  char **v;
  size_t n, cap;
} paths;

static int cmp(const void *a, const void *b) {
  return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Every regular file below dir, recursively. */
static void walk(const char *dir, paths *out) {
  DIR *d = opendir(dir);
  if (!d) {
    fprintf(stderr, "cannot open %s\n", dir);
    exit(1);
  }
  struct dirent *de;
  while ((de = readdir(d)) != NULL) {
    if (!strcmp(de->d_name, ".") || !strcmp(de->d_name, "..")) continue;
    size_t len = strlen(dir) + strlen(de->d_name) + 2;
    char *p = malloc(len);
    if (!p) exit(1);
    snprintf(p, len, "%s/%s", dir, de->d_name);
    struct stat st;
    if (stat(p, &st) == 0 && S_ISDIR(st.st_mode)) {
      walk(p, out);
      free(p);
    } else if (S_ISREG(st.st_mode)) {
      if (out->n == out->cap) {
        out->cap = out->cap ? 2 * out->cap : 256;
        out->v = realloc(out->v, out->cap * sizeof *out->v);
        if (!out->v) exit(1);
      }
      out->v[out->n++] = p;
    } else {
      free(p);
    }
  }
  closedir(d);
}

static uint8_t *slurp(const char *path, size_t *n) {
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  fseek(f, 0, SEEK_END);
  long len = ftell(f);
  fseek(f, 0, SEEK_SET);
  uint8_t *buf = malloc(len > 0 ? (size_t)len : 1);
  *n = buf && len > 0 ? fread(buf, 1, (size_t)len, f) : 0;
  fclose(f);
  return buf;
}

int main(void) {
  paths all = {0};
  walk(DEAP_SOURCE_DIR "/tests/corpus", &all);
  qsort(all.v, all.n, sizeof *all.v, cmp);
  if (all.n < 50) {
    fprintf(stderr, "only %zu corpus files\n", all.n);
    return 1;
  }
  int (*const entry[4])(const uint8_t *, size_t) = {deap_fuzz_entry_record, deap_fuzz_entry_params,
                                                    deap_fuzz_entry_scene, deap_fuzz_entry_dma};
  static const char *const name[4] = {"record", "params", "scene", "dma"};
  for (size_t i = 0; i < all.n; i++) {
    size_t n;
    uint8_t *data = slurp(all.v[i], &n);
    if (!data) {
      fprintf(stderr, "cannot read %s\n", all.v[i]);
      return 1;
    }
    for (int t = 0; t < 4; t++) {
      printf("%s <- %s\n", name[t], all.v[i] + strlen(DEAP_SOURCE_DIR) + 1);
      fflush(stdout);
      entry[t](data, n);
    }
    free(data);
    free(all.v[i]);
  }
  printf("replayed %zu files through 4 targets\n", all.n);
  free(all.v);
  return 0;
}
