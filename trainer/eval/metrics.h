// Pose errors and their summary (docs/architecture.md, "Errors"), the two learning-free baselines, and the
// per-frame CSV of an evaluation.
#ifndef KESTREL_TRAINER_EVAL_METRICS_H_
#define KESTREL_TRAINER_EVAL_METRICS_H_

#include <cstdint>
#include <filesystem>
#include <vector>

#include <nlohmann/json.hpp>

#include "trainer/data/dataset.h"
#include "trainer/geometry/pose.h"

namespace kestrel::eval {

struct FrameError {
  double position_m = 0;
  double orientation_deg = 0;
};

// Median (mean of the two middle values for an even count), mean, and the share of frames
// (0..1) within both thresholds of each pair.
struct ErrorSummary {
  int64_t frames = 0;
  double median_position_m = 0;
  double median_orientation_deg = 0;
  double mean_position_m = 0;
  double mean_orientation_deg = 0;
  double within_025m_2deg = 0;
  double within_05m_5deg = 0;
  double within_5m_10deg = 0;
};

FrameError ComputeFrameError(const geometry::CameraPose& truth, const geometry::CameraPose& predicted);
// Throws std::invalid_argument when the sizes differ.
std::vector<FrameError> ComputeFrameErrors(const std::vector<geometry::CameraPose>& truth,
                                           const std::vector<geometry::CameraPose>& predicted);
// Throws std::invalid_argument for no frames.
ErrorSummary Summarize(const std::vector<FrameError>& errors);
// Keys: frames, median_position_m, median_orientation_deg, mean_position_m,
// mean_orientation_deg, within_025m_2deg, within_05m_5deg, within_5m_10deg.
nlohmann::json ToJson(const ErrorSummary& summary);

std::vector<geometry::CameraPose> Poses(const data::Dataset& dataset);

// The mean of the poses: mean centre, and the quaternion average of Markley et al. (the
// eigenvector of sum q q^T with the largest eigenvalue), which ignores the sign of each q.
geometry::CameraPose MeanPose(const std::vector<geometry::CameraPose>& poses);

// Baseline 1: every test frame gets the mean training pose.
std::vector<geometry::CameraPose> MeanPoseBaseline(const data::Dataset& train, const data::Dataset& test);

// Baseline 2: every test frame gets the pose of the training frame whose thumbnail (gray,
// resized to width x height with area averaging, each thumbnail shifted to zero mean) is
// nearest in L2. Reads every image once.
struct ThumbnailOptions {
  int width = 16;
  int height = 12;
};
std::vector<geometry::CameraPose> NearestThumbnailBaseline(const data::Dataset& train, const data::Dataset& test,
                                                           const ThumbnailOptions& options = {});

// A bound, not a baseline: for each test frame, the smallest position error and (on its own)
// the smallest orientation error of any training pose, chosen with the test frame's label. No
// method that answers with a training frame's pose (a retrieval, or a regressor that places new
// views near old ones) can have lower errors; beating it takes poses between or beyond the
// training poses. Throws std::invalid_argument for no training frames.
std::vector<FrameError> NearestTrainingPoseBound(const data::Dataset& train, const data::Dataset& test);

// The two baselines and the bound on the same test frames, each summarised.
struct Baselines {
  ErrorSummary mean_pose;
  ErrorSummary nearest_thumbnail;
  ErrorSummary nearest_pose_bound;
};
// Reads every image of both datasets once (the thumbnails).
Baselines ComputeBaselines(const data::Dataset& train, const data::Dataset& test);
// Keys: mean_pose, nearest_thumbnail, nearest_pose_bound (each ToJson(ErrorSummary)).
nlohmann::json ToJson(const Baselines& baselines);

// How much of an evaluation's error is one offset shared by every frame: the mean of predicted
// minus true centre (world axes), and the mean turn from the true to the predicted orientation in
// the camera's axes (q_true^-1 q_pred, averaged as MeanPose averages), with the median errors left
// once both are taken out. A network that answers a new recording with the poses of the training
// frames that looked alike (Sattler et al. 2019) shows offsets close to its median errors.
struct SharedOffset {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();  // predicted ~ true * orientation
  ErrorSummary without;                                             // the errors with both removed
};
// Throws std::invalid_argument when the sizes differ or there are no frames.
SharedOffset ComputeSharedOffset(const std::vector<geometry::CameraPose>& truth,
                                 const std::vector<geometry::CameraPose>& predicted);
// Keys: position_m [x, y, z], orientation_deg, orientation_axis_camera [x, y, z] (zeros for no
// turn), median_position_without_m, median_orientation_without_deg.
nlohmann::json ToJson(const SharedOffset& offset);

// How checkpoints are ranked on a validation split (lower is better): the median position error
// over the reference's plus the median orientation error over the reference's, the reference
// being the mean-pose baseline on the same frames. Each quantity counts by how much of the
// no-learning error is left, so neither unit (metres, degrees) nor the scene's size weighs in.
// A reference median below 1e-9 counts as 1e-9.
double SelectionScore(const ErrorSummary& errors, const ErrorSummary& reference);

// The standard error of SelectionScore over these frames: the standard deviation of the score
// over `resamples` bootstrap resamples of the frames (drawn with replacement, from a fixed seed,
// so the same errors give the same figure). Frames next to each other in a recording are not
// independent, so this is a lower bound on how much the score of another sample of frames like
// these could differ. 0 for fewer than two frames.
double SelectionScoreStandardError(const std::vector<FrameError>& errors, const ErrorSummary& reference,
                                   int resamples = 200);

// One row per frame: recording, frame_number, image, true and predicted centre and q_wc
// (w, x, y, z), position_error_m, orientation_error_deg. Throws when sizes differ or the file
// cannot be written.
void WriteFrameCsv(const std::filesystem::path& path, const data::Dataset& dataset,
                   const std::vector<geometry::CameraPose>& predicted);

}  // namespace kestrel::eval

#endif  // KESTREL_TRAINER_EVAL_METRICS_H_
