#include "trainer/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>

#include <Eigen/Eigenvalues>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "trainer/data/image_file.h"
#include "trainer/util/atomic_file.h"
#include "trainer/util/progress.h"

namespace kestrel::eval {
namespace {

double Median(std::vector<double> values) {
  const size_t n = values.size();
  std::nth_element(values.begin(), values.begin() + n / 2, values.end());
  const double upper = values[n / 2];
  if (n % 2 == 1) return upper;
  return 0.5 * (upper + *std::max_element(values.begin(), values.begin() + n / 2));
}

double Mean(const std::vector<double>& values) {
  double sum = 0;
  for (double v : values) sum += v;
  return sum / double(values.size());
}

// The gray thumbnail of an image, shifted to zero mean.
Eigen::VectorXd Thumbnail(const std::filesystem::path& image, const ThumbnailOptions& options) {
  // Through image_file.h as every decode of a user's image: its size bounded, a JPEG checked.
  const cv::Mat gray = data::ReadImageFile(image, cv::IMREAD_GRAYSCALE);
  cv::Mat small;
  cv::resize(gray, small, cv::Size(options.width, options.height), 0, 0, cv::INTER_AREA);
  Eigen::VectorXd values(options.width * options.height);
  for (int y = 0; y < options.height; ++y) {
    for (int x = 0; x < options.width; ++x) values[y * options.width + x] = small.at<uint8_t>(y, x);
  }
  return values.array() - values.mean();
}

std::vector<Eigen::VectorXd> Thumbnails(const data::Dataset& dataset, const ThumbnailOptions& options,
                                        const std::string& label) {
  util::Progress progress(label, int64_t(dataset.frames.size()), "img");
  std::vector<Eigen::VectorXd> thumbnails;
  thumbnails.reserve(dataset.frames.size());
  for (const data::FrameRecord& frame : dataset.frames) {
    thumbnails.push_back(Thumbnail(frame.image, options));
    progress.Update(int64_t(thumbnails.size()));
  }
  progress.Finish();
  return thumbnails;
}

// Markley et al.'s average: the eigenvector of sum q q^T with the largest eigenvalue, which
// ignores the sign of each q; w >= 0.
Eigen::Quaterniond MeanRotation(const std::vector<Eigen::Quaterniond>& rotations) {
  Eigen::Matrix4d scatter = Eigen::Matrix4d::Zero();
  for (const Eigen::Quaterniond& rotation : rotations) {
    const Eigen::Vector4d q = rotation.normalized().coeffs();
    scatter += q * q.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(scatter);
  Eigen::Quaterniond q;
  q.coeffs() = solver.eigenvectors().col(3);  // eigenvalues ascend
  return geometry::CanonicalQuaternion(q);
}

// A CSV field: quoted when it holds a comma, quote or line break.
std::string CsvField(const std::string& text) {
  if (text.find_first_of(",\"\r\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char c : text) {
    quoted += c;
    if (c == '"') quoted += '"';
  }
  return quoted + "\"";
}

void AppendPose(const geometry::CameraPose& pose, std::string* row) {
  char text[256];
  const Eigen::Quaterniond& q = pose.orientation;
  std::snprintf(text, sizeof(text), ",%.9g,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g", pose.position.x(), pose.position.y(),
                pose.position.z(), q.w(), q.x(), q.y(), q.z());
  *row += text;
}

}  // namespace

FrameError ComputeFrameError(const geometry::CameraPose& truth, const geometry::CameraPose& predicted) {
  return FrameError{geometry::PositionError(truth, predicted),
                    geometry::OrientationErrorDeg(truth.orientation, predicted.orientation)};
}

std::vector<FrameError> ComputeFrameErrors(const std::vector<geometry::CameraPose>& truth,
                                           const std::vector<geometry::CameraPose>& predicted) {
  if (truth.size() != predicted.size()) {
    throw std::invalid_argument("errors: " + std::to_string(truth.size()) + " true poses but " +
                                std::to_string(predicted.size()) + " predictions");
  }
  std::vector<FrameError> errors;
  errors.reserve(truth.size());
  for (size_t i = 0; i < truth.size(); ++i) errors.push_back(ComputeFrameError(truth[i], predicted[i]));
  return errors;
}

double SelectionScore(const ErrorSummary& errors, const ErrorSummary& reference) {
  constexpr double kFloor = 1e-9;
  return errors.median_position_m / std::max(reference.median_position_m, kFloor) +
         errors.median_orientation_deg / std::max(reference.median_orientation_deg, kFloor);
}

double SelectionScoreStandardError(const std::vector<FrameError>& errors, const ErrorSummary& reference,
                                   int resamples) {
  if (errors.size() < 2 || resamples < 2) return 0;
  std::mt19937_64 random(1);
  std::uniform_int_distribution<size_t> pick(0, errors.size() - 1);
  std::vector<FrameError> sample(errors.size());
  double sum = 0, sum_squares = 0;
  for (int r = 0; r < resamples; ++r) {
    for (FrameError& e : sample) e = errors[pick(random)];
    const double score = SelectionScore(Summarize(sample), reference);
    sum += score;
    sum_squares += score * score;
  }
  const double mean = sum / resamples;
  return std::sqrt(std::max(0.0, (sum_squares - resamples * mean * mean) / (resamples - 1)));
}

ErrorSummary Summarize(const std::vector<FrameError>& errors) {
  if (errors.empty()) throw std::invalid_argument("errors: no frames to summarise");
  std::vector<double> position;
  std::vector<double> orientation;
  ErrorSummary summary;
  summary.frames = int64_t(errors.size());
  int64_t within[3] = {0, 0, 0};
  for (const FrameError& e : errors) {
    position.push_back(e.position_m);
    orientation.push_back(e.orientation_deg);
    within[0] += e.position_m <= 0.25 && e.orientation_deg <= 2;
    within[1] += e.position_m <= 0.5 && e.orientation_deg <= 5;
    within[2] += e.position_m <= 5 && e.orientation_deg <= 10;
  }
  summary.median_position_m = Median(position);
  summary.median_orientation_deg = Median(orientation);
  summary.mean_position_m = Mean(position);
  summary.mean_orientation_deg = Mean(orientation);
  summary.within_025m_2deg = double(within[0]) / double(errors.size());
  summary.within_05m_5deg = double(within[1]) / double(errors.size());
  summary.within_5m_10deg = double(within[2]) / double(errors.size());
  return summary;
}

nlohmann::json ToJson(const ErrorSummary& summary) {
  return nlohmann::json{{"frames", summary.frames},
                        {"median_position_m", summary.median_position_m},
                        {"median_orientation_deg", summary.median_orientation_deg},
                        {"mean_position_m", summary.mean_position_m},
                        {"mean_orientation_deg", summary.mean_orientation_deg},
                        {"within_025m_2deg", summary.within_025m_2deg},
                        {"within_05m_5deg", summary.within_05m_5deg},
                        {"within_5m_10deg", summary.within_5m_10deg}};
}

std::vector<geometry::CameraPose> Poses(const data::Dataset& dataset) {
  std::vector<geometry::CameraPose> poses;
  poses.reserve(dataset.frames.size());
  for (const data::FrameRecord& frame : dataset.frames) poses.push_back(frame.pose);
  return poses;
}

geometry::CameraPose MeanPose(const std::vector<geometry::CameraPose>& poses) {
  if (poses.empty()) throw std::invalid_argument("mean pose: no poses");
  geometry::CameraPose mean;
  mean.position.setZero();
  std::vector<Eigen::Quaterniond> orientations;
  orientations.reserve(poses.size());
  for (const geometry::CameraPose& pose : poses) {
    mean.position += pose.position;
    orientations.push_back(pose.orientation);
  }
  mean.position /= double(poses.size());
  mean.orientation = MeanRotation(orientations);
  return mean;
}

std::vector<geometry::CameraPose> MeanPoseBaseline(const data::Dataset& train, const data::Dataset& test) {
  return std::vector<geometry::CameraPose>(test.frames.size(), MeanPose(Poses(train)));
}

std::vector<geometry::CameraPose> NearestThumbnailBaseline(const data::Dataset& train, const data::Dataset& test,
                                                           const ThumbnailOptions& options) {
  if (options.width < 1 || options.height < 1) throw std::invalid_argument("thumbnail size must be at least 1x1");
  if (train.frames.empty()) throw std::invalid_argument("nearest thumbnail: no training frames");
  const std::vector<Eigen::VectorXd> train_thumbnails = Thumbnails(train, options, "thumbnails (train)");
  const std::vector<Eigen::VectorXd> test_thumbnails = Thumbnails(test, options, "thumbnails (test)");
  std::vector<geometry::CameraPose> predicted;
  predicted.reserve(test.frames.size());
  for (const Eigen::VectorXd& query : test_thumbnails) {
    size_t best = 0;
    double best_distance = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < train_thumbnails.size(); ++i) {
      const double distance = (train_thumbnails[i] - query).squaredNorm();
      if (distance < best_distance) {
        best_distance = distance;
        best = i;
      }
    }
    predicted.push_back(train.frames[best].pose);
  }
  return predicted;
}

std::vector<FrameError> NearestTrainingPoseBound(const data::Dataset& train, const data::Dataset& test) {
  if (train.frames.empty()) throw std::invalid_argument("nearest training pose: no training frames");
  std::vector<FrameError> bound;
  bound.reserve(test.frames.size());
  for (const data::FrameRecord& query : test.frames) {
    FrameError best{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity()};
    for (const data::FrameRecord& frame : train.frames) {
      const FrameError e = ComputeFrameError(query.pose, frame.pose);
      best.position_m = std::min(best.position_m, e.position_m);
      best.orientation_deg = std::min(best.orientation_deg, e.orientation_deg);
    }
    bound.push_back(best);
  }
  return bound;
}

Baselines ComputeBaselines(const data::Dataset& train, const data::Dataset& test) {
  const std::vector<geometry::CameraPose> truth = Poses(test);
  return Baselines{Summarize(ComputeFrameErrors(truth, MeanPoseBaseline(train, test))),
                   Summarize(ComputeFrameErrors(truth, NearestThumbnailBaseline(train, test))),
                   Summarize(NearestTrainingPoseBound(train, test))};
}

nlohmann::json ToJson(const Baselines& baselines) {
  return nlohmann::json{{"mean_pose", ToJson(baselines.mean_pose)},
                        {"nearest_thumbnail", ToJson(baselines.nearest_thumbnail)},
                        {"nearest_pose_bound", ToJson(baselines.nearest_pose_bound)}};
}

SharedOffset ComputeSharedOffset(const std::vector<geometry::CameraPose>& truth,
                                 const std::vector<geometry::CameraPose>& predicted) {
  if (truth.size() != predicted.size() || truth.empty()) {
    throw std::invalid_argument("shared offset: " + std::to_string(truth.size()) + " true poses and " +
                                std::to_string(predicted.size()) + " predictions");
  }
  SharedOffset offset;
  std::vector<Eigen::Quaterniond> turns;
  turns.reserve(truth.size());
  for (size_t i = 0; i < truth.size(); ++i) {
    offset.position_m += predicted[i].position - truth[i].position;
    turns.push_back(truth[i].orientation.normalized().conjugate() * predicted[i].orientation.normalized());
  }
  offset.position_m /= double(truth.size());
  offset.orientation = MeanRotation(turns);
  std::vector<geometry::CameraPose> corrected = predicted;
  for (geometry::CameraPose& pose : corrected) {
    pose.position -= offset.position_m;
    pose.orientation = pose.orientation.normalized() * offset.orientation.conjugate();
  }
  offset.without = Summarize(ComputeFrameErrors(truth, corrected));
  return offset;
}

nlohmann::json ToJson(const SharedOffset& offset) {
  const Eigen::AngleAxisd turn(offset.orientation);
  const Eigen::Vector3d axis = turn.angle() > 0 ? turn.axis() : Eigen::Vector3d::Zero();
  return nlohmann::json{
      {"position_m", {offset.position_m.x(), offset.position_m.y(), offset.position_m.z()}},
      {"orientation_deg", geometry::OrientationErrorDeg(offset.orientation, Eigen::Quaterniond::Identity())},
      {"orientation_axis_camera", {axis.x(), axis.y(), axis.z()}},
      {"median_position_without_m", offset.without.median_position_m},
      {"median_orientation_without_deg", offset.without.median_orientation_deg}};
}

void WriteFrameCsv(const std::filesystem::path& path, const data::Dataset& dataset,
                   const std::vector<geometry::CameraPose>& predicted) {
  const std::vector<FrameError> errors = ComputeFrameErrors(Poses(dataset), predicted);
  std::string text =
      "recording,frame_number,image,true_x,true_y,true_z,true_qw,true_qx,true_qy,true_qz,"
      "pred_x,pred_y,pred_z,pred_qw,pred_qx,pred_qy,pred_qz,position_error_m,orientation_error_deg\n";
  for (size_t i = 0; i < dataset.frames.size(); ++i) {
    const data::FrameRecord& frame = dataset.frames[i];
    std::string row =
        CsvField(frame.recording) + "," + std::to_string(frame.frame_number) + "," + CsvField(frame.image.string());
    AppendPose(frame.pose, &row);
    AppendPose(predicted[i], &row);
    char cells[64];
    std::snprintf(cells, sizeof(cells), ",%.9g,%.9g\n", errors[i].position_m, errors[i].orientation_deg);
    text += row + cells;
  }
  util::WriteFileAtomically(path, text);
}

}  // namespace kestrel::eval
