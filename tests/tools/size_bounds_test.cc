// Memory and size bounds (docs/reliability.md): images whose header claims more pixels than
// Kestrel decodes, networks larger than their bounds, thread counts past the cores, outputs
// that are folders, inputs that are folders or empty files, and the last line of defence
// (std::bad_alloc), each through the command line or the library as a user meets them. One
// test per class of input.
//
// Every command that could allocate a lot if its bound were missing runs under `ulimit -v`
// (Bounded): without the bound it fails in a fraction of a second instead of taking gigabytes.
#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "tests/tools/reliability_test_support.h"
#include "trainer/data/image_file.h"
#include "trainer/data/view_synthesis.h"
#include "trainer/eval/metrics.h"
#include "trainer/util/atomic_file.h"

namespace kestrel {
namespace {

namespace fs = std::filesystem;
using test_support::CommandResult;
using testing::Concat;
using testing::ReadFile;

constexpr const char* kMemoryLimitKb = "2000000";  // 2 GB of address space: kestrel needs < 1 GB

// `kestrel ARGS...` with its address space limited and killed after 60 s, so that a missing
// bound ends at once in a failed allocation (or, for threads, in a kill) rather than in
// gigabytes or hundreds of threads taken from the machine: before the thread bound, kestrel run
// --threads 256 spun for minutes on 2 cores.
CommandResult Bounded(const test_support::ScratchDir& dir, const std::vector<std::string>& args,
                      const std::string& limit_kb = kMemoryLimitKb) {
  return test_support::RunCommand(dir, "ulimit -v " + limit_kb + "; KESTREL_QUIET=1 timeout -s KILL 60 '" +
                                           test_support::BinaryPath("kestrel") + "' " + testing::ShellWords(args));
}

void BigEndian(uint32_t value, std::string* bytes, size_t at) {
  for (int i = 0; i < 4; ++i) (*bytes)[at + i] = static_cast<char>(value >> (24 - 8 * i));
}

// A real 1 x 1 PNG (8-bit colour, or 16-bit gray with `depth`) whose IHDR then claims `width` x
// `height`, its CRC recomputed: a few dozen bytes whose image data ends after one row.
std::string PngClaiming(uint32_t width, uint32_t height, bool depth = false) {
  std::vector<uint8_t> encoded;
  cv::imencode(".png", depth ? cv::Mat(1, 1, CV_16UC1, cv::Scalar(1000)) : cv::Mat(1, 1, CV_8UC3, cv::Scalar::all(90)),
               encoded);
  std::string png(encoded.begin(), encoded.end());
  EXPECT_EQ(png.substr(12, 4), "IHDR");
  BigEndian(width, &png, 16);
  BigEndian(height, &png, 20);
  const uLong crc = crc32(0, reinterpret_cast<const Bytef*>(png.data() + 12), 17);  // chunk type and data
  BigEndian(static_cast<uint32_t>(crc), &png, 29);
  return png;
}

// A real JPEG whose frame header (SOF0) then claims `width` x `height`.
std::string JpegClaiming(uint16_t width, uint16_t height) {
  std::vector<uint8_t> encoded;
  cv::imencode(".jpg", cv::Mat(8, 8, CV_8UC3, cv::Scalar::all(90)), encoded);
  std::string jpeg(encoded.begin(), encoded.end());
  const size_t sof = jpeg.find("\xff\xc0");
  EXPECT_NE(sof, std::string::npos);
  jpeg[sof + 5] = static_cast<char>(height >> 8);
  jpeg[sof + 6] = static_cast<char>(height);
  jpeg[sof + 7] = static_cast<char>(width >> 8);
  jpeg[sof + 8] = static_cast<char>(width);
  return jpeg;
}

fs::path TinyModel(const test_support::ScratchDir& dir) {
  const fs::path model = dir.path() / "tiny.kestrel";
  const CommandResult r = testing::Kestrel(dir, {"testmodel", "--arch", "tiny", "--head", "fc", "--input", "32",
                                                 "--fc-units", "16", "--out", model.string()});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  return model;
}

void ExpectRefused(const CommandResult& r, const std::string& expected, const std::string& what) {
  EXPECT_EQ(r.exit_code, 1) << what << "\n" << r.out;
  EXPECT_NE(r.err.find(expected), std::string::npos) << what << ": expected '" << expected << "' in:\n" << r.err;
}

TEST(SizeBoundsTest, AnImageLargerThanTheBoundIsRefusedFromItsHeader) {
  test_support::ScratchDir dir;
  const fs::path huge = dir.Write("huge.png", PngClaiming(32000, 32000));
  const fs::path wide = dir.Write("wide.png", PngClaiming(8000, 8000));
  const fs::path jpeg = dir.Write("huge.jpg", JpegClaiming(30000, 20000));
  const fs::path depth = dir.Write("huge.depth.png", PngClaiming(20000, 20000, /*depth=*/true));
  const fs::path panorama = dir.Write("panorama.png", PngClaiming(16384, 3000));
  // The header alone: no decode.
  data::ImageHeader header;
  EXPECT_EQ(data::ImageHeaderProblem(panorama, &header), "");
  EXPECT_EQ(header.width, 16384);
  EXPECT_EQ(header.height, 3000);
  EXPECT_NE(data::ImageHeaderProblem(huge).find("32000 x 32000 pixels: a side is over 16384 pixels"),
            std::string::npos);
  EXPECT_NE(data::ImageHeaderProblem(wide).find("8000 x 8000 pixels (64.0 megapixels): over 50.0 megapixels"),
            std::string::npos);
  EXPECT_NE(data::ImageHeaderProblem(jpeg).find("30000 x 20000 pixels"), std::string::npos);
  try {
    data::ReadDepthPng(depth);
    ADD_FAILURE() << "a 20000 x 20000 depth map was decoded";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(depth.string() + ": 20000 x 20000 pixels"), std::string::npos) << e.what();
  }
  // kestrel run, and a training set that names the image (found as it loads, before any decode).
  const fs::path model = TinyModel(dir);
  for (const fs::path& image : {huge, wide, jpeg}) {
    ExpectRefused(Bounded(dir, {"run", model.string(), image.string()}), image.string() + ": ", "kestrel run");
  }
  const fs::path data = dir.path() / "data";
  testing::WriteFile(data / "poses_train.txt",
                     testing::PoseLine(0) + testing::PoseLine(1, huge) + testing::PoseLine(2));
  testing::WritePoseList(data / "poses_test.txt", 200, 2);
  const fs::path run = dir.path() / "run";
  ExpectRefused(Bounded(dir, Concat({"train", "--out", run.string()}, testing::TinyTrainFlags(data))),
                "image " + huge.string() + " (" + std::to_string(fs::file_size(huge)) +
                    " bytes) 32000 x 32000 pixels: a side is over 16384 pixels",
                "kestrel train");
  EXPECT_FALSE(fs::exists(run));
}

TEST(SizeBoundsTest, NetworkSizesPastTheBoundsAreRefusedBeforeAllocating) {
  test_support::ScratchDir dir;
  const fs::path data = dir.path() / "data";
  testing::WriteKitchenDataset(data);
  const fs::path run = dir.path() / "run";
  // The tiny network's flags with `name` set to `value` (a flag given twice is an error).
  auto train = [&](const std::string& name, const std::string& value, std::vector<std::string> more = {}) {
    std::vector<std::string> flags = testing::TinyTrainFlags(data);
    bool replaced = false;
    for (size_t i = 0; i + 1 < flags.size(); ++i) {
      if (flags[i] == name) {
        flags[i + 1] = value;
        replaced = true;
      }
    }
    if (!replaced) flags = Concat(flags, {name, value});
    return Concat(Concat({"train", "--out", run.string()}, flags), more);
  };
  struct Case {
    std::vector<std::string> args;
    std::string expected;
  };
  const fs::path model = dir.path() / "m.kestrel";
  const std::vector<Case> cases = {
      {train("--width", "100"), "width_multiplier (--width) 100"},
      {train("--width", "1e9"), "width_multiplier (--width) must lie in (0, 1000], not 1e+09"},
      {train("--input-size", "12000"),
       "input 12000 x 12000 (input_width, input_height: --input-size, --input-width, --input-height): activation "
       "conv1 would have "
       "5.76e+08 elements per frame"},
      {train("--head", "lstm", {"--lstm-hidden", "100000"}), "lstm_hidden (--lstm-hidden) 100000"},
      {train("--fc-features", "2000000000"), "fc_features (--fc-features) 2000000000"},
      {train("--batch", "100000000"), "batch_size (--batch) 100000000"},
      {{"testmodel", "--width", "100", "--out", model.string()}, "--width 100, --input 224, --lstm-units 64"},
      {{"testmodel", "--lstm-units", "100000", "--out", model.string()}, "--lstm-units 100000"},
      {{"testmodel", "--head", "fc", "--fc-units", "2000000000", "--out", model.string()}, "--fc-units 2000000000"},
  };
  for (const Case& c : cases) {
    const CommandResult r = Bounded(dir, c.args);
    ExpectRefused(r, c.expected, testing::ShellWords(c.args));
    EXPECT_EQ(r.err.find("bad_alloc"), std::string::npos) << r.err;
  }
  EXPECT_FALSE(fs::exists(run));
  EXPECT_FALSE(fs::exists(model));
}

TEST(SizeBoundsTest, OutOfMemoryEndsInAMessageNamingTheCommand) {
  test_support::ScratchDir dir;
  // A 1.5 GB model file (sparse: no disk used) is within the 2 GiB a model file may have, but not
  // within a 1 GB address space: reading it fails to allocate, and the command says so.
  const fs::path model = dir.path() / "large.kestrel";
  std::ofstream(model).close();
  fs::resize_file(model, uintmax_t{1500} << 20);
  for (const std::string command : {"inspect", "run"}) {
    std::vector<std::string> args = {command, model.string()};
    if (command == "run") args.push_back(dir.Write("frame.png", PngClaiming(1, 1)).string());
    const CommandResult r = Bounded(dir, args, /*limit_kb=*/"1000000");
    ExpectRefused(r, "kestrel: error: " + command + ": out of memory (std::bad_alloc): ", command);
  }
}

// kestrel synth's and the runtime commands' --threads, as train's: at most the usable cores.
TEST(FlagBoundsTest, EveryThreadFlagIsBoundedByTheCores) {
  test_support::ScratchDir dir;
  const fs::path model = TinyModel(dir);
  const fs::path image = dir.Write("frame.png", PngClaiming(1, 1));
  const std::vector<std::vector<std::string>> commands = {
      {"synth", "--out", (dir.path() / "synth").string(), "--width", "8", "--height", "8", "--max-frames", "1",
       "--threads", "1000"},
      {"run", model.string(), image.string(), "--threads", "256"},
  };
  for (const std::vector<std::string>& args : commands) {
    ExpectRefused(Bounded(dir, args), "--threads " + args.back() + ": this process may use", testing::ShellWords(args));
  }
  EXPECT_FALSE(fs::exists(dir.path() / "synth"));
}

// An output that is a folder: refused before anything is written, no NAME.tmp.PID left.
TEST(OutputPathTest, AnOutputThatIsAFolderIsRefusedAndLeavesNoTemporary) {
  test_support::ScratchDir dir;
  const fs::path folder = dir.path() / "out.kestrel";
  fs::create_directories(folder);
  try {
    util::WriteFileAtomically(folder, "bytes");
    ADD_FAILURE() << "wrote over a folder";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("'" + folder.string() + "': it is a folder"), std::string::npos) << e.what();
  }
  const fs::path model = TinyModel(dir);
  for (const std::vector<std::string>& args : std::vector<std::vector<std::string>>{
           {"testmodel", "--arch", "tiny", "--head", "fc", "--input", "32", "--out", folder.string()},
           {"onnx", "--model", model.string(), "--out", folder.string()},
           {"golden", "--model", model.string(), "--out", folder.string()},
       }) {
    const CommandResult r = testing::Kestrel(dir, args);
    EXPECT_EQ(r.exit_code, 1) << testing::ShellWords(args);
    EXPECT_NE(r.err.find(folder.string()), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("folder"), std::string::npos) << r.err;
  }
  for (const fs::directory_entry& entry : fs::directory_iterator(dir.path())) {
    EXPECT_FALSE(util::IsAtomicTemporary(entry.path())) << entry.path() << " was left behind";
  }
  EXPECT_TRUE(fs::is_empty(folder));
}

