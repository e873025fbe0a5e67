#include "trainer/data/dataset.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace kestrel::data {
namespace fs = std::filesystem;
namespace {

// A quaternion in a label file further than this from unit length is taken as corrupt rather
// than silently normalised (the real files carry 6 or more digits: |q| - 1 ~ 1e-6).
constexpr double kQuaternionNormTolerance = 1e-3;
// 7-Scenes rotation blocks: singular values this close to 1 (7-digit numbers: ~1e-7).
constexpr double kRotationTolerance = 1e-3;

[[noreturn]] void Fail(const fs::path& file, int line, const std::string& what) {
  std::ostringstream message;
  message << file.string();
  if (line > 0) message << ":" << line;
  message << ": " << what;
  throw std::runtime_error(message.str());
}

// A text file as lines without their line ends (LF or CRLF).
std::vector<std::string> ReadLines(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) Fail(file, 0, "cannot open file");
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
  }
  if (in.bad()) Fail(file, 0, "read error");
  return lines;
}

std::vector<std::string> Tokens(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> tokens;
  std::string token;
  while (in >> token) tokens.push_back(token);
  return tokens;
}

// A finite decimal number, the whole token (accepts "7.0352107e-001").
double ParseNumber(const std::string& token, const fs::path& file, int line, const std::string& field) {
  errno = 0;
  char* end = nullptr;
  const double value = std::strtod(token.c_str(), &end);
  if (end == token.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(value)) {
    Fail(file, line, field + ": '" + token + "' is not a finite number");
  }
  return value;
}

// The number in a frame's file name: the last run of digits of the name without its extension
// ("frame00042.png" -> 42, "frame-000042.color.png" -> 42). -1 when there is none.
int64_t FrameNumberFromName(const fs::path& image) {
  const std::string stem = image.stem().string();
  size_t end = stem.size();
  while (end > 0 && std::isdigit(static_cast<unsigned char>(stem[end - 1])) == 0) --end;
  size_t begin = end;
  while (begin > 0 && std::isdigit(static_cast<unsigned char>(stem[begin - 1])) != 0) --begin;
  if (begin == end || end - begin > 18) return -1;
  return std::stoll(stem.substr(begin, end - begin));
}

Eigen::Quaterniond ParseQuaternion(const std::vector<std::string>& tokens, size_t first, const fs::path& file,
                                   int line) {
  const Eigen::Quaterniond q(ParseNumber(tokens[first], file, line, "quaternion w"),
                             ParseNumber(tokens[first + 1], file, line, "quaternion x"),
                             ParseNumber(tokens[first + 2], file, line, "quaternion y"),
                             ParseNumber(tokens[first + 3], file, line, "quaternion z"));
  if (std::abs(q.norm() - 1.0) > kQuaternionNormTolerance) {
    std::ostringstream what;
    what << "quaternion has norm " << q.norm() << ", expected 1";
    Fail(file, line, what.str());
  }
  return q;
}

void CheckImage(const FrameRecord& frame, const fs::path& list_file, int line, const LoadOptions& options) {
  if (options.require_images && !fs::is_regular_file(frame.image)) {
    Fail(list_file, line, "image " + frame.image.string() + " does not exist");
  }
}

// Names with their digit runs compared as numbers: "seq2" < "seq10". Ties ("seq01", "seq1")
// fall back to plain text order, so the order stays strict.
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

// Orders by recording (natural order), then frame number; two frames with the same place are
// an error.
void SortFrames(std::vector<FrameRecord>* frames, const fs::path& source) {
  std::stable_sort(frames->begin(), frames->end(), [](const FrameRecord& a, const FrameRecord& b) {
    return a.recording != b.recording ? NaturalLess(a.recording, b.recording) : a.frame_number < b.frame_number;
  });
  for (size_t i = 1; i < frames->size(); ++i) {
    const FrameRecord& a = (*frames)[i - 1];
    const FrameRecord& b = (*frames)[i];
    if (a.recording == b.recording && a.frame_number == b.frame_number) {
      Fail(source, 0,
           "frames " + a.image.string() + " and " + b.image.string() + " have the same recording '" + a.recording +
               "' and frame number " + std::to_string(a.frame_number));
    }
  }
}

// ---- 7-Scenes ----

// "sequence1" -> "seq-01" (the dataset's folder names).
std::string SequenceFolder(const std::string& token, const fs::path& file, int line) {
  const std::string prefix = "sequence";
  if (token.compare(0, prefix.size(), prefix) != 0 || token.size() == prefix.size() ||
      !std::all_of(token.begin() + prefix.size(), token.end(), [](unsigned char c) { return std::isdigit(c) != 0; })) {
    Fail(file, line, "expected 'sequenceN', found '" + token + "'");
  }
  const int number = std::stoi(token.substr(prefix.size()));
  char name[32];
  std::snprintf(name, sizeof(name), "seq-%02d", number);
  return name;
}

