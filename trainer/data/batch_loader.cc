#include "trainer/data/batch_loader.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <exception>
#include <map>
#include <mutex>
#include <stdexcept>
#include <system_error>
#include <thread>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "trainer/data/bgr_frame.h"
#include "trainer/data/image_file.h"
#include "trainer/data/view_synthesis.h"

namespace kestrel::data {
namespace {

// SplitMix64: a portable generator, so plans are the same with every standard library (the
// distributions of <random> are implementation defined).
class Random {
 public:
  explicit Random(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  double Uniform01() { return double(Next() >> 11) * 0x1.0p-53; }  // [0, 1)
  uint64_t Below(uint64_t n) { return uint64_t((static_cast<unsigned __int128>(Next()) * n) >> 64); }

 private:
  uint64_t state_;
};

// Independent streams: the seed of (seed, epoch, item, purpose).
uint64_t StreamSeed(uint64_t seed, int64_t epoch, uint64_t item, uint64_t purpose) {
  Random mix(seed);
  uint64_t s = mix.Next() ^ uint64_t(epoch);
  s = Random(s).Next() ^ item;
  s = Random(s).Next() ^ purpose;
  return Random(s).Next();
}

enum Purpose : uint64_t { kShuffle = 1, kAngle = 2, kCrop = 3, kPan = 4, kTilt = 5, kView = 6, kViewCrop = 7 };

struct Sample {
  size_t window = 0;
  double rotation_deg = 0;  // roll
  double pan_deg = 0;
  double tilt_deg = 0;
  double crop_u = 0.5;  // where the crop window sits, as a fraction of the free range (x, y)
  double crop_v = 0.5;
  int view = -1;  // a synthesized view: the camera turned by view_angles_deg and moved by view_move
  Eigen::Vector3d view_angles_deg = Eigen::Vector3d::Zero();  // pan, tilt, roll
  Eigen::Vector3d view_move = Eigen::Vector3d::Zero();        // metres, camera axes
};

// U(-range, range).
double Symmetric(Random* random, double range) { return (2 * random->Uniform01() - 1) * range; }

// The median depth (metres) of the central half of a depth image in each axis; 0 when none of
// those pixels has depth.
double CentreDepth(const cv::Mat& depth_m) {
  const cv::Mat centre = depth_m(cv::Rect(depth_m.cols / 4, depth_m.rows / 4, depth_m.cols / 2, depth_m.rows / 2));
  std::vector<float> depths;
  for (int y = 0; y < centre.rows; ++y) {
    for (int x = 0; x < centre.cols; ++x) {
      if (centre.at<float>(y, x) > 0) depths.push_back(centre.at<float>(y, x));
    }
  }
  if (depths.empty()) return 0;
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  return depths[depths.size() / 2];
}

// The camera's new pose for a sample (the frame's own when the sample is the frame as is). A
// moved camera with fixation_depth > 0 first turns (the least turn) so that its optical axis
// passes through the point at that depth on the old one.
geometry::CameraPose SamplePose(const geometry::CameraPose& pose, const Sample& sample, double fixation_depth) {
  constexpr double kRad = M_PI / 180.0;
  if (sample.view >= 0) {
    const Eigen::Vector3d a = sample.view_angles_deg * kRad;
    Eigen::Matrix3d turn = geometry::CameraRotation(a[0], a[1], a[2]);
    if (fixation_depth > 0) {
      const Eigen::Vector3d to_point = Eigen::Vector3d(0, 0, fixation_depth) - sample.view_move;
      turn = Eigen::Quaterniond::FromTwoVectors(Eigen::Vector3d::UnitZ(), to_point).toRotationMatrix() * turn;
    }
    return geometry::MoveCamera(pose, turn, sample.view_move);
  }
  if (sample.pan_deg != 0 || sample.tilt_deg != 0) {
    return geometry::MoveCamera(
        pose, geometry::CameraRotation(sample.pan_deg * kRad, sample.tilt_deg * kRad, sample.rotation_deg * kRad));
  }
  return sample.rotation_deg == 0 ? pose : geometry::RollCamera(pose, sample.rotation_deg * kRad);
}

struct Plan {
  int64_t epoch = 0;
  std::vector<Sample> samples;
};

struct Slot {
  Batch batch;
  std::exception_ptr error;
};

}  // namespace

class BatchLoader::Impl {
 public:
  Impl(const Dataset& dataset, std::vector<Window> windows, LoaderOptions options)
      : dataset_(dataset), windows_(std::move(windows)), options_(std::move(options)) {
    if (options_.batch_size < 1) throw std::invalid_argument("loader: batch_size must be at least 1");
    if (options_.workers < 0) throw std::invalid_argument("loader: workers must be >= 0");
    if (options_.queue_capacity < 1) throw std::invalid_argument("loader: queue_capacity must be at least 1");
    if (options_.shards < 1 || options_.shard < 0 || options_.shard >= options_.shards) {
      throw std::invalid_argument("loader: shard " + std::to_string(options_.shard) + " of " +
                                  std::to_string(options_.shards) + " does not exist");
    }
    for (const auto& [name, value] :
         {std::pair<const char*, double>{"augment_rotation_deg", options_.augment_rotation_deg},
          {"augment_pan_deg", options_.augment_pan_deg},
          {"augment_tilt_deg", options_.augment_tilt_deg},
          {"view_rotation_deg", options_.view_rotation_deg}}) {
      if (!(value >= 0 && value <= 180)) {
        throw std::invalid_argument(std::string("loader: ") + name + " must lie in [0, 180], not " +
                                    std::to_string(value));
      }
    }
    if (!(options_.view_translation_m >= 0 && std::isfinite(options_.view_translation_m))) {
      throw std::invalid_argument("loader: view_translation_m must be finite and >= 0");
    }
    if (options_.augment_views < 0) throw std::invalid_argument("loader: augment_views must be >= 0");
    if (windows_.empty()) throw std::invalid_argument("loader: no windows");
    length_ = windows_[0].length;
    for (size_t i = 0; i < windows_.size(); ++i) {
      const Window& w = windows_[i];
      if (w.length != length_ || w.length < 1 || w.first + size_t(w.length) > dataset_.frames.size()) {
        throw std::invalid_argument("loader: window " + std::to_string(i) + " (first " + std::to_string(w.first) +
                                    ", length " + std::to_string(w.length) + ") does not fit the " +
                                    std::to_string(dataset_.frames.size()) + " frames or differs in length from " +
                                    std::to_string(length_));
      }
    }
    RequireForNewViews();
    transform_ = MakeInputTransform(options_.input);
    frame_values_ = size_t(transform_.width) * size_t(transform_.height) * size_t(OutputChannels(transform_));
    cache_.resize(dataset_.frames.size());
    depth_cache_.resize(dataset_.frames.size());
    centre_depth_.assign(dataset_.frames.size(), -1);
    try {
      for (int i = 0; i < options_.workers; ++i) workers_.emplace_back([this] { WorkerLoop(); });
    } catch (const std::system_error& e) {
      // The workers already started must end before the loader is gone.
      StopWorkers();
      throw std::runtime_error("loader: cannot start worker thread " + std::to_string(workers_.size() + 1) + " of " +
                               std::to_string(options_.workers) + ": " + e.what());
    }
  }

