// Helpers shared by the trainer tests: the real data folder and scratch folders.
#ifndef KESTREL_TESTS_TRAINER_TEST_DATA_H_
#define KESTREL_TESTS_TRAINER_TEST_DATA_H_

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "tests/support/command.h"

namespace kestrel::testing {

// ../shared/data, as KESTREL_SHARED_DATA names it (kestrel_add_gtest sets it).
inline std::filesystem::path SharedData() {
  const char* dir = std::getenv("KESTREL_SHARED_DATA");
  if (dir == nullptr || !std::filesystem::is_directory(dir)) {
    ADD_FAILURE() << "KESTREL_SHARED_DATA does not name the shared data folder";
    return {};
  }
  return dir;
}

// Scratch folders named after the running test (tests/support/command.h).
using test_support::ScratchDir;

}  // namespace kestrel::testing

#endif  // KESTREL_TESTS_TRAINER_TEST_DATA_H_