// An existing --out folder that is not the command's own (train's run, synth's dataset, an
// experiment's runs, a demo's scene), or a file there: refused before anything is written into it.
TEST(OutputPathTest, AnOutputFolderOfOtherFilesIsRefused) {
  test_support::ScratchDir dir;
  const fs::path data = dir.path() / "data";
  testing::WriteKitchenDataset(data);
  const fs::path other = dir.path() / "home";
  const fs::path notes = dir.Write("home/notes.txt", "someone's files");
  const fs::path file = dir.Write("a-file", "not a folder");
  for (const fs::path& out : {other, file}) {
    const std::vector<std::vector<std::string>> commands = {
        Concat({"train", "--out", out.string()}, testing::TinyTrainFlags(data)),
        {"synth", "--out", out.string(), "--width", "8", "--height", "8", "--max-frames", "1", "--threads", "1"},
        {"experiments", "--data", data.string(), "--out", out.string(), "--threads", "1"},
        {"demo", "--out", out.string(), "--threads", "1"},
    };
    for (const std::vector<std::string>& args : commands) {
      const CommandResult r = Bounded(dir, args);
      EXPECT_EQ(r.exit_code, 1) << testing::ShellWords(args);
      EXPECT_NE(r.err.find("--out " + out.string() + " is a f"), std::string::npos) << r.err;
    }
  }
  EXPECT_EQ(ReadFile(notes), "someone's files");
  EXPECT_EQ(std::distance(fs::directory_iterator(other), fs::directory_iterator()), 1) << "written into";
  EXPECT_EQ(ReadFile(file), "not a folder");
}