std::vector<std::string> SevenScenesSplit(const fs::path& split_file) {
  const std::vector<std::string> lines = ReadLines(split_file);
  std::vector<std::string> folders;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::vector<std::string> tokens = Tokens(lines[i]);
    if (tokens.empty()) continue;
    if (tokens.size() != 1) Fail(split_file, int(i + 1), "expected one 'sequenceN' per line");
    folders.push_back(SequenceFolder(tokens[0], split_file, int(i + 1)));
  }
  if (folders.empty()) Fail(split_file, 0, "names no sequence");
  return folders;
}

geometry::CameraPose ReadSevenScenesPose(const fs::path& file) {
  const std::vector<std::string> lines = ReadLines(file);
  Eigen::Matrix4d t;
  int row = 0;
  int last_row_line = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::vector<std::string> tokens = Tokens(lines[i]);
    if (tokens.empty()) continue;
    if (row == 4) Fail(file, int(i + 1), "more than 4 rows in a 4x4 pose matrix");
    if (tokens.size() != 4) {
      Fail(file, int(i + 1),
           "expected 4 numbers in row " + std::to_string(row + 1) + ", found " + std::to_string(tokens.size()));
    }
    for (int c = 0; c < 4; ++c) {
      t(row, c) = ParseNumber(tokens[c], file, int(i + 1),
                              "element (" + std::to_string(row + 1) + ", " + std::to_string(c + 1) + ")");
    }
    ++row;
    last_row_line = int(i + 1);
  }
  if (row != 4) Fail(file, 0, "expected 4 rows of a 4x4 pose matrix, found " + std::to_string(row));
  if ((t.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-6) {
    Fail(file, last_row_line, "last row of the pose matrix is not 0 0 0 1");
  }
  const Eigen::Vector3d singular = t.topLeftCorner<3, 3>().jacobiSvd().singularValues();
  if ((singular.array() - 1.0).abs().maxCoeff() > kRotationTolerance || t.topLeftCorner<3, 3>().determinant() < 0) {
    Fail(file, 0, "the 3x3 block of the pose matrix is not a rotation");
  }
  return geometry::PoseFromCameraToWorld(t);
}

std::vector<FrameRecord> LoadSevenScenesSequence(const fs::path& root, const std::string& folder,
                                                 const fs::path& named_in, const LoadOptions& options) {
  const fs::path dir = root / folder;
  if (!fs::is_directory(dir)) Fail(named_in, 0, "sequence folder " + dir.string() + " does not exist");
  const std::string pose_suffix = ".pose.txt";
  std::vector<FrameRecord> frames;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.size() <= pose_suffix.size() ||
        name.compare(name.size() - pose_suffix.size(), pose_suffix.size(), pose_suffix) != 0) {
      continue;
    }
    const std::string stem = name.substr(0, name.size() - pose_suffix.size());  // frame-000042
    FrameRecord frame;
    frame.recording = folder;
    frame.frame_number = FrameNumberFromName(entry.path());
    if (frame.frame_number < 0) Fail(entry.path(), 0, "no frame number in the file name");
    frame.pose = ReadSevenScenesPose(entry.path());
    frame.image = dir / (stem + ".color.png");
    if (!fs::exists(frame.image)) {
      const fs::path jpg = dir / (stem + ".color.jpg");
      if (fs::exists(jpg) || !options.require_images) frame.image = jpg;
    }
    if (options.require_images && !fs::is_regular_file(frame.image)) {
      Fail(entry.path(), 0,
           "no image beside it: neither " + (dir / (stem + ".color.png")).string() + " nor .color.jpg");
    }
    frames.push_back(std::move(frame));
  }
  if (frames.empty()) Fail(dir, 0, "no frame-*.pose.txt files");
  return frames;
}

std::vector<FrameRecord> LoadSevenScenes(const fs::path& root, Split split, const LoadOptions& options) {
  std::vector<std::string> folders;
  fs::path named_in = root;
  if (split == Split::kAll) {
    for (const fs::directory_entry& entry : fs::directory_iterator(root)) {
      const std::string name = entry.path().filename().string();
      if (entry.is_directory() && name.rfind("seq-", 0) == 0) folders.push_back(name);
    }
    if (folders.empty()) Fail(root, 0, "no seq-XX folders");
  } else {
    named_in = root / (split == Split::kTrain ? "TrainSplit.txt" : "TestSplit.txt");
    if (!fs::is_regular_file(named_in)) Fail(named_in, 0, "split file does not exist");
    folders = SevenScenesSplit(named_in);
  }
  std::vector<FrameRecord> frames;
  for (const std::string& folder : folders) {
    std::vector<FrameRecord> sequence = LoadSevenScenesSequence(root, folder, named_in, options);
    frames.insert(frames.end(), std::make_move_iterator(sequence.begin()), std::make_move_iterator(sequence.end()));
  }
  SortFrames(&frames, named_in);
  return frames;
}

// ---- Cambridge Landmarks ----

constexpr int kCambridgeHeaderLines = 3;