  ~Impl() { StopWorkers(); }

  int64_t SamplesPerEpoch() const { return int64_t(windows_.size()) * CopiesPerWindow(); }

  int64_t BatchesPerEpoch() const {
    const int64_t samples = SamplesPerEpoch();
    if (options_.drop_last) return samples / options_.batch_size;
    const int64_t batches = (samples + options_.batch_size - 1) / options_.batch_size;
    // A lone last sample joins the batch before it (batch_loader.h).
    return batches > 1 && samples % options_.batch_size == 1 ? batches - 1 : batches;
  }

  void StartEpoch(int64_t epoch) {
    auto plan = std::make_shared<Plan>(MakePlan(epoch));
    {
      std::lock_guard<std::mutex> lock(mutex_);
      plan_ = std::move(plan);
      ++generation_;
      next_claim_ = 0;
      next_deliver_ = 0;
      ready_.clear();
      wait_seconds_ = 0;
      started_ = true;
    }
    work_ready_.notify_all();
  }

  bool Next(Batch* batch) {
    if (!started_) StartEpoch(0);
    const auto start = std::chrono::steady_clock::now();
    Slot slot;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (next_deliver_ >= BatchesPerEpoch()) return false;
      const int64_t index = next_deliver_;
      if (workers_.empty()) {
        const std::shared_ptr<const Plan> plan = plan_;
        lock.unlock();
        slot = MakeSlot(*plan, index);
        lock.lock();
      } else {
        batch_done_.wait(lock, [&] { return ready_.count(index) != 0; });
        slot = std::move(ready_[index]);
        ready_.erase(index);
      }
      ++next_deliver_;
    }
    work_ready_.notify_all();  // a queue place became free
    if (slot.error) std::rethrow_exception(slot.error);
    *batch = std::move(slot.batch);
    batch->wait_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::lock_guard<std::mutex> lock(mutex_);
    wait_seconds_ += batch->wait_seconds;
    return true;
  }