// An integer flag out of its range, negative counts included: refused naming the flag, before
// anything runs (kestrel demo rendered its town with 1000 threads before training refused them).
TEST(FlagBoundsTest, IntegerFlagsOutOfRangeAreRefusedNamingTheFlag) {
  test_support::ScratchDir dir;
  const fs::path demo = dir.path() / "demo";
  const fs::path model = TinyModel(dir);
  struct Case {
    std::vector<std::string> args;
    std::string named;
  };
  const std::vector<Case> cases = {
      {{"compare", "--model", model.string(), "--data", dir.path().string(), "--frames", "-1"}, "--frames"},
      {{"compare", "--model", model.string(), "--data", dir.path().string(), "--kernel-threads", "256"},
       "--kernel-threads"},
      {{"export", "--checkpoint", dir.path().string(), "--calib-data", dir.path().string(), "--out",
        (dir.path() / "m.kestrel").string(), "--covariance-frames", "-1"},
       "--covariance-frames"},
      {{"demo", "--out", demo.string(), "--threads", "1000"}, "--threads"},
      {{"demo", "--out", demo.string(), "--batch", "0"}, "batch_size"},
      {{"demo", "--out", demo.string(), "--width", "100"}, "width_multiplier (--width) 100"},
  };
  for (const Case& c : cases) {
    const CommandResult r = Bounded(dir, c.args);
    EXPECT_NE(r.exit_code, 0) << testing::ShellWords(c.args);
    EXPECT_NE(r.err.find(c.named), std::string::npos) << testing::ShellWords(c.args) << "\n" << r.err;
    EXPECT_EQ((r.out + r.err).find("demo 1/5"), std::string::npos) << "the demo started: " << r.err;
  }
  EXPECT_FALSE(fs::exists(demo));
}

