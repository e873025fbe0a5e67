// The host-session helper (tools/host/host_session.h): the runtime's load, measure, allocate,
// init in one object that owns its bytes, and errors that say which step failed.
#include "tools/host/host_session.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>
#include <vector>

#include "tests/runtime/model_test_support.h"

namespace kestrel {
namespace {

using model_file::RandomModelHead;
using testing::SmallModel;

std::string OpenError(const std::vector<uint8_t>& bytes, const SessionOptions& options) {
  try {
    host::HostSession session(bytes, options, "m.kestrel");
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(HostSessionTest, OpensWithTheArenaTheRuntimeMeasuresAndOwnsItsCopyOfTheBytes) {
  std::vector<uint8_t> bytes = SmallModel(RandomModelHead::kLstm);
  const SessionOptions options;
  host::HostSession host_session(bytes, options, "m.kestrel");
  MemoryReport memory;
  ASSERT_TRUE(host::HostSession::MeasureArena(host_session.model(), options, &memory).ok());
  EXPECT_EQ(host_session.arena_bytes(), memory.arena_bytes);
  EXPECT_GT(host_session.arena_bytes(), 0u);

  std::fill(bytes.begin(), bytes.end(), uint8_t{0});  // the session reads its own copy
  const std::vector<int8_t> input(16 * 16 * 3);
  Pose pose;
  EXPECT_TRUE(host_session.session().PushInput(input.data(), input.size(), &pose).ok());
}

TEST(HostSessionTest, ErrorsNameTheCallersSubjectAndTheStep) {
  std::vector<uint8_t> damaged = SmallModel(RandomModelHead::kLstm);
  damaged.resize(damaged.size() / 2);
  EXPECT_EQ(OpenError(damaged, SessionOptions()).rfind("m.kestrel: ", 0), 0u);

  SessionOptions too_long;
  too_long.window_length = Model::kMaxSequenceLength + 1;
  EXPECT_EQ(
      OpenError(SmallModel(RandomModelHead::kLstm), too_long).rfind("m.kestrel: memory plan: invalid argument: ", 0),
      0u);
}

TEST(HostSessionTest, CheckStatusThrowsWhatCodeAndMessage) {
  EXPECT_NO_THROW(host::CheckStatus(Status::Ok(), "push"));
  try {
    host::CheckStatus(Status::Error(StatusCode::kArenaTooSmall, "needs %d", 64), "push");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), (std::string("push: ") + StatusCodeName(StatusCode::kArenaTooSmall) + ": needs 64").c_str());
  }
}

}  // namespace
}  // namespace kestrel
