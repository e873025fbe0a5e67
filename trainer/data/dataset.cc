#include "trainer/data/dataset.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "trainer/data/image_file.h"
#include "trainer/data/jpeg_check.h"
#include "trainer/data/text_file.h"
#include "trainer/util/progress.h"

namespace kestrel::data {
namespace fs = std::filesystem;
namespace {

// Bad items named in one error, at most (the count of the rest follows).
constexpr size_t kMaxListedItems = 100;

using Labelled = LabelledFrame;
using Loaded = ParsedLabels;

// ---- images ----

// The last `count` bytes of a file (fewer when it is shorter).
std::string Tail(const fs::path& file, size_t size, size_t count) {
  std::ifstream in(file, std::ios::binary);
  const size_t n = std::min(size, count);
  std::string tail(n, '\0');
  in.seekg(static_cast<std::streamoff>(size - n));
  in.read(tail.data(), static_cast<std::streamsize>(n));
  return in ? tail : std::string();
}

// What is wrong with the image file of a frame (false when nothing): it exists, is not empty,
// OpenCV recognises its signature, a JPEG ends with its EOI marker (after any zero padding) and
// a PNG with its IEND chunk, its header reads and claims a size within image_file.h's bounds,
// and, with `decode`, it decodes (at 1/8 size, which still reads
// every byte of the compressed data).
bool ImageProblem(const fs::path& image, bool decode, BadItemKind* kind, std::string* what) {
  std::error_code error;
  if (!fs::is_regular_file(image, error)) {
    *kind = BadItemKind::kMissingImage;
    *what = "image " + image.string() + " does not exist";
    return true;
  }
  const uintmax_t size = fs::file_size(image, error);
  if (error || size == 0) {
    *kind = BadItemKind::kEmptyImage;
    *what = "image " + image.string() + (error ? " cannot be read: " + error.message() : " is empty (0 bytes)");
    return true;
  }
  *kind = BadItemKind::kCorruptImage;
  const std::string corrupt = "image " + image.string() + " (" + std::to_string(size) + " bytes) ";
  bool readable = false;
  try {
    readable = cv::haveImageReader(image.string());
  } catch (const cv::Exception&) {
  }
  if (!readable) {
    *what = corrupt + "is not an image file OpenCV reads";
    return true;
  }
  std::string head(8, '\0');
  std::ifstream(image, std::ios::binary).read(head.data(), 8);
  const std::string tail = Tail(image, size, 4096);
  const std::string kPng("\x89PNG\r\n\x1a\n", 8);
  const std::string kPngEnd("IEND\xae\x42\x60\x82", 8);
  if (head.compare(0, 2, "\xff\xd8") == 0) {
    const size_t last = tail.find_last_not_of('\0');
    if (last == std::string::npos || last < 1 || tail.compare(last - 1, 2, "\xff\xd9") != 0) {
      *what = corrupt + "is a JPEG without its end-of-image marker (truncated)";
      return true;
    }
  } else if (head == kPng) {
    if (tail.size() < kPngEnd.size() || tail.compare(tail.size() - kPngEnd.size(), kPngEnd.size(), kPngEnd) != 0) {
      *what = corrupt + "is a PNG without its IEND chunk at the end (truncated)";
      return true;
    }
  }
  // The size its header claims, before anything decodes it (image_file.h): a few kilobytes
  // can claim 32000 x 32000 pixels.
  const std::string header_problem = ImageHeaderProblem(image);
  if (!header_problem.empty()) {
    *what = corrupt + header_problem;
    return true;
  }
  if (decode) {
    // A JPEG that OpenCV decodes with libjpeg warnings (a damaged middle) is corrupt too.
    const std::string jpeg_problem = JpegFileProblem(image);
    if (!jpeg_problem.empty()) {
      *what = corrupt + "does not decode cleanly (" + jpeg_problem + ")";
      return true;
    }
    bool decoded = false;
    try {
      decoded = !cv::imread(image.string(), cv::IMREAD_REDUCED_GRAYSCALE_8).empty();
    } catch (const cv::Exception&) {
    }
    if (!decoded) {
      *what = corrupt + "does not decode";
      return true;
    }
  }
  return false;
}

// Checks every frame's image (in threads); moves the frames with a bad one to `loaded->bad`.
void CheckImages(bool decode, Loaded* loaded) {
  std::vector<Labelled>& frames = loaded->frames;
  std::vector<BadItem> problems(frames.size());
  std::vector<char> bad(frames.size(), 0);
  std::atomic<size_t> next{0};
  std::atomic<size_t> done{0};
  auto work = [&] {
    for (size_t i = next++; i < frames.size(); i = next++) {
      std::string what;
      if (ImageProblem(frames[i].frame.image, decode, &problems[i].kind, &what)) {
        problems[i].message = Located(frames[i].source, frames[i].line, what);
        problems[i].recording = frames[i].frame.recording;
        problems[i].frame_number = frames[i].frame.frame_number;
        bad[i] = 1;
      }
      ++done;
    }
  };
  const size_t threads = std::min<size_t>({std::max(1u, std::thread::hardware_concurrency()), 8, frames.size()});
  std::vector<std::thread> workers;
  for (size_t t = 0; t < threads; ++t) workers.emplace_back(work);
  if (decode) {
    // Decoding takes seconds on a large dataset: the caller's thread reports progress.
    util::Progress progress("checking images", static_cast<int64_t>(frames.size()), "image");
    while (done < frames.size()) {
      progress.Update(static_cast<int64_t>(done));
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    progress.Finish();
  }
  for (std::thread& worker : workers) worker.join();
  std::vector<Labelled> good;
  good.reserve(frames.size());
  for (size_t i = 0; i < frames.size(); ++i) {
    if (bad[i]) {
      loaded->bad.push_back(std::move(problems[i]));
    } else {
      good.push_back(std::move(frames[i]));
    }
  }
  frames = std::move(good);
}

// Orders by recording (natural order), then frame number. Two labels for one place are both
// bad: which of them belongs to the image is unknown.
void SortFrames(Loaded* loaded) {
  std::vector<Labelled>& frames = loaded->frames;
  std::stable_sort(frames.begin(), frames.end(), [](const Labelled& a, const Labelled& b) {
    return a.frame.recording != b.frame.recording ? NaturalLess(a.frame.recording, b.frame.recording)
                                                  : a.frame.frame_number < b.frame.frame_number;
  });
  std::vector<Labelled> unique;
  unique.reserve(frames.size());
  for (size_t begin = 0; begin < frames.size();) {
    size_t end = begin + 1;
    const FrameRecord& first = frames[begin].frame;
    while (end < frames.size() && frames[end].frame.recording == first.recording &&
           frames[end].frame.frame_number == first.frame_number) {
      ++end;
    }
    if (end - begin == 1) {
      unique.push_back(std::move(frames[begin]));
    } else {
      for (size_t i = begin; i < end; ++i) {
        const Labelled& other = frames[i == begin ? begin + 1 : begin];
        loaded->bad.push_back(
            BadItem{BadItemKind::kDuplicateFrame,
                    Located(frames[i].source, frames[i].line,
                            "frames " + frames[i].frame.image.string() + " and " + other.frame.image.string() + " (" +
                                Where(other.source, other.line) + ") have the same recording '" + first.recording +
                                "' and frame number " + std::to_string(first.frame_number)),
                    first.recording, first.frame_number});
      }
    }
    begin = end;
  }
  frames = std::move(unique);
}

// ---- 7-Scenes ----

std::vector<std::string> SevenScenesSplit(const fs::path& split_file) {
  return ParseSevenScenesSplit(ReadText(split_file), split_file);
}

geometry::CameraPose ReadSevenScenesPose(const fs::path& file) {
  std::string text;
  try {
    text = ReadText(file);
  } catch (const std::runtime_error& error) {
    throw BadItemError(BadItemKind::kBadLabel, error.what());
  }
  return ParseSevenScenesPose(text, file);
}

bool EndsWith(const std::string& name, const std::string& suffix) {
  return name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// X.depth.png for X.color.png / X.color.jpg (7-Scenes), X.png (Cambridge, kestrel synth).
fs::path DepthBeside(const fs::path& image) {
  std::string name = image.filename().string();
  for (const char* colour : {".color.png", ".color.jpg"}) {
    if (EndsWith(name, colour)) return image.parent_path() / (name.substr(0, name.size() - 10) + ".depth.png");
  }
  return image.parent_path() / (image.stem().string() + ".depth.png");
}

// Every frame's depth image beside its colour image, where there is one (and the frame has none).
void FindDepthBeside(Loaded* loaded) {
  for (Labelled& labelled : loaded->frames) {
    if (!labelled.frame.depth.empty()) continue;
    const fs::path depth = DepthBeside(labelled.frame.image);
    if (fs::is_regular_file(depth)) labelled.frame.depth = depth;
  }
}

// The intrinsics of every frame, by the rule of LoadOptions::camera and Dataset::intrinsics_from.
void AttachIntrinsics(const fs::path& root, DatasetFormat format, const LoadOptions& options, Dataset* dataset) {
  std::optional<CameraTable> table;
  std::optional<CameraIntrinsics> shared;
  if (fs::exists(root / kCameraTableFile)) {
    table = ReadCameraTable(root);
    dataset->intrinsics_from = (root / kCameraTableFile).string();
  } else if (fs::exists(root / kCameraMatrixFile)) {
    shared = ReadCameraMatrix(root / kCameraMatrixFile);
    dataset->intrinsics_from = (root / kCameraMatrixFile).string();
  } else if (format == DatasetFormat::kSevenScenes) {
    shared = SevenScenesCamera();
    dataset->intrinsics_from = "7-Scenes' published camera (fx = fy = 585, 320, 240 at 640x480)";
  }
  bool used_default = false;
  for (FrameRecord& frame : dataset->frames) {
    if (table) {
      if (const CameraIntrinsics* camera = table->Find(root, frame.image)) frame.camera = *camera;
    } else {
      frame.camera = shared;
    }
    if (!frame.camera && options.camera) {
      frame.camera = options.camera;
      used_default = true;
    }
  }
  if (used_default) {
    dataset->intrinsics_from += std::string(dataset->intrinsics_from.empty() ? "" : " and ") + "LoadOptions::camera";
  }
}

void LoadSevenScenesSequence(const fs::path& root, const std::string& folder, const fs::path& named_in,
                             const LoadOptions& options, Loaded* loaded) {
  const fs::path dir = root / folder;
  if (!fs::is_directory(dir)) Fail(named_in, 0, "sequence folder " + dir.string() + " does not exist");
  const std::string pose_suffix = ".pose.txt";
  std::set<std::string> pose_stems;
  std::vector<fs::path> images;
  size_t found = 0;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (EndsWith(name, ".color.png") || EndsWith(name, ".color.jpg")) images.push_back(entry.path());
    if (!EndsWith(name, pose_suffix)) continue;
    ++found;
    const std::string stem = name.substr(0, name.size() - pose_suffix.size());  // frame-000042
    pose_stems.insert(stem);
    try {
      Labelled labelled;
      labelled.source = entry.path();
      FrameRecord& frame = labelled.frame;
      frame.recording = folder;
      frame.frame_number = FrameNumberFromName(entry.path());
      if (frame.frame_number < 0) FailItem(BadItemKind::kBadLabel, entry.path(), 0, "no frame number in the file name");
      frame.pose = ReadSevenScenesPose(entry.path());
      frame.image = dir / (stem + ".color.png");
      if (!fs::exists(frame.image)) {
        const fs::path jpg = dir / (stem + ".color.jpg");
        if (fs::exists(jpg) || !options.require_images) frame.image = jpg;
      }
      if (options.require_images && !fs::exists(frame.image)) {
        FailItem(BadItemKind::kMissingImage, entry.path(), 0,
                 "no image beside it: neither " + (dir / (stem + ".color.png")).string() + " nor .color.jpg");
      }
      loaded->frames.push_back(std::move(labelled));
    } catch (const BadItemError& error) {
      loaded->bad.push_back(error.item(folder, FrameNumberFromName(entry.path())));
    }
  }
  if (found == 0) Fail(dir, 0, "no frame-*.pose.txt files");
  if (!options.require_images) return;
  std::sort(images.begin(), images.end());
  for (const fs::path& image : images) {
    const std::string name = image.filename().string();
    const std::string stem = name.substr(0, name.size() - std::string(".color.png").size());
    if (pose_stems.count(stem) == 0) {
      loaded->bad.push_back(BadItem{BadItemKind::kUnlabelledImage,
                                    Located(image, 0, "frame image without its pose file " + stem + pose_suffix),
                                    folder, FrameNumberFromName(image)});
    }
  }
}

void LoadSevenScenes(const fs::path& root, Split split, const LoadOptions& options, Loaded* loaded) {
  std::vector<std::string> folders;
  fs::path named_in = root;
  if (split == Split::kAll) {
    for (const fs::directory_entry& entry : fs::directory_iterator(root)) {
      const std::string name = entry.path().filename().string();
      if (entry.is_directory() && name.rfind("seq-", 0) == 0) folders.push_back(name);
    }
    if (folders.empty()) Fail(root, 0, "no seq-XX folders");
    std::sort(folders.begin(), folders.end());
  } else {
    named_in = root / (split == Split::kTrain ? "TrainSplit.txt" : "TestSplit.txt");
    if (!fs::is_regular_file(named_in)) Fail(named_in, 0, "split file does not exist");
    folders = SevenScenesSplit(named_in);
  }
  for (const std::string& folder : folders) LoadSevenScenesSequence(root, folder, named_in, options, loaded);
}

// ---- Cambridge Landmarks ----

void LoadCambridgeFile(const fs::path& root, const fs::path& file, Loaded* loaded) {
  ParseCambridgeLabels(ReadText(file), root, file, loaded);
}

void LoadCambridge(const fs::path& root, Split split, Loaded* loaded) {
  std::vector<fs::path> files;
  if (split != Split::kTest) files.push_back(root / "dataset_train.txt");
  if (split != Split::kTrain) files.push_back(root / "dataset_test.txt");
  for (const fs::path& file : files) LoadCambridgeFile(root, file, loaded);
}

// ---- Kestrel pose list ----

fs::path PoseListFile(const fs::path& root, Split split) {
  switch (split) {
    case Split::kTrain:
      return root / "poses_train.txt";
    case Split::kTest:
      return root / "poses_test.txt";
    case Split::kAll:
      return root / "poses.txt";
  }
  return {};
}

void LoadPoseListFile(const fs::path& root, const fs::path& file, bool require_images, Loaded* loaded) {
  ParsePoseList(ReadText(file), root, file, require_images, loaded);
}

void LoadPoseList(const fs::path& root, Split split, bool require_images, Loaded* loaded) {
  std::vector<fs::path> files = {PoseListFile(root, split)};
  if (split == Split::kAll && !fs::exists(files[0])) {
    files = {PoseListFile(root, Split::kTrain), PoseListFile(root, Split::kTest)};
  }
  for (const fs::path& file : files) {
    if (!fs::is_regular_file(file)) Fail(file, 0, "pose list does not exist");
    LoadPoseListFile(root, file, require_images, loaded);
  }
}

// Numbers the parts of each recording between skipped frames (FrameRecord::segment).
void MarkGaps(const std::vector<BadItem>& bad, std::vector<Labelled>* frames) {
  std::map<std::string, std::vector<int64_t>> skipped;  // recording -> frame numbers left out
  for (const BadItem& item : bad) {
    if (item.frame_number >= 0) skipped[item.recording].push_back(item.frame_number);
  }
  for (auto& [recording, numbers] : skipped) std::sort(numbers.begin(), numbers.end());
  for (size_t i = 1; i < frames->size(); ++i) {
    const FrameRecord& previous = (*frames)[i - 1].frame;
    FrameRecord& frame = (*frames)[i].frame;
    if (frame.recording != previous.recording) continue;
    frame.segment = previous.segment;
    const auto gaps = skipped.find(frame.recording);
    if (gaps == skipped.end()) continue;
    // A skipped frame number in (previous, frame]: the sequence breaks here.
    const auto after = std::upper_bound(gaps->second.begin(), gaps->second.end(), previous.frame_number);
    if (after != gaps->second.end() && *after <= frame.frame_number) ++frame.segment;
  }
}

// The error that names every bad item.
[[noreturn]] void FailBadItems(const fs::path& root, Split split, const std::vector<BadItem>& bad) {
  std::string message = root.string() + ": " + std::to_string(bad.size()) + " bad item" + (bad.size() == 1 ? "" : "s") +
                        " in the " + ToString(split) +
                        " split (LoadOptions::skip_bad / --skip-bad leaves them out and uses the rest):";
  for (size_t i = 0; i < bad.size() && i < kMaxListedItems; ++i) message += "\n  " + bad[i].message;
  if (bad.size() > kMaxListedItems) message += "\n  ... and " + std::to_string(bad.size() - kMaxListedItems) + " more";
  throw std::runtime_error(message);
}

}  // namespace

bool NaturalLess(const std::string& a, const std::string& b) {
  const auto digit = [](char c) { return std::isdigit(static_cast<unsigned char>(c)) != 0; };
  const auto run_end = [&](const std::string& s, size_t i) {
    while (i < s.size() && digit(s[i])) ++i;
    return i;
  };
  const auto without_zeros = [](const std::string& s, size_t begin, size_t end) {
    while (begin + 1 < end && s[begin] == '0') ++begin;
    return s.substr(begin, end - begin);
  };
  size_t i = 0;
  size_t j = 0;
  while (i < a.size() && j < b.size()) {
    if (digit(a[i]) && digit(b[j])) {
      const size_t i_end = run_end(a, i);
      const size_t j_end = run_end(b, j);
      const std::string x = without_zeros(a, i, i_end);
      const std::string y = without_zeros(b, j, j_end);
      if (x.size() != y.size()) return x.size() < y.size();
      if (x != y) return x < y;
      i = i_end;
      j = j_end;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  if (a.size() - i != b.size() - j) return a.size() - i < b.size() - j;
  return a < b;
}

DatasetFormat DetectFormat(const fs::path& root) {
  if (!fs::is_directory(root)) {
    Fail(root, 0, fs::exists(root) ? "is a file, not a dataset folder" : "dataset folder does not exist");
  }
  const auto exists = [&root](const char* name) { return fs::exists(root / name); };
  bool has_sequences = false;
  for (const fs::directory_entry& entry : fs::directory_iterator(root)) {
    has_sequences |= entry.is_directory() && entry.path().filename().string().rfind("seq-", 0) == 0;
  }
  std::vector<DatasetFormat> found;
  if (exists("poses.txt") || exists("poses_train.txt") || exists("poses_test.txt")) {
    found.push_back(DatasetFormat::kPoseList);
  }
  if (exists("dataset_train.txt") || exists("dataset_test.txt")) found.push_back(DatasetFormat::kCambridge);
  if (exists("TrainSplit.txt") || exists("TestSplit.txt") || has_sequences) {
    found.push_back(DatasetFormat::kSevenScenes);
  }
  if (found.empty()) {
    Fail(root, 0,
         "no dataset found: expected poses_train.txt / poses_test.txt / poses.txt (pose list), "
         "dataset_train.txt / dataset_test.txt (Cambridge) or TrainSplit.txt / TestSplit.txt / seq-XX folders "
         "(7-Scenes)");
  }
  if (found.size() > 1) {
    Fail(root, 0,
         "holds files of both the " + ToString(found[0]) + " and the " + ToString(found[1]) +
             " formats; name the format");
  }
  return found[0];
}

Dataset LoadDataset(const fs::path& root, Split split, DatasetFormat format, const LoadOptions& options) {
  Dataset dataset;
  dataset.root = root;
  dataset.split = split;
  dataset.format = format == DatasetFormat::kAuto ? DetectFormat(root) : format;
  Loaded loaded;
  switch (dataset.format) {
    case DatasetFormat::kSevenScenes:
      LoadSevenScenes(root, split, options, &loaded);
      break;
    case DatasetFormat::kCambridge:
      LoadCambridge(root, split, &loaded);
      break;
    case DatasetFormat::kPoseList:
      LoadPoseList(root, split, options.require_images, &loaded);
      break;
    case DatasetFormat::kAuto:
      break;
  }
  SortFrames(&loaded);
  if (options.require_images) {
    FindDepthBeside(&loaded);
    CheckImages(options.skip_bad, &loaded);
  }
  std::stable_sort(loaded.bad.begin(), loaded.bad.end(),
                   [](const BadItem& a, const BadItem& b) { return NaturalLess(a.message, b.message); });
  if (!loaded.bad.empty() && !options.skip_bad) FailBadItems(root, split, loaded.bad);
  MarkGaps(loaded.bad, &loaded.frames);
  dataset.skipped = std::move(loaded.bad);
  dataset.frames.reserve(loaded.frames.size());
  for (Labelled& labelled : loaded.frames) dataset.frames.push_back(std::move(labelled.frame));
  if (dataset.frames.empty()) {
    Fail(root, 0,
         "the " + ToString(split) + " split holds no frames" +
             (dataset.skipped.empty() ? "" : " (all " + std::to_string(dataset.skipped.size()) + " were bad)"));
  }
  AttachIntrinsics(root, dataset.format, options, &dataset);
  for (const FrameRecord& frame : dataset.frames) dataset.frames_with_depth += frame.depth.empty() ? 0 : 1;
  return dataset;
}

std::string SkippedReport(const Dataset& dataset) {
  if (dataset.skipped.empty()) return "";
  int counts[kBadItemKinds] = {};
  for (const BadItem& item : dataset.skipped) ++counts[static_cast<int>(item.kind)];
  const size_t items = dataset.frames.size() + dataset.skipped.size();
  std::string report = "skipped " + std::to_string(dataset.skipped.size()) + " of " + std::to_string(items) +
                       " items of " + dataset.root.string() + " (" + ToString(dataset.split) + " split):";
  const char* separator = " ";
  for (int k = 0; k < kBadItemKinds; ++k) {
    if (counts[k] == 0) continue;
    report += separator + std::to_string(counts[k]) + " " + ToString(static_cast<BadItemKind>(k)) +
              (counts[k] > 1 ? "s" : "");
    separator = ", ";
  }
  for (const BadItem& item : dataset.skipped) report += "\n  " + ToString(item.kind) + ": " + item.message;
  return report;
}

std::string ToString(BadItemKind kind) {
  switch (kind) {
    case BadItemKind::kBadLabel:
      return "bad label";
    case BadItemKind::kMissingImage:
      return "missing image";
    case BadItemKind::kEmptyImage:
      return "empty image";
    case BadItemKind::kCorruptImage:
      return "corrupt image";
    case BadItemKind::kUnlabelledImage:
      return "unlabelled image";
    case BadItemKind::kDuplicateFrame:
      return "duplicate frame";
  }
  return "?";
}

std::vector<Window> MakeSequences(const Dataset& dataset, int length, int stride) {
  if (length < 1 || stride < 1) {
    throw std::invalid_argument("sequences: length " + std::to_string(length) + " and stride " +
                                std::to_string(stride) + " must be at least 1");
  }
  std::vector<Window> windows;
  const std::vector<FrameRecord>& frames = dataset.frames;
  for (size_t begin = 0; begin < frames.size();) {
    size_t end = begin;
    while (end < frames.size() && InOneSequence(frames[end], frames[begin])) ++end;
    for (size_t first = begin; first + size_t(length) <= end; first += size_t(stride)) {
      windows.push_back(Window{first, length});
    }
    begin = end;
  }
  return windows;
}

std::string ToString(Split split) {
  switch (split) {
    case Split::kTrain:
      return "train";
    case Split::kTest:
      return "test";
    case Split::kAll:
      return "all";
  }
  return "?";
}

std::string ToString(DatasetFormat format) {
  switch (format) {
    case DatasetFormat::kAuto:
      return "auto";
    case DatasetFormat::kSevenScenes:
      return "7scenes";
    case DatasetFormat::kCambridge:
      return "cambridge";
    case DatasetFormat::kPoseList:
      return "list";
  }
  return "?";
}

Split ParseSplit(const std::string& name) {
  for (Split split : {Split::kTrain, Split::kTest, Split::kAll}) {
    if (name == ToString(split)) return split;
  }
  throw std::invalid_argument("unknown split '" + name + "' (train, test, all)");
}

DatasetFormat ParseDatasetFormat(const std::string& name) {
  for (DatasetFormat format :
       {DatasetFormat::kAuto, DatasetFormat::kSevenScenes, DatasetFormat::kCambridge, DatasetFormat::kPoseList}) {
    if (name == ToString(format)) return format;
  }
  throw std::invalid_argument("unknown dataset format '" + name + "' (auto, 7scenes, cambridge, list)");
}

}  // namespace kestrel::data
