// FUZZ_CHECK(condition, format, ...): a property a fuzz target asserts. A failure prints what
// broke and aborts, which libFuzzer records as a crash (with the input) and the corpus replay
// test reports as a failing test.
#ifndef KESTREL_TESTS_FUZZ_FUZZ_CHECK_H_
#define KESTREL_TESTS_FUZZ_FUZZ_CHECK_H_

#include <cstdio>
#include <cstdlib>

#define FUZZ_CHECK(condition, ...)                                                            \
  do {                                                                                        \
    if (!(condition)) {                                                                       \
      std::fprintf(stderr, "%s:%d: FUZZ_CHECK(%s) failed: ", __FILE__, __LINE__, #condition); \
      std::fprintf(stderr, __VA_ARGS__);                                                      \
      std::fprintf(stderr, "\n");                                                             \
      std::abort();                                                                           \
    }                                                                                         \
  } while (0)

#endif  // KESTREL_TESTS_FUZZ_FUZZ_CHECK_H_
