/* tools/fuzz_scene.c's libFuzzer entry point, renamed deap_fuzz_entry_scene, for test_fuzz_replay. */
#define DEAP_LIBFUZZER
#define LLVMFuzzerTestOneInput deap_fuzz_entry_scene
#include "fuzz_scene.c"