void LoadCambridgeFile(const fs::path& root, const fs::path& file, const LoadOptions& options,
                       std::vector<FrameRecord>* frames) {
  const std::vector<std::string> lines = ReadLines(file);
  if (lines.size() < size_t{kCambridgeHeaderLines}) Fail(file, 0, "shorter than its 3 header lines");
  for (size_t i = kCambridgeHeaderLines; i < lines.size(); ++i) {
    const int line = int(i + 1);
    const std::vector<std::string> tokens = Tokens(lines[i]);
    if (tokens.empty()) continue;
    if (tokens.size() != 8) {
      Fail(file, line,
           "expected 'seqN/frameNNNNN.png X Y Z W P Q R' (8 fields), found " + std::to_string(tokens.size()) +
               " fields");
    }
    const fs::path relative(tokens[0]);
    FrameRecord frame;
    frame.image = root / relative;
    frame.recording = relative.parent_path().generic_string();
    frame.frame_number = FrameNumberFromName(relative);
    if (frame.recording.empty() || frame.frame_number < 0) {
      Fail(file, line, "image '" + tokens[0] + "' is not of the form seqN/frameNNNNN.png");
    }
    const Eigen::Vector3d centre(ParseNumber(tokens[1], file, line, "X"), ParseNumber(tokens[2], file, line, "Y"),
                                 ParseNumber(tokens[3], file, line, "Z"));
    frame.pose = geometry::PoseFromCambridge(centre, ParseQuaternion(tokens, 4, file, line));
    CheckImage(frame, file, line, options);
    frames->push_back(std::move(frame));
  }
}

std::vector<FrameRecord> LoadCambridge(const fs::path& root, Split split, const LoadOptions& options) {
  std::vector<fs::path> files;
  if (split != Split::kTest) files.push_back(root / "dataset_train.txt");
  if (split != Split::kTrain) files.push_back(root / "dataset_test.txt");
  std::vector<FrameRecord> frames;
  for (const fs::path& file : files) LoadCambridgeFile(root, file, options, &frames);
  SortFrames(&frames, files.size() == 1 ? files[0] : root);
  return frames;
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

void LoadPoseListFile(const fs::path& root, const fs::path& file, const LoadOptions& options,
                      std::vector<FrameRecord>* frames) {
  const std::vector<std::string> lines = ReadLines(file);
  const size_t first_frame = frames->size();
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line = int(i + 1);
    const std::vector<std::string> tokens = Tokens(lines[i]);
    if (tokens.empty() || tokens[0][0] == '#') continue;
    if (tokens.size() != 8) {
      Fail(file, line,
           "expected 'image x y z qw qx qy qz' (8 fields), found " + std::to_string(tokens.size()) + " fields");
    }
    const fs::path relative(tokens[0]);
    FrameRecord frame;
    frame.image = relative.is_absolute() ? relative : root / relative;
    frame.recording = relative.parent_path().generic_string();
    frame.frame_number = FrameNumberFromName(relative);
    if (frame.frame_number < 0) frame.frame_number = int64_t(frames->size() - first_frame);
    frame.pose.position =
        Eigen::Vector3d(ParseNumber(tokens[1], file, line, "x"), ParseNumber(tokens[2], file, line, "y"),
                        ParseNumber(tokens[3], file, line, "z"));
    frame.pose.orientation = geometry::CanonicalQuaternion(ParseQuaternion(tokens, 4, file, line));
    CheckImage(frame, file, line, options);
    frames->push_back(std::move(frame));
  }
}

std::vector<FrameRecord> LoadPoseList(const fs::path& root, Split split, const LoadOptions& options) {
  std::vector<fs::path> files = {PoseListFile(root, split)};
  if (split == Split::kAll && !fs::exists(files[0])) {
    files = {PoseListFile(root, Split::kTrain), PoseListFile(root, Split::kTest)};
  }
  std::vector<FrameRecord> frames;
  for (const fs::path& file : files) {
    if (!fs::is_regular_file(file)) Fail(file, 0, "pose list does not exist");
    LoadPoseListFile(root, file, options, &frames);
  }
  SortFrames(&frames, files.size() == 1 ? files[0] : root);
  return frames;
}

}  // namespace

DatasetFormat DetectFormat(const fs::path& root) {
  if (!fs::is_directory(root)) Fail(root, 0, "dataset folder does not exist");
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
  switch (dataset.format) {
    case DatasetFormat::kSevenScenes:
      dataset.frames = LoadSevenScenes(root, split, options);
      break;
    case DatasetFormat::kCambridge:
      dataset.frames = LoadCambridge(root, split, options);
      break;
    case DatasetFormat::kPoseList:
      dataset.frames = LoadPoseList(root, split, options);
      break;
    case DatasetFormat::kAuto:
      break;
  }
  if (dataset.frames.empty()) Fail(root, 0, "the " + ToString(split) + " split holds no frames");
  return dataset;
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
    while (end < frames.size() && frames[end].recording == frames[begin].recording) ++end;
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
