/* The two entry points every fuzz target shares: libFuzzer's LLVMFuzzerTestOneInput (built with
 * -DDEAP_LIBFUZZER -fsanitize=fuzzer) and a plain main over files (AFL, or replaying a corpus).
 * A target defines `static int CHECK(const char *label, const uint8_t *data, size_t size)`
 * returning nonzero when the parser broke its contract, then writes
 * DEAP_FUZZ_ENTRY(CHECK, "fuzz.ext", "the CSV reader"). */
#ifndef DEAP_FUZZ_DRIVER_H
#define DEAP_FUZZ_DRIVER_H

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

typedef int (*deap_fuzz_check_fn)(const char *label, const uint8_t *data, size_t size);

/* Feed every file named in argv to check; exit status 1 if any broke the contract, 2 on I/O. */
static inline int deap_fuzz_files(int argc, char **argv, deap_fuzz_check_fn check, const char *what) {
  if (argc < 2) {
    fprintf(stderr, "usage: %s FILE...  (feeds each file to %s)\n", argv[0], what);
    return 2;
  }
  int bad = 0;
  for (int i = 1; i < argc; ++i) {
    FILE *f = fopen(argv[i], "rb");
    if (!f) {
      fprintf(stderr, "%s: cannot open\n", argv[i]);
      return 2;
    }
    size_t cap = 1 << 16, len = 0, got;
    uint8_t *buf = malloc(cap);
    while (buf && (got = fread(buf + len, 1, cap - len, f)) > 0) {
      len += got;
      if (len == cap) {
        uint8_t *nb = realloc(buf, cap *= 2);
        if (!nb) free(buf);
        buf = nb;
      }
    }
    fclose(f);
    if (!buf) return 2;
    if (check(argv[i], buf, len)) {
      fprintf(stderr, "%s: %s contract violated\n", argv[i], what);
      bad = 1;
    }
    free(buf);
  }
  return bad;
}

/* For parsers that take a C string: define `static int name(label, data, size)` that hands the
 * input up to its first NUL, terminated, to `static int text_check(label, text)`. */
#define DEAP_FUZZ_TEXT_CHECK(name, text_check)                                 \
  static int name(const char *label, const uint8_t *data, size_t size) {       \
    char *text = malloc(size + 1);                                             \
    if (!text) return 0;                                                       \
    for (size_t i = 0; i < size; i++) text[i] = (char)data[i];                 \
    text[size] = '\0';                                                         \
    int bad = text_check(label, text);                                         \
    free(text);                                                                \
    return bad;                                                                \
  }

#ifdef DEAP_LIBFUZZER
#define DEAP_FUZZ_ENTRY(check, label, what)                                  \
  int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);              \
  int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {             \
    if (check(label, data, size)) abort();                                   \
    return 0;                                                                \
  }
#else
#define DEAP_FUZZ_ENTRY(check, label, what) \
  int main(int argc, char **argv) { return deap_fuzz_files(argc, argv, check, what); }
#endif

#endif