  double EpochWaitSeconds() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return wait_seconds_;
  }

  const LoaderOptions& options() const { return options_; }

 private:
  bool Rotates() const {
    return options_.augment_rotation_deg > 0 || options_.augment_pan_deg > 0 || options_.augment_tilt_deg > 0;
  }
  int64_t CopiesPerWindow() const { return 1 + (Rotates() ? 1 : 0) + options_.augment_views; }

  // The frames of the windows must have what their new views are made from.
  void RequireForNewViews() const {
    const bool turns = options_.augment_pan_deg > 0 || options_.augment_tilt_deg > 0;
    const bool views = options_.augment_views > 0;
    if (!turns && !views) return;
    size_t lacking = 0;
    std::string first;
    for (const Window& window : windows_) {
      for (size_t f = window.first; f < window.first + size_t(window.length); ++f) {
        const FrameRecord& frame = dataset_.frames[f];
        const char* missing = !frame.camera ? "no intrinsics" : (views && frame.depth.empty() ? "no depth image" : "");
        if (*missing == 0) continue;
        if (lacking++ == 0) first = frame.image.string() + ": " + missing;
      }
    }
    if (lacking > 0) {
      throw std::invalid_argument("loader: " + std::to_string(lacking) + " frames cannot be " +
                                  (views ? "seen from a moved camera (augment_views needs intrinsics and depth)"
                                         : "turned in pan or tilt (the homography needs intrinsics)") +
                                  ", the first " + first + " (intrinsics: " +
                                  (dataset_.intrinsics_from.empty()
                                       ? std::string("none found; give --intrinsics FX,FY,CX,CY")
                                       : dataset_.intrinsics_from) +
                                  "; depth images: " + std::to_string(dataset_.frames_with_depth) + " of " +
                                  std::to_string(dataset_.frames.size()) + " frames)");
    }
  }

