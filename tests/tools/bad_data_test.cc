// Bad frames in a dataset, as `kestrel train`, `eval`, `export` and `compare` meet them
// (docs/reliability.md): without --skip-bad each command fails and names every bad item (file
// and line); with it, it leaves them out, says how many and why on stderr, and reports
// skipped_items in its JSON.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "tests/tools/reliability_test_support.h"

namespace kestrel {
namespace {

namespace fs = std::filesystem;
using test_support::CommandResult;
using testing::Concat;
using testing::Kestrel;
using testing::PoseLine;
using testing::ReadFile;
using testing::TimedResult;

// The tiny dataset of reliability_test_support.h with broken copies of real frames: in the
// train list an empty image (line 3), a truncated one (line 6), a missing one (line 9) and a
// line without its quaternion (line 12); in the test list an image that is not one (line 2).
struct BrokenDataset {
  fs::path dir;
  std::vector<std::string> train_bad, test_bad;  // "file:line" of each bad item
};

BrokenDataset WriteBrokenDataset(const fs::path& dir) {
  BrokenDataset d{dir, {}, {}};
  const std::string jpeg = ReadFile(testing::KitchenTrainSplit().frames[5].image);
  testing::WriteFile(dir / "broken" / "empty.jpg", "");
  testing::WriteFile(dir / "broken" / "truncated.jpg", jpeg.substr(0, jpeg.size() * 3 / 4));
  testing::WriteFile(dir / "broken" / "garbage.jpg", "these bytes are not an image at all");
  std::string train;
  for (size_t i = 0; i < 24; ++i) {
    if (i == 2) {
      train += PoseLine(i, dir / "broken" / "empty.jpg");
    } else if (i == 5) {
      train += PoseLine(i, dir / "broken" / "truncated.jpg");
    } else if (i == 8) {
      train += PoseLine(i, dir / "broken" / "absent.jpg");
    } else if (i == 11) {
      const std::string line = PoseLine(i);
      train += line.substr(0, line.find(' ')) + " 1 2 3\n";
    } else {
      train += PoseLine(i);
    }
  }
  testing::WriteFile(dir / "poses_train.txt", train);
  std::string test;
  for (size_t i = 200; i < 208; ++i) test += i == 201 ? PoseLine(i, dir / "broken" / "garbage.jpg") : PoseLine(i);
  testing::WriteFile(dir / "poses_test.txt", test);
  const std::string train_list = (dir / "poses_train.txt").string(), test_list = (dir / "poses_test.txt").string();
  d.train_bad = {train_list + ":3: image " + (dir / "broken/empty.jpg").string() + " is empty",
                 train_list + ":6: image " + (dir / "broken/truncated.jpg").string(),
                 train_list + ":9: image " + (dir / "broken/absent.jpg").string() + " does not exist",
                 train_list + ":12: expected 'image x y z qw qx qy qz [depth]' (8 or 9 fields), found 4 fields"};
  d.test_bad = {test_list + ":2: image " + (dir / "broken/garbage.jpg").string()};
  return d;
}

void ExpectNamesEach(const CommandResult& r, const std::vector<std::string>& items, const std::string& what) {
  EXPECT_EQ(r.exit_code, 1) << what;
  for (const std::string& item : items)
    EXPECT_NE(r.err.find(item), std::string::npos) << what << ": " << item << "\n" << r.err;
}

nlohmann::json JsonOf(const CommandResult& r, const std::string& what) {
  EXPECT_EQ(r.exit_code, 0) << what << ":\n" << r.err;
  try {
    return nlohmann::json::parse(r.out);
  } catch (const std::exception& error) {
    ADD_FAILURE() << what << ": no JSON on stdout: " << error.what() << "\n" << r.out;
    return nlohmann::json::object();
  }
}

TEST(BadDataTest, EveryCommandNamesBadItemsOrSkipsThemWithACount) {
  test_support::ScratchDir dir;
  const BrokenDataset broken = WriteBrokenDataset(dir.path() / "data");
  const fs::path good = testing::WriteKitchenDataset(dir.path() / "good");
  const std::vector<std::string> flags =
      Concat(testing::TinyTrainFlags(broken.dir), {"--max-steps", "2", "--eval-every", "1"});
  const std::string data = broken.dir.string();

  // train
  ExpectNamesEach(Kestrel(dir, Concat({"train", "--out", (dir.path() / "refused").string()}, flags)), broken.train_bad,
                  "train");
  const fs::path run = dir.path() / "run";
  const CommandResult trained = Kestrel(dir, Concat({"train", "--out", run.string(), "--skip-bad", "--json"}, flags));
  EXPECT_EQ(JsonOf(trained, "train --skip-bad").value("skipped_items", -1), 5);
  EXPECT_NE(trained.err.find("skipped 4 of 24 items of " + data +
                             " (train split): 1 bad label, 1 missing image, 1 empty image, 1 corrupt image"),
            std::string::npos)
      << trained.err;
  EXPECT_NE(trained.err.find("skipped 1 of 8 items of " + data + " (test split): 1 corrupt image"), std::string::npos)
      << trained.err;
  for (const std::string& item : broken.train_bad) EXPECT_NE(trained.err.find(item), std::string::npos) << item;

  // eval
  ExpectNamesEach(Kestrel(dir, {"eval", "--checkpoint", run.string(), "--data", data, "--threads", "1"}),
                  broken.test_bad, "eval");
  const nlohmann::json evaluated = JsonOf(
      Kestrel(dir, {"eval", "--checkpoint", run.string(), "--data", data, "--threads", "1", "--skip-bad", "--json"}),
      "eval --skip-bad");
  EXPECT_EQ(evaluated.value("skipped_items", -1), 1);
  EXPECT_EQ(evaluated.value("frames", -1), 7);

  // export: the broken train split calibrates
  const fs::path model = dir.path() / "model.kestrel";
  const std::vector<std::string> export_args = {
      "export", "--checkpoint", run.string(), "--calib-data", data, "--out", model.string(), "--calib-frames",
      "24",     "--golden",     "0",          "--threads",    "1"};
  ExpectNamesEach(Kestrel(dir, export_args), broken.train_bad, "export");
  EXPECT_FALSE(fs::exists(model));
  const nlohmann::json exported =
      JsonOf(Kestrel(dir, Concat(export_args, {"--skip-bad", "--json"})), "export --skip-bad");
  EXPECT_EQ(exported.value("skipped_items", -1), 4);
  EXPECT_EQ(exported.value("calibration_frames", -1), 20);

  // compare
  const std::vector<std::string> compare_args = {"compare",      "--model",    model.string(), "--data", data,
                                                 "--checkpoint", run.string(), "--threads",    "1"};
  ExpectNamesEach(Kestrel(dir, compare_args), broken.test_bad, "compare");
  const nlohmann::json compared =
      JsonOf(Kestrel(dir, Concat(compare_args, {"--skip-bad", "--json"})), "compare --skip-bad");
  EXPECT_EQ(compared.value("skipped_items", -1), 1);
  EXPECT_EQ(compared.value("frames", -1), 7);
  EXPECT_EQ(compared.value("mismatched_values", -1), 0);

  // Nothing bad: nothing skipped, nothing said.
  const CommandResult clean = Kestrel(
      dir, {"eval", "--checkpoint", run.string(), "--data", good.string(), "--threads", "1", "--skip-bad", "--json"});
  EXPECT_EQ(JsonOf(clean, "eval on good data").value("skipped_items", -1), 0);
  EXPECT_EQ(clean.err.find("skipped"), std::string::npos) << clean.err;
}

// OpenCV decodes a truncated JPEG (grey where the data ran out) and one with bytes cut from its
// middle with only a libjpeg warning; `kestrel run` gives no pose for either and exits 1, after
// the good frame before it.
TEST(BadDataTest, KestrelRunPrintsNoPoseForATruncatedOrDamagedJpeg) {
  test_support::ScratchDir dir;
  const fs::path model = dir.path() / "tiny.kestrel";
  ASSERT_EQ(Kestrel(dir, {"testmodel", "--arch", "tiny", "--out", model.string()}).exit_code, 0);
  const std::string jpeg = ReadFile(testing::KitchenTrainSplit().frames[5].image);
  const fs::path good = dir.path() / "good.jpg";
  testing::WriteFile(good, jpeg);
  const fs::path truncated = dir.path() / "truncated.jpg";
  testing::WriteFile(truncated, jpeg.substr(0, jpeg.size() * 3 / 4));
  const fs::path damaged = dir.path() / "damaged.jpg";
  testing::WriteFile(damaged, jpeg.substr(0, jpeg.size() / 2) + jpeg.substr(jpeg.size() / 2 + 2000));
  for (const fs::path& bad : {truncated, damaged}) {
    const CommandResult r = Kestrel(dir, {"run", model.string(), good.string(), bad.string()});
    EXPECT_EQ(r.exit_code, 1) << bad << "\n" << r.out;
    EXPECT_NE(r.out.find(good.string() + "  position"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find(bad.string()), std::string::npos) << "a pose for " << bad << ":\n" << r.out;
    EXPECT_NE(r.err.find(bad.string() + ": corrupt JPEG (libjpeg: "), std::string::npos) << r.err;
  }
}

}  // namespace
}  // namespace kestrel
