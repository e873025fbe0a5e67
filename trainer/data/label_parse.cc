#include "trainer/data/label_parse.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "trainer/data/text_file.h"

namespace kestrel::data {
namespace fs = std::filesystem;

std::string Where(const fs::path& file, int line) {
  return line > 0 ? file.string() + ":" + std::to_string(line) : file.string();
}

std::string Located(const fs::path& file, int line, const std::string& what) { return Where(file, line) + ": " + what; }

void Fail(const fs::path& file, int line, const std::string& what) {
  throw std::runtime_error(Located(file, line, what));
}

void FailItem(BadItemKind kind, const fs::path& file, int line, const std::string& what) {
  throw BadItemError(kind, Located(file, line, what));
}

namespace {

// A quaternion in a label file further than this from unit length is taken as corrupt rather
// than silently normalised (the real files carry 6 or more digits: |q| - 1 ~ 1e-6).
constexpr double kQuaternionNormTolerance = 1e-3;
// 7-Scenes rotation blocks: singular values this close to 1 (7-digit numbers: ~1e-7).
constexpr double kRotationTolerance = 1e-3;

// A finite decimal number, the whole token (accepts "7.0352107e-001").
double ParseNumber(const std::string& token, const fs::path& file, int line, const std::string& field) {
  errno = 0;
  char* end = nullptr;
  const double value = std::strtod(token.c_str(), &end);
  if (end == token.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(value)) {
    FailItem(BadItemKind::kBadLabel, file, line, field + ": '" + token + "' is not a finite number");
  }
  return value;
}

// A camera centre the model's position output can hold (kMaxPositionCoordinate).
Eigen::Vector3d PlausiblePosition(const Eigen::Vector3d& position, const fs::path& file, int line) {
  for (int axis = 0; axis < 3; ++axis) {
    if (std::abs(position[axis]) > kMaxPositionCoordinate) {
      std::ostringstream what;
      what << "position "
           << "xyz"[axis] << " = " << position[axis] << " m lies outside +-" << kMaxPositionCoordinate
           << " m, the range the model's Q15.16 position output holds (about +-32768 m): recentre the coordinates "
              "(subtract a local origin near the scene)";
      FailItem(BadItemKind::kBadLabel, file, line, what.str());
    }
  }
  return position;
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
    FailItem(BadItemKind::kBadLabel, file, line, what.str());
  }
  return q;
}

// "sequence1" -> "seq-01" (the dataset's folder names).
std::string SequenceFolder(const std::string& token, const fs::path& file, int line) {
  const std::string prefix = "sequence";
  if (token.compare(0, prefix.size(), prefix) != 0 || token.size() == prefix.size() ||
      !std::all_of(token.begin() + prefix.size(), token.end(), [](unsigned char c) { return std::isdigit(c) != 0; })) {
    Fail(file, line, "expected 'sequenceN', found '" + token + "'");
  }
  // More digits than an int holds would make std::stoi throw std::out_of_range, which is no
  // error of a file.
  const std::string digits = token.substr(prefix.size());
  const size_t first = std::min(digits.find_first_not_of('0'), digits.size() - 1);
  if (digits.size() - first > 9) {
    Fail(file, line, "expected 'sequenceN' with N below 10^9, found '" + token + "'");
  }
  const int number = std::stoi(digits.substr(first));
  char name[32];
  std::snprintf(name, sizeof(name), "seq-%02d", number);
  return name;
}

constexpr int kCambridgeHeaderLines = 3;

}  // namespace

std::vector<std::string> ParseSevenScenesSplit(std::string_view text, const fs::path& file) {
  const std::vector<std::string> lines = SplitLines(text);
  std::vector<std::string> folders;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::vector<std::string> tokens = Tokens(lines[i]);
    if (tokens.empty()) continue;
    if (tokens.size() != 1) Fail(file, int(i + 1), "expected one 'sequenceN' per line");
    folders.push_back(SequenceFolder(tokens[0], file, int(i + 1)));
  }
  if (folders.empty()) Fail(file, 0, "names no sequence");
  return folders;
}

geometry::CameraPose ParseSevenScenesPose(std::string_view text, const fs::path& file) {
  const auto bad = [&file](int line, const std::string& what) { FailItem(BadItemKind::kBadLabel, file, line, what); };
  const std::vector<std::string> lines = SplitLines(text);
  Eigen::Matrix4d t;
  int row = 0;
  int last_row_line = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    const std::vector<std::string> tokens = Tokens(lines[i]);
    if (tokens.empty()) continue;
    if (row == 4) bad(int(i + 1), "more than 4 rows in a 4x4 pose matrix");
    if (tokens.size() != 4) {
      bad(int(i + 1),
          "expected 4 numbers in row " + std::to_string(row + 1) + ", found " + std::to_string(tokens.size()));
    }
    for (int c = 0; c < 4; ++c) {
      t(row, c) = ParseNumber(tokens[c], file, int(i + 1),
                              "element (" + std::to_string(row + 1) + ", " + std::to_string(c + 1) + ")");
    }
    ++row;
    last_row_line = int(i + 1);
  }
  if (row != 4) bad(0, "expected 4 rows of a 4x4 pose matrix, found " + std::to_string(row));
  if ((t.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-6) {
    bad(last_row_line, "last row of the pose matrix is not 0 0 0 1");
  }
  const Eigen::Vector3d singular = t.topLeftCorner<3, 3>().jacobiSvd().singularValues();
  if ((singular.array() - 1.0).abs().maxCoeff() > kRotationTolerance || t.topLeftCorner<3, 3>().determinant() < 0) {
    bad(0, "the 3x3 block of the pose matrix is not a rotation");
  }
  PlausiblePosition(t.topRightCorner<3, 1>(), file, 0);
  return geometry::PoseFromCameraToWorld(t);
}