  Plan MakePlan(int64_t epoch) const {
    Plan plan;
    plan.epoch = epoch;
    const bool random_crop = options_.input.resize == InputResize::kCrop && options_.random_crop;
    const auto draw_crop = [&](uint64_t item, Purpose purpose, Sample* sample) {
      if (!random_crop) return;
      Random random(StreamSeed(options_.seed, epoch, item, purpose));
      sample->crop_u = random.Uniform01();
      sample->crop_v = random.Uniform01();
    };
    for (int copy = 0; copy < (Rotates() ? 2 : 1); ++copy) {
      for (size_t w = 0; w < windows_.size(); ++w) {
        Sample sample;
        sample.window = w;
        const uint64_t item = uint64_t(w) * 2 + uint64_t(copy);
        if (copy == 1) {
          Random roll(StreamSeed(options_.seed, epoch, item, kAngle));
          sample.rotation_deg = Symmetric(&roll, options_.augment_rotation_deg);
          Random pan(StreamSeed(options_.seed, epoch, item, kPan));
          sample.pan_deg = Symmetric(&pan, options_.augment_pan_deg);
          Random tilt(StreamSeed(options_.seed, epoch, item, kTilt));
          sample.tilt_deg = Symmetric(&tilt, options_.augment_tilt_deg);
        }
        draw_crop(item, kCrop, &sample);
        plan.samples.push_back(sample);
      }
    }
    for (int view = 0; view < options_.augment_views; ++view) {
      for (size_t w = 0; w < windows_.size(); ++w) {
        Sample sample;
        sample.window = w;
        sample.view = view;
        const uint64_t item = uint64_t(w) * uint64_t(options_.augment_views) + uint64_t(view);
        Random random(StreamSeed(options_.seed, epoch, item, kView));
        for (int i = 0; i < 3; ++i) sample.view_angles_deg[i] = Symmetric(&random, options_.view_rotation_deg);
        do {  // uniform in the ball of radius view_translation_m
          for (int i = 0; i < 3; ++i) sample.view_move[i] = Symmetric(&random, 1.0);
        } while (sample.view_move.squaredNorm() > 1.0);
        sample.view_move *= options_.view_translation_m;
        draw_crop(item, kViewCrop, &sample);
        plan.samples.push_back(sample);
      }
    }
    if (options_.shuffle) {  // Fisher-Yates
      Random random(StreamSeed(options_.seed, epoch, 0, kShuffle));
      for (size_t i = plan.samples.size(); i > 1; --i) std::swap(plan.samples[i - 1], plan.samples[random.Below(i)]);
    }
    return plan;
  }

