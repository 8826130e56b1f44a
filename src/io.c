#define _POSIX_C_SOURCE 200809L
#include "deapfit/io.h"
#include "internal.h"

#include <errno.h>
#include <fcntl.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

struct deap_atomic_file {
  FILE *stream;
  char *target;
  char *temp;
  int is_stdout;
  int overwrite;
};

int deap_atomic_open(const char *path, int overwrite, deap_atomic_file **out, deap_error *err) {
  *out = NULL;
  if (!path || !path[0]) return DEAP_FAIL(err, DEAP_EINVAL, "no output path given");
  deap_atomic_file *f = calloc(1, sizeof *f);
  if (!f) return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  if (strcmp(path, "-") == 0) {
    f->stream = stdout;
    f->is_stdout = 1;
    *out = f;
    return DEAP_OK;
  }
  struct stat st;
  if (!overwrite && stat(path, &st) == 0) {
    free(f);
    return deap_fail(err, DEAP_EEXIST, path, 0, 0, NULL,
                     "output file exists; not overwritten (option overwrite replaces it)");
  }
  size_t len = strlen(path);
  f->target = malloc(len + 1);
  f->temp = malloc(len + 16);
  if (!f->target || !f->temp) {
    deap_atomic_abort(f);
    return DEAP_FAIL(err, DEAP_ENOMEM, "out of memory");
  }
  memcpy(f->target, path, len + 1);
  snprintf(f->temp, len + 16, "%s.tmp.XXXXXX", path);
  int fd = mkstemp(f->temp);
  if (fd < 0) {
    int e = errno;
    free(f->temp);
    f->temp = NULL;
    deap_atomic_abort(f);
    return deap_fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot create a temporary file beside it: %s",
                     strerror(e));
  }
  fchmod(fd, 0644);
  f->stream = fdopen(fd, "w");
  if (!f->stream) {
    close(fd);
    deap_atomic_abort(f);
    return deap_fail(err, DEAP_EIO, path, 0, 0, NULL, "cannot open temporary file");
  }
  f->overwrite = overwrite;
  *out = f;
  return DEAP_OK;
}

FILE *deap_atomic_stream(deap_atomic_file *f) { return f ? f->stream : NULL; }

static void atomic_free(deap_atomic_file *f) {
  free(f->target);
  free(f->temp);
  free(f);
}

int deap_atomic_commit(deap_atomic_file *f, deap_error *err) {
  if (!f) return DEAP_FAIL(err, DEAP_EINVAL, "no file");
  if (f->is_stdout) {
    int bad = fflush(stdout) != 0 || ferror(stdout);
    atomic_free(f);
    return bad ? DEAP_FAIL(err, DEAP_EIO, "error writing to standard output") : DEAP_OK;
  }
  int bad = ferror(f->stream) || fflush(f->stream) != 0 || fsync(fileno(f->stream)) != 0;
  if (fclose(f->stream) != 0) bad = 1;
  f->stream = NULL;
  if (!bad && !f->overwrite) {
    /* link() fails if the target appeared meanwhile: never clobber a file we were told to keep. */
    if (link(f->temp, f->target) != 0) {
      int e = errno;
      unlink(f->temp);
      int rc = deap_fail(err, e == EEXIST ? DEAP_EEXIST : DEAP_EIO, f->target, 0, 0, NULL,
                         e == EEXIST ? "output file appeared while writing; not overwritten"
                                     : "cannot move the finished file into place: %s",
                         strerror(e));
      atomic_free(f);
      return rc;
    }
    unlink(f->temp);
  } else if (!bad && rename(f->temp, f->target) != 0) {
    bad = 1;
  }
  if (bad) {
    unlink(f->temp);
    int rc = deap_fail(err, DEAP_EIO, f->target, 0, 0, NULL, "write failed; nothing was written");
    atomic_free(f);
    return rc;
  }
  atomic_free(f);
  return DEAP_OK;
}

void deap_atomic_abort(deap_atomic_file *f) {
  if (!f) return;
  if (!f->is_stdout) {
    if (f->stream) fclose(f->stream);
    if (f->temp) unlink(f->temp);
  }
  atomic_free(f);
}

int deap_atomic_write_string(const char *path, int overwrite, const char *text, deap_error *err) {
  deap_atomic_file *f;
  int rc = deap_atomic_open(path, overwrite, &f, err);
  if (rc) return rc;
  if (fputs(text, deap_atomic_stream(f)) == EOF) {
    deap_atomic_abort(f);
    return deap_fail(err, DEAP_EIO, path, 0, 0, NULL, "write failed");
  }
  return deap_atomic_commit(f, err);
}