// A folder or an empty file where a command reads a file: refused naming the path.
TEST(InputPathTest, AFolderOrAnEmptyFileGivenAsAFileIsRefusedNamingIt) {
  test_support::ScratchDir dir;
  const fs::path model = TinyModel(dir);
  const fs::path folder = dir.path() / "folder";
  fs::create_directories(folder);
  const fs::path empty = dir.Write("empty.png", "");
  const fs::path empty_model = dir.Write("empty.kestrel", "");
  struct Case {
    std::vector<std::string> args;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {{"run", model.string(), folder.string()}, folder.string() + ": is a folder, not an image file"},
      {{"run", model.string(), empty.string()}, empty.string() + ": is empty (0 bytes)"},
      {{"run", folder.string(), empty.string()}, folder.string()},
      {{"run", empty_model.string(), empty.string()}, empty_model.string()},
      {{"inspect", folder.string()}, folder.string()},
      {{"inspect", empty_model.string()}, empty_model.string()},
      {{"golden", "--model", model.string(), "--replay", folder.string()}, folder.string() + "': it is a folder"},
      {{"train", "--data", empty.string(), "--out", (dir.path() / "run").string()},
       empty.string() + ": is a file, not a dataset folder"},
      {{"train", "--data", folder.string(), "--out", (dir.path() / "run").string(), "--config", folder.string()},
       "--config " + folder.string() + " is a folder, not a JSON file"},
  };
  for (const Case& c : cases) ExpectRefused(testing::Kestrel(dir, c.args), c.expected, testing::ShellWords(c.args));
}

// The nearest-thumbnail baseline decodes in grayscale: a damaged JPEG is corrupt there too.
TEST(SizeBoundsTest, TheThumbnailBaselineRefusesADamagedJpeg) {
  test_support::ScratchDir dir;
  const data::Dataset& kitchen = testing::KitchenTrainSplit();
  const std::string jpeg = ReadFile(kitchen.frames[0].image);
  const fs::path damaged =
      dir.Write("damaged.jpg", jpeg.substr(0, jpeg.size() / 2) + jpeg.substr(jpeg.size() / 2 + 2000));
  data::Dataset train;
  train.frames = {kitchen.frames[1], kitchen.frames[2]};
  train.frames[1].image = damaged;
  data::Dataset test;
  test.frames = {kitchen.frames[3]};
  try {
    eval::NearestThumbnailBaseline(train, test);
    ADD_FAILURE() << "the damaged JPEG was used";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(damaged.string() + ": corrupt JPEG (libjpeg: "), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace kestrel