  void StopWorkers() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    work_ready_.notify_all();
    for (std::thread& worker : workers_) worker.join();
  }

  void WorkerLoop() {
    std::unique_lock<std::mutex> lock(mutex_);
    while (true) {
      work_ready_.wait(lock, [&] {
        return stop_ ||
               (started_ && next_claim_ < BatchesPerEpoch() && next_claim_ < next_deliver_ + options_.queue_capacity);
      });
      if (stop_) return;
      const int64_t index = next_claim_++;
      const uint64_t generation = generation_;
      const std::shared_ptr<const Plan> plan = plan_;
      lock.unlock();
      Slot slot = MakeSlot(*plan, index);
      lock.lock();
      if (generation == generation_) {
        ready_[index] = std::move(slot);
        batch_done_.notify_all();
      }
    }
  }

  Slot MakeSlot(const Plan& plan, int64_t index) {
    Slot slot;
    try {
      MakeBatch(plan, index, &slot.batch);
    } catch (...) {
      slot.error = std::current_exception();
    }
    return slot;
  }

  void MakeBatch(const Plan& plan, int64_t index, Batch* batch) {
    const size_t whole_begin = size_t(index) * size_t(options_.batch_size);
    // The last batch holds the rest: fewer samples than batch_size, or one more (a lone sample).
    const bool last = index + 1 == BatchesPerEpoch();
    const size_t whole_end =
        last && !options_.drop_last ? plan.samples.size() : whole_begin + size_t(options_.batch_size);
    const size_t whole = whole_end - whole_begin;
    const size_t shards = size_t(options_.shards);
    const size_t begin = whole_begin + whole * size_t(options_.shard) / shards;
    const size_t end = whole_begin + whole * size_t(options_.shard + 1) / shards;
    batch->whole_batch = int(whole);
    batch->batch = int(end - begin);
    batch->length = length_;
    batch->height = transform_.height;
    batch->width = transform_.width;
    batch->channels = OutputChannels(transform_);
    const size_t frames = size_t(batch->batch) * size_t(length_);
    batch->images.resize(frames * frame_values_);
    batch->positions.resize(frames * 3);
    batch->orientations.resize(frames * 4);
    batch->frames.resize(frames);
    size_t k = 0;
    for (size_t s = begin; s < end; ++s) {
      const Sample& sample = plan.samples[s];
      const Window& window = windows_[sample.window];
      for (int step = 0; step < length_; ++step, ++k) {
        const size_t frame_index = window.first + size_t(step);
        FrameRef& ref = batch->frames[k];
        ref.frame_index = frame_index;
        ref.window_index = sample.window;
        ref.rotation_deg = sample.rotation_deg;
        ref.pan_deg = sample.pan_deg;
        ref.tilt_deg = sample.tilt_deg;
        ref.view = sample.view;
        const double fixation = sample.view >= 0 && options_.view_fixate ? FixationDepth(frame_index) : 0;
        const geometry::CameraPose pose = SamplePose(dataset_.frames[frame_index].pose, sample, fixation);
        WriteFrame(frame_index, sample, pose, batch->images.data() + k * frame_values_, &ref);
        for (int i = 0; i < 3; ++i) batch->positions[k * 3 + i] = float(pose.position[i]);
        const Eigen::Quaterniond& q = pose.orientation;
        batch->orientations[k * 4 + 0] = float(q.w());
        batch->orientations[k * 4 + 1] = float(q.x());
        batch->orientations[k * 4 + 2] = float(q.y());
        batch->orientations[k * 4 + 3] = float(q.z());
      }
    }
  }

  // The decoded image (BGR), from the cache when it is there.
  std::shared_ptr<const cv::Mat> Decoded(size_t frame_index) {
    {
      std::lock_guard<std::mutex> lock(cache_mutex_);
      if (cache_[frame_index]) return cache_[frame_index];
    }
    std::shared_ptr<cv::Mat> image;
    try {
      image = std::make_shared<cv::Mat>(ReadImageFile(dataset_.frames[frame_index].image, cv::IMREAD_COLOR));
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(std::string(e.what()) +
                               "; skip_bad / --skip-bad decodes every image while loading the dataset and leaves "
                               "such frames out");
    }
    const size_t bytes = image->total() * image->elemSize();
    std::lock_guard<std::mutex> lock(cache_mutex_);
    if (cache_[frame_index]) return cache_[frame_index];  // another worker was quicker
    if (cached_bytes_ + bytes <= options_.cache_bytes) {
      cache_[frame_index] = image;
      cached_bytes_ += bytes;
    }
    return image;
  }

  // The depth image in metres, from the cache when it is there.
  std::shared_ptr<const cv::Mat> DecodedDepth(size_t frame_index) {
    {
      std::lock_guard<std::mutex> lock(cache_mutex_);
      if (depth_cache_[frame_index]) return depth_cache_[frame_index];
    }
    auto depth = std::make_shared<cv::Mat>(ReadDepthPng(dataset_.frames[frame_index].depth));
    const size_t bytes = depth->total() * depth->elemSize();
    std::lock_guard<std::mutex> lock(cache_mutex_);
    if (depth_cache_[frame_index]) return depth_cache_[frame_index];
    if (cached_bytes_ + bytes <= options_.cache_bytes) {
      depth_cache_[frame_index] = depth;
      cached_bytes_ += bytes;
    }
    return depth;
  }

  // CentreDepth of the frame's depth image, computed once per frame.
  double FixationDepth(size_t frame_index) {
    {
      std::lock_guard<std::mutex> lock(cache_mutex_);
      if (centre_depth_[frame_index] >= 0) return centre_depth_[frame_index];
    }
    const double depth = CentreDepth(*DecodedDepth(frame_index));
    std::lock_guard<std::mutex> lock(cache_mutex_);
    centre_depth_[frame_index] = depth;
    return depth;
  }

  // The sample's view of the frame: the image as is, rolled, turned or seen from `pose`.
  cv::Mat NewView(size_t frame_index, const Sample& sample, const geometry::CameraPose& pose, const cv::Mat& decoded) {
    const FrameRecord& frame = dataset_.frames[frame_index];
    if (sample.view >= 0) {
      return WarpToPose(decoded, *DecodedDepth(frame_index), *frame.camera, frame.pose, pose, options_.augment_fill)
          .image;
    }
    if (sample.pan_deg != 0 || sample.tilt_deg != 0) {
      return RotateView(decoded, *frame.camera,
                        frame.pose.orientation.toRotationMatrix().transpose() * pose.orientation.toRotationMatrix(),
                        options_.augment_fill);
    }
    // A roll alone needs no intrinsics: about the image centre, taken as the principal point
    // (7-Scenes: (320, 240)).
    const cv::Point2f centre(decoded.cols / 2.0f, decoded.rows / 2.0f);
    const WarpBorder border = WarpBorderFor(options_.augment_fill, decoded);
    cv::Mat rolled;
    cv::warpAffine(decoded, rolled, cv::getRotationMatrix2D(centre, sample.rotation_deg, 1.0), decoded.size(),
                   cv::INTER_LINEAR, border.mode, border.value);
    return rolled;
  }

  void WriteFrame(size_t frame_index, const Sample& sample, const geometry::CameraPose& pose, int8_t* out,
                  FrameRef* ref) {
    const std::shared_ptr<const cv::Mat> decoded = Decoded(frame_index);
    const cv::Mat* source = decoded.get();
    cv::Mat view;
    if (sample.view >= 0 || sample.rotation_deg != 0 || sample.pan_deg != 0 || sample.tilt_deg != 0) {
      view = NewView(frame_index, sample, pose, *decoded);
      source = &view;
    }
    const Frame frame = BgrFrame(*source);
    CropOffset crop;
    if (transform_.mode == ResizeMode::kCenterCrop) {
      int32_t resized_width = 0;
      int32_t resized_height = 0;
      const Status status = ResizedSize(frame, transform_, &resized_width, &resized_height);
      if (!status.ok()) throw std::runtime_error(dataset_.frames[frame_index].image.string() + ": " + status.message());
      const int32_t free_x = resized_width - transform_.width;
      const int32_t free_y = resized_height - transform_.height;
      crop.x = options_.random_crop ? int32_t(sample.crop_u * (free_x + 1)) : free_x / 2;
      crop.y = options_.random_crop ? int32_t(sample.crop_v * (free_y + 1)) : free_y / 2;
      ref->crop_x = crop.x;
      ref->crop_y = crop.y;
    }
    const Status status = Preprocess(frame, transform_, crop, out, frame_values_);
    if (!status.ok()) throw std::runtime_error(dataset_.frames[frame_index].image.string() + ": " + status.message());
  }

  const Dataset& dataset_;
  const std::vector<Window> windows_;
  const LoaderOptions options_;
  InputTransform transform_;
  int length_ = 1;
  size_t frame_values_ = 0;

  std::mutex cache_mutex_;
  std::vector<std::shared_ptr<const cv::Mat>> cache_;
  std::vector<std::shared_ptr<const cv::Mat>> depth_cache_;
  std::vector<double> centre_depth_;  // FixationDepth per frame; -1 until computed
  size_t cached_bytes_ = 0;

  mutable std::mutex mutex_;
  std::condition_variable work_ready_;
  std::condition_variable batch_done_;
  std::vector<std::thread> workers_;
  std::shared_ptr<const Plan> plan_;
  uint64_t generation_ = 0;
  int64_t next_claim_ = 0;
  int64_t next_deliver_ = 0;
  std::map<int64_t, Slot> ready_;
  double wait_seconds_ = 0;
  bool started_ = false;
  bool stop_ = false;
};

BatchLoader::BatchLoader(const Dataset& dataset, std::vector<Window> windows, LoaderOptions options)
    : impl_(std::make_unique<Impl>(dataset, std::move(windows), std::move(options))) {}
BatchLoader::~BatchLoader() = default;
void BatchLoader::StartEpoch(int64_t epoch) { impl_->StartEpoch(epoch); }
bool BatchLoader::Next(Batch* batch) { return impl_->Next(batch); }
int64_t BatchLoader::SamplesPerEpoch() const { return impl_->SamplesPerEpoch(); }
int64_t BatchLoader::BatchesPerEpoch() const { return impl_->BatchesPerEpoch(); }
double BatchLoader::EpochWaitSeconds() const { return impl_->EpochWaitSeconds(); }
const LoaderOptions& BatchLoader::options() const { return impl_->options(); }

}  // namespace kestrel::data
