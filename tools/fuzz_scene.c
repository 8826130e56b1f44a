/* Fuzz target for the generator-scene parser (deap_scene_parse, schema deapfit.scene/1).
 *
 * Normal build (every tool in DEAP_TOOLS of CMakeLists.txt is an executable):
 * `fuzz_scene FILE...` parses each file and exits 0 unless the parser broke its contract (AFL-style harness; crashes and sanitizer
 * reports are the findings). Refusing a file is not a finding.
 *
 * Contract checked, with both reader options (unknown keys refused / allowed): a refusal sets
 * err.code to the returned status with terminated strings; an accepted scene passes
 * deap_scene_validate and is a fixed point of deap_scene_to_json -> deap_scene_parse (the text
 * written for the re-read scene equals the text written for the first).
 *
 * libFuzzer build and run (clang, ASan + UBSan, tests/corpus as seeds): tools/fuzz.sh, e.g.
 *   FUZZ_TARGETS=scene tools/fuzz.sh 600
 * which lists the sources this target is built from; test_fuzz_replay replays tests/corpus through
 * this file's LLVMFuzzerTestOneInput in every CTest build.
 */
#include "deapfit/sim.h"

#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fuzz_driver.h"

static int terminated(const char *s, size_t n) { return memchr(s, '\0', n) != NULL; }

static int refusal_ok(int rc, const deap_error *err) {
  return rc > 0 && err->code == rc && terminated(err->message, sizeof err->message) &&
         terminated(err->file, sizeof err->file) &&
         terminated(err->column_name, sizeof err->column_name);
}

/* An accepted scene: valid, and written -> read -> written gives the same text. */
static int check_accepted(const deap_scene *scene, const deap_scene_options *opt) {
  deap_error err;
  if (!terminated(scene->name, sizeof scene->name) ||
      !terminated(scene->description, sizeof scene->description))
    return 1;
  if (deap_scene_validate(scene, &err) != 0) {
    fprintf(stderr, "fuzz_scene: accepted scene fails validation: %s\n", err.message);
    return 1;
  }
  char *first = deap_scene_to_json(scene);
  if (!first) return 0; /* out of memory is not a contract breach */
  deap_scene *again = malloc(sizeof *again);
  int bad = 0;
  if (again) {
    int rc = deap_scene_parse(first, "round-trip", opt, again, &err);
    if (rc) {
      fprintf(stderr, "fuzz_scene: own output refused: %s\n", err.message);
      bad = 1;
    } else {
      char *second = deap_scene_to_json(again);
      if (second && strcmp(first, second) != 0) {
        fprintf(stderr, "fuzz_scene: round trip changed the scene:\n%s\n---\n%s\n", first, second);
        bad = 1;
      }
      free(second);
    }
    free(again);
  }
  free(first);
  return bad;
}

static int check_text(const char *label, const char *text) {
  deap_scene *scene = malloc(sizeof *scene);
  if (!scene) return 0;
  int bad = 0;
  for (int allow = 0; allow < 2 && !bad; allow++) {
    deap_scene_options opt = deap_scene_default_options();
    opt.allow_unknown_keys = allow;
    deap_error err;
    memset(&err, 0x5a, sizeof err); /* a refusal must leave terminated strings */
    int rc = deap_scene_parse(text, label, &opt, scene, &err);
    bad = rc ? !refusal_ok(rc, &err) : check_accepted(scene, &opt);
  }
  free(scene);
  return bad;
}

DEAP_FUZZ_TEXT_CHECK(check_bytes, check_text)

DEAP_FUZZ_ENTRY(check_bytes, "fuzz.json", "the scene parser")