void ParseCambridgeLabels(std::string_view text, const fs::path& root, const fs::path& file, ParsedLabels* out) {
  const std::vector<std::string> lines = SplitLines(text);
  if (lines.size() < size_t{kCambridgeHeaderLines}) Fail(file, 0, "shorter than its 3 header lines");
  for (size_t i = kCambridgeHeaderLines; i < lines.size(); ++i) {
    const int line = int(i + 1);
    const std::vector<std::string> tokens = Tokens(lines[i]);
    if (tokens.empty()) continue;
    const fs::path relative(tokens[0]);
    LabelledFrame labelled{FrameRecord{}, file, line};
    FrameRecord& frame = labelled.frame;
    frame.image = root / relative;
    frame.recording = relative.parent_path().generic_string();
    frame.frame_number = FrameNumberFromName(relative);
    try {
      if (tokens.size() != 8) {
        FailItem(BadItemKind::kBadLabel, file, line,
                 "expected 'seqN/frameNNNNN.png X Y Z W P Q R' (8 fields), found " + std::to_string(tokens.size()) +
                     " fields");
      }
      if (frame.recording.empty() || frame.frame_number < 0) {
        FailItem(BadItemKind::kBadLabel, file, line,
                 "image '" + tokens[0] + "' is not of the form seqN/frameNNNNN.png");
      }
      const Eigen::Vector3d centre = PlausiblePosition(
          Eigen::Vector3d(ParseNumber(tokens[1], file, line, "X"), ParseNumber(tokens[2], file, line, "Y"),
                          ParseNumber(tokens[3], file, line, "Z")),
          file, line);
      frame.pose = geometry::PoseFromCambridge(centre, ParseQuaternion(tokens, 4, file, line));
      out->frames.push_back(std::move(labelled));
    } catch (const BadItemError& error) {
      out->bad.push_back(error.item(frame.recording, frame.frame_number));
    }
  }
}

void ParsePoseList(std::string_view text, const fs::path& root, const fs::path& file, bool require_images,
                   ParsedLabels* out) {
  const std::vector<std::string> lines = SplitLines(text);
  int64_t frames_in_file = 0;  // the frame number of a name without digits: its place in the file
  for (size_t i = 0; i < lines.size(); ++i) {
    const int line = int(i + 1);
    const std::vector<std::string> tokens = Tokens(lines[i]);
    if (tokens.empty() || tokens[0][0] == '#') continue;
    const fs::path relative(tokens[0]);
    LabelledFrame labelled{FrameRecord{}, file, line};
    FrameRecord& frame = labelled.frame;
    frame.image = relative.is_absolute() ? relative : root / relative;
    frame.recording = relative.parent_path().generic_string();
    frame.frame_number = FrameNumberFromName(relative);
    if (frame.frame_number < 0) frame.frame_number = frames_in_file;
    ++frames_in_file;
    try {
      if (tokens.size() != 8 && tokens.size() != 9) {
        FailItem(BadItemKind::kBadLabel, file, line,
                 "expected 'image x y z qw qx qy qz [depth]' (8 or 9 fields), found " + std::to_string(tokens.size()) +
                     " fields");
      }
      if (tokens.size() == 9) {
        const fs::path depth(tokens[8]);
        frame.depth = depth.is_absolute() ? depth : root / depth;
        if (require_images && !fs::is_regular_file(frame.depth)) {
          FailItem(BadItemKind::kMissingImage, file, line, "depth image " + frame.depth.string() + " does not exist");
        }
      }
      frame.pose.position = PlausiblePosition(
          Eigen::Vector3d(ParseNumber(tokens[1], file, line, "x"), ParseNumber(tokens[2], file, line, "y"),
                          ParseNumber(tokens[3], file, line, "z")),
          file, line);
      frame.pose.orientation = geometry::CanonicalQuaternion(ParseQuaternion(tokens, 4, file, line));
      out->frames.push_back(std::move(labelled));
    } catch (const BadItemError& error) {
      out->bad.push_back(error.item(frame.recording, frame.frame_number));
    }
  }
}

int64_t FrameNumberFromName(const fs::path& image) {
  const std::string stem = image.stem().string();
  size_t end = stem.size();
  while (end > 0 && std::isdigit(static_cast<unsigned char>(stem[end - 1])) == 0) --end;
  size_t begin = end;
  while (begin > 0 && std::isdigit(static_cast<unsigned char>(stem[begin - 1])) != 0) --begin;
  if (begin == end || end - begin > 18) return -1;
  return std::stoll(stem.substr(begin, end - begin));
}

}  // namespace kestrel::data
