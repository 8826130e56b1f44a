/* The one whole-file reader of the JSON inputs (parameter files, scenes): a size cap checked
 * before anything is read when the file says its size (fstat of a regular file), and after at
 * most cap + 1 bytes otherwise (a FIFO, /dev/zero, a character device), so no input costs more
 * than its cap in memory. */
#define _POSIX_C_SOURCE 200809L /* fileno */
#include "internal.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

static int too_large(const char *path, const char *what, size_t len, size_t cap, int unread,
                     deap_error *err) {
  return deap__fail(err, DEAP_EDATA, path, 0, 0, NULL,
                    "%zu bytes%s: larger than the %zu MiB a %s may have (a deapfit %s is well "
                    "under 1 MiB); is this the right file?%s", len, unread ? "" : " or more",
                    cap >> 20, what, what, unread ? " (refused unread)" : "");
}

int deap__read_capped(const char *path, size_t cap, const char *what, char **text, size_t *len,
                      deap_error *err) {
  *text = NULL;
  *len = 0;
  FILE *f = fopen(path, "rb");
  if (!f) return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot open %s: %s", what, strerror(errno));
  struct stat st;
  if (fstat(fileno(f), &st) == 0 && (S_ISDIR(st.st_mode) ||
                                     (S_ISREG(st.st_mode) && (size_t)st.st_size > cap))) {
    fclose(f);
    if (S_ISDIR(st.st_mode)) return deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "is a directory, not a %s", what);
    return too_large(path, what, (size_t)st.st_size, cap, 1, err);
  }
  /* read at most one byte past the cap, so a stream (/dev/zero, a FIFO) is refused too */
  size_t size = 1 << 16, n = 0, got = 1;
  char *buf = malloc(size);
  while (buf && got > 0 && n <= cap) {
    const size_t want = size - n - 1, left = cap + 1 - n;
    got = fread(buf + n, 1, want < left ? want : left, f);
    n += got;
    if (n + 1 >= size) {
      char *nb = realloc(buf, size * 2);
      if (!nb) {
        free(buf);
        buf = NULL;
        break;
      }
      buf = nb;
      size *= 2;
    }
  }
  const int read_error = ferror(f) ? errno : 0;
  fclose(f);
  if (!buf) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory reading %s", path);
  if (read_error || n > cap) {
    free(buf);
    return read_error ? deap__fail(err, DEAP_EIO, path, 0, 0, NULL, "read error: %s", strerror(read_error))
                      : too_large(path, what, n, cap, 0, err);
  }
  buf[n] = '\0';
  *text = buf;
  *len = n;
  return DEAP_OK;
}
