// The batch loader: inputs equal the runtime's preprocessing, rotation labels, determinism for
// any worker count, epoch plans, wait-time accounting and errors.
#include "trainer/data/batch_loader.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iterator>
#include <map>
#include <stdexcept>
#include <thread>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "tests/trainer/test_data.h"
#include "trainer/data/bgr_frame.h"
#include "trainer/data/view_synthesis.h"

namespace kestrel::data {
namespace {

namespace fs = std::filesystem;
using kestrel::testing::ScratchDir;
using kestrel::testing::SharedData;

// The first `frames` training frames of RedKitchen.
Dataset RedKitchen(size_t frames) {
  Dataset dataset = LoadDataset(SharedData() / "7scenes-redkitchen", Split::kTrain);
  dataset.frames.resize(frames);
  return dataset;
}

std::vector<Batch> WholeEpoch(BatchLoader& loader, int64_t epoch) {
  loader.StartEpoch(epoch);
  std::vector<Batch> batches;
  Batch batch;
  while (loader.Next(&batch)) batches.push_back(batch);
  return batches;
}

// Preprocess run directly on the decoded image: what the runtime computes onboard.
std::vector<int8_t> RuntimeInput(const fs::path& image, const InputConfig& config, CropOffset crop) {
  const cv::Mat bgr = cv::imread(image.string(), cv::IMREAD_COLOR);
  const Frame frame = BgrFrame(bgr);
  std::vector<int8_t> out(size_t(config.width) * size_t(config.height) * size_t(config.Channels()));
  EXPECT_TRUE(Preprocess(frame, MakeInputTransform(config), crop, out.data(), out.size()).ok());
  return out;
}

std::vector<int8_t> FrameValues(const Batch& batch, size_t k) {
  const size_t n = size_t(batch.height) * size_t(batch.width) * size_t(batch.channels);
  return std::vector<int8_t>(batch.images.begin() + k * n, batch.images.begin() + (k + 1) * n);
}

// With the area rule (InputConfig's default: 640x480 into 224x224 reduces both axes by more than
// 2) and with the bilinear rule of older runs.
class BatchLoaderResampleTest : public ::testing::TestWithParam<ResampleFilter> {};

TEST_P(BatchLoaderResampleTest, WholeViewInputsEqualTheRuntimePreprocessing) {
  const Dataset dataset = RedKitchen(10);
  LoaderOptions options;
  options.batch_size = 4;
  options.shuffle = false;
  options.input.resample = GetParam();
  const std::vector<Batch> batches = [&] {
    BatchLoader loader(dataset, MakeSequences(dataset, 1, 1), options);
    EXPECT_EQ(loader.BatchesPerEpoch(), 3);
    return WholeEpoch(loader, 0);
  }();
  ASSERT_EQ(batches.size(), 3u);
  EXPECT_EQ(batches[2].batch, 2) << "the last batch holds the rest";
  size_t frame = 0;
  for (const Batch& batch : batches) {
    EXPECT_EQ(batch.length, 1);
    EXPECT_EQ(batch.height, 224);
    EXPECT_EQ(batch.width, 224);
    EXPECT_EQ(batch.channels, 3);
    for (int b = 0; b < batch.batch; ++b, ++frame) {
      EXPECT_EQ(batch.frames[b].frame_index, frame);
      EXPECT_EQ(FrameValues(batch, b), RuntimeInput(dataset.frames[frame].image, options.input, CropOffset()));
      const geometry::CameraPose& pose = dataset.frames[frame].pose;
      EXPECT_FLOAT_EQ(batch.positions[b * 3 + 1], float(pose.position.y()));
      EXPECT_FLOAT_EQ(batch.orientations[b * 4 + 0], float(pose.orientation.w()));
      EXPECT_FLOAT_EQ(batch.orientations[b * 4 + 3], float(pose.orientation.z()));
    }
  }
}

TEST_P(BatchLoaderResampleTest, SmallWholeViewAndCropInputsEqualTheRuntimePreprocessing) {
  const Dataset dataset = RedKitchen(3);
  for (const InputResize resize : {InputResize::kWholeView, InputResize::kCrop}) {
    LoaderOptions options;
    options.batch_size = 3;
    options.shuffle = false;
    options.random_crop = false;
    options.input.width = options.input.height = 96;  // 640x480 reduced 6.7 x 5 (crop: 5.8 x 4.4)
    options.input.resize = resize;
    options.input.resample = GetParam();
    BatchLoader loader(dataset, MakeSequences(dataset, 1, 1), options);
    const Batch batch = WholeEpoch(loader, 0).at(0);
    for (int b = 0; b < batch.batch; ++b) {
      const std::vector<int8_t> runtime = RuntimeInput(dataset.frames[size_t(b)].image, options.input, CropOffset());
      EXPECT_EQ(FrameValues(batch, b), runtime) << ToString(resize) << " frame " << b;
      InputConfig other = options.input;
      other.resample =
          GetParam() == ResampleFilter::kBilinear ? ResampleFilter::kAreaWhenReducing : ResampleFilter::kBilinear;
      EXPECT_NE(runtime, RuntimeInput(dataset.frames[size_t(b)].image, other, CropOffset()))
          << "the two rules must give different inputs here";
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Rules, BatchLoaderResampleTest,
                         ::testing::Values(ResampleFilter::kAreaWhenReducing, ResampleFilter::kBilinear),
                         [](const ::testing::TestParamInfo<ResampleFilter>& info) { return ToString(info.param); });

TEST(BatchLoaderTest, CropsAreCentredInEvaluationAndRandomInTraining) {
  const Dataset dataset = RedKitchen(8);
  LoaderOptions options;
  options.batch_size = 8;
  options.shuffle = false;
  options.input.resize = InputResize::kCrop;
  options.random_crop = false;
  BatchLoader centred(dataset, MakeSequences(dataset, 1, 1), options);
  const Batch evaluation = WholeEpoch(centred, 0).at(0);
  for (int b = 0; b < evaluation.batch; ++b) {
    // 640x480 -> 341x256; the 224 crop starts at ((341 - 224) / 2, (256 - 224) / 2).
    EXPECT_EQ(evaluation.frames[b].crop_x, 58);
    EXPECT_EQ(evaluation.frames[b].crop_y, 16);
    EXPECT_EQ(FrameValues(evaluation, b), RuntimeInput(dataset.frames[b].image, options.input, CropOffset()));
  }
  options.random_crop = true;
  BatchLoader random(dataset, MakeSequences(dataset, 1, 1), options);
  const Batch training = WholeEpoch(random, 0).at(0);
  std::map<int, int> xs;
  for (int b = 0; b < training.batch; ++b) {
    const FrameRef& ref = training.frames[b];
    EXPECT_GE(ref.crop_x, 0);
    EXPECT_LE(ref.crop_x, 341 - 224);
    EXPECT_GE(ref.crop_y, 0);
    EXPECT_LE(ref.crop_y, 256 - 224);
    ++xs[ref.crop_x];
    CropOffset crop;
    crop.x = ref.crop_x;
    crop.y = ref.crop_y;
    EXPECT_EQ(FrameValues(training, b), RuntimeInput(dataset.frames[ref.frame_index].image, options.input, crop));
  }
  EXPECT_GT(xs.size(), 4u) << "offsets vary from frame to frame";
}

// The same batches whatever the number of workers, queue size and cache budget: two epochs of
// 11 windows of 3 frames, 4 windows a batch.
void ExpectTheSameBatchesForAnyWorkerCount(LoaderOptions options, int64_t samples_per_epoch) {
  const Dataset dataset = RedKitchen(24);
  const std::vector<Window> windows = MakeSequences(dataset, 3, 2);  // 11 windows
  options.batch_size = 4;
  options.seed = 5;
  options.input.width = 64;
  options.input.height = 48;
  options.input.resize = InputResize::kCrop;
  std::vector<std::vector<Batch>> reference;
  struct Setting {
    int workers;
    int queue;
    size_t cache;
  };
  for (const Setting setting : {Setting{0, 1, size_t{1} << 30}, Setting{1, 1, 0}, Setting{2, 3, size_t{1} << 30},
                                Setting{3, 2, size_t{4} << 20}}) {
    options.workers = setting.workers;
    options.queue_capacity = setting.queue;
    options.cache_bytes = setting.cache;
    BatchLoader loader(dataset, windows, options);
    ASSERT_EQ(loader.SamplesPerEpoch(), samples_per_epoch);
    std::vector<std::vector<Batch>> epochs = {WholeEpoch(loader, 0), WholeEpoch(loader, 1)};
    ASSERT_EQ(epochs[0].size(), size_t((samples_per_epoch + 3) / 4));
    if (reference.empty()) {
      reference = epochs;
      continue;
    }
    for (size_t e = 0; e < epochs.size(); ++e) {
      for (size_t i = 0; i < epochs[e].size(); ++i) {
        const Batch& a = reference[e][i];
        const Batch& b = epochs[e][i];
        ASSERT_EQ(a.images, b.images) << "workers " << setting.workers << " epoch " << e << " batch " << i;
        ASSERT_EQ(a.positions, b.positions);
        ASSERT_EQ(a.orientations, b.orientations);
        for (size_t k = 0; k < a.frames.size(); ++k) {
          ASSERT_EQ(a.frames[k].frame_index, b.frames[k].frame_index);
          ASSERT_EQ(a.frames[k].rotation_deg, b.frames[k].rotation_deg);
          ASSERT_EQ(a.frames[k].pan_deg, b.frames[k].pan_deg);
          ASSERT_EQ(a.frames[k].view, b.frames[k].view);
          ASSERT_EQ(a.frames[k].crop_x, b.frames[k].crop_x);
        }
      }
    }
  }
  EXPECT_NE(reference[0][0].images, reference[1][0].images) << "another epoch, another plan";
}

TEST(BatchLoaderTest, DeterministicForAnyWorkerCount) {
  LoaderOptions options;
  options.augment_rotation_deg = 20;
  ExpectTheSameBatchesForAnyWorkerCount(options, 22);
}

TEST(BatchLoaderTest, NewViewsDeterministicForAnyWorkerCount) {
  LoaderOptions options;
  options.augment_rotation_deg = 20;
  options.augment_pan_deg = 15;
  options.augment_tilt_deg = 10;
  options.augment_fill = UnknownFill::kMean;
  options.augment_views = 2;
  options.view_translation_m = 0.3;
  options.view_rotation_deg = 5;
  ExpectTheSameBatchesForAnyWorkerCount(options, 44);
}

TEST(BatchLoaderTest, EpochHoldsEveryWindowOnceAsIsAndOnceRotated) {
  const Dataset dataset = RedKitchen(60);
  const std::vector<Window> windows = MakeSequences(dataset, 5, 1);  // 56 windows
  LoaderOptions options;
  options.batch_size = 8;
  options.seed = 9;
  options.augment_rotation_deg = 20;
  options.input.width = 32;
  options.input.height = 24;
  BatchLoader loader(dataset, windows, options);
  EXPECT_EQ(loader.SamplesPerEpoch(), 112);
  EXPECT_EQ(loader.BatchesPerEpoch(), 14);
  std::map<size_t, std::vector<double>> angles;
  std::vector<size_t> order;
  for (const Batch& batch : WholeEpoch(loader, 0)) {
    ASSERT_EQ(batch.length, 5);
    for (int b = 0; b < batch.batch; ++b) {
      const FrameRef& first = batch.frames[size_t(b) * 5];
      order.push_back(first.window_index);
      angles[first.window_index].push_back(first.rotation_deg);
      for (int l = 0; l < 5; ++l) {
        const size_t k = size_t(b) * 5 + size_t(l);
        const FrameRef& ref = batch.frames[k];
        ASSERT_EQ(ref.window_index, first.window_index);
        ASSERT_EQ(ref.rotation_deg, first.rotation_deg) << "one angle per window";
        ASSERT_EQ(ref.frame_index, windows[ref.window_index].first + size_t(l));
        // The label of a rotated frame is the rolled camera.
        const geometry::CameraPose expected =
            geometry::RollCamera(dataset.frames[ref.frame_index].pose, ref.rotation_deg * M_PI / 180);
        const Eigen::Quaterniond q(batch.orientations[k * 4], batch.orientations[k * 4 + 1],
                                   batch.orientations[k * 4 + 2], batch.orientations[k * 4 + 3]);
        ASSERT_LT(geometry::OrientationErrorDeg(q, expected.orientation), 1e-3);
        ASSERT_GE(q.w(), 0);
        ASSERT_FLOAT_EQ(batch.positions[k * 3], float(expected.position.x()));
      }
    }
  }
  ASSERT_EQ(angles.size(), windows.size());
  double low = 0;
  double high = 0;
  for (auto& [window, list] : angles) {
    ASSERT_EQ(list.size(), 2u) << "window " << window;
    std::sort(list.begin(), list.end(), [](double a, double b) { return std::abs(a) < std::abs(b); });
    EXPECT_EQ(list[0], 0);
    EXPECT_NE(list[1], 0);
    EXPECT_LE(std::abs(list[1]), 20);
    low = std::min(low, list[1]);
    high = std::max(high, list[1]);
  }
  EXPECT_LT(low, -10);
  EXPECT_GT(high, 10);
  std::vector<size_t> sorted = order;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_NE(order, sorted) << "shuffled";

  LoaderOptions other = options;
  other.seed = 10;
  BatchLoader reseeded(dataset, windows, other);
  EXPECT_NE(WholeEpoch(reseeded, 0)[0].orientations, WholeEpoch(loader, 0)[0].orientations);
}

TEST(BatchLoaderTest, AbandonedEpochAndDropLast) {
  const Dataset dataset = RedKitchen(10);
  LoaderOptions options;
  options.batch_size = 4;
  options.drop_last = true;
  options.augment_rotation_deg = 5;
  options.input.width = 32;
  options.input.height = 32;
  BatchLoader loader(dataset, MakeSequences(dataset, 1, 1), options);
  EXPECT_EQ(loader.BatchesPerEpoch(), 5);  // 20 samples
  Batch batch;
  ASSERT_TRUE(loader.Next(&batch)) << "Next starts epoch 0";
  loader.StartEpoch(3);  // abandons epoch 0 mid-way, as a resumed run starts epoch 3
  const std::vector<Batch> resumed = [&] {
    std::vector<Batch> list;
    while (loader.Next(&batch)) list.push_back(batch);
    return list;
  }();
  BatchLoader fresh(dataset, MakeSequences(dataset, 1, 1), options);
  const std::vector<Batch> expected = WholeEpoch(fresh, 3);
  ASSERT_EQ(resumed.size(), 5u);
  ASSERT_EQ(expected.size(), 5u);
  for (size_t i = 0; i < resumed.size(); ++i) {
    EXPECT_EQ(resumed[i].batch, 4);
    EXPECT_EQ(resumed[i].images, expected[i].images);
    EXPECT_EQ(resumed[i].orientations, expected[i].orientations);
  }
  EXPECT_FALSE(loader.Next(&batch)) << "stays at the end until the next StartEpoch";
}

// BatchNorm cannot train on a batch of one frame, so an epoch never ends on one: 10 samples in
// batches of 3 are 3, 3 and 4, every sample once, the same in every shard split.
TEST(BatchLoaderTest, ALoneLastSampleJoinsTheBatchBefore) {
  const Dataset dataset = RedKitchen(10);
  LoaderOptions options;
  options.batch_size = 3;
  options.input.width = 32;
  options.input.height = 32;
  BatchLoader loader(dataset, MakeSequences(dataset, 1, 1), options);
  EXPECT_EQ(loader.BatchesPerEpoch(), 3);
  const std::vector<Batch> batches = WholeEpoch(loader, 2);
  ASSERT_EQ(batches.size(), 3u);
  std::vector<size_t> frames;
  for (const Batch& batch : batches) {
    for (const FrameRef& frame : batch.frames) frames.push_back(frame.frame_index);
  }
  EXPECT_EQ(batches[0].batch, 3);
  EXPECT_EQ(batches[1].batch, 3);
  EXPECT_EQ(batches[2].batch, 4);
  EXPECT_EQ(batches[2].whole_batch, 4);
  std::sort(frames.begin(), frames.end());
  EXPECT_EQ(frames, (std::vector<size_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));

  // Two shards cut the merged batch as they cut any: 2 + 2.
  options.shards = 2;
  options.shard = 1;
  BatchLoader shard(dataset, MakeSequences(dataset, 1, 1), options);
  const std::vector<Batch> parts = WholeEpoch(shard, 2);
  ASSERT_EQ(parts.size(), 3u);
  EXPECT_EQ(parts[2].batch, 2);
  EXPECT_EQ(parts[2].whole_batch, 4);
  EXPECT_EQ(parts[2].frames[0].frame_index, batches[2].frames[2].frame_index);

  // Remainders other than one stay a smaller last batch; one batch of one sample stays one.
  options.shards = 1;
  options.shard = 0;
  options.batch_size = 4;
  EXPECT_EQ(BatchLoader(dataset, MakeSequences(dataset, 1, 1), options).BatchesPerEpoch(), 3);  // 4, 4, 2
  const Dataset one = RedKitchen(1);
  EXPECT_EQ(BatchLoader(one, MakeSequences(one, 1, 1), options).BatchesPerEpoch(), 1);
}

// Without skip_bad the loader decodes a frame only when a batch needs it: a JPEG that OpenCV
// decodes with a libjpeg warning (2000 bytes cut from its middle) stops the batch, naming it.
TEST(BatchLoaderTest, AJpegThatDecodesWithAWarningIsAnError) {
  ScratchDir dir;
  Dataset dataset = RedKitchen(3);
  std::ifstream in(dataset.frames[1].image, std::ios::binary);
  const std::string jpeg((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const fs::path damaged =
      dir.Write("damaged.jpg", jpeg.substr(0, jpeg.size() / 2) + jpeg.substr(jpeg.size() / 2 + 2000));
  ASSERT_FALSE(cv::imread(damaged.string(), cv::IMREAD_COLOR).empty()) << "OpenCV refuses it outright now";
  dataset.frames[1].image = damaged;
  LoaderOptions options;
  options.batch_size = 3;
  options.workers = 0;
  options.input.width = 32;
  options.input.height = 32;
  BatchLoader loader(dataset, MakeSequences(dataset, 1, 1), options);
  Batch batch;
  try {
    loader.Next(&batch);
    FAIL() << "a damaged JPEG made a batch";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(damaged.string() + ": corrupt JPEG (libjpeg: Corrupt JPEG data"),
              std::string::npos)
        << e.what();
  }
}

// Sum of the per-batch waits; a consumer slower than the workers hardly waits at all, while
// without workers every batch is made (and waited for) inside Next.
TEST(BatchLoaderTest, WaitTimeAccounting) {
  const Dataset dataset = RedKitchen(40);
  LoaderOptions options;
  options.batch_size = 8;
  options.shuffle = false;
  options.cache_bytes = 0;  // decode every time: each batch costs real work (~40 ms)
  options.workers = 0;
  BatchLoader inline_loader(dataset, MakeSequences(dataset, 1, 1), options);
  inline_loader.StartEpoch(0);
  Batch batch;
  double inline_wait = 0;
  while (true) {
    const auto start = std::chrono::steady_clock::now();
    if (!inline_loader.Next(&batch)) break;
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    EXPECT_LE(batch.wait_seconds, elapsed);
    EXPECT_GE(batch.wait_seconds, 0.5 * elapsed);
    inline_wait += batch.wait_seconds;
  }
  EXPECT_NEAR(inline_loader.EpochWaitSeconds(), inline_wait, 1e-12);
  EXPECT_GT(inline_wait, 0);

  options.workers = 2;
  options.queue_capacity = 4;
  BatchLoader loader(dataset, MakeSequences(dataset, 1, 1), options);
  loader.StartEpoch(0);
  double later_wait = 0;
  double total_wait = 0;
  for (int i = 0; loader.Next(&batch); ++i) {
    total_wait += batch.wait_seconds;
    if (i > 0) later_wait += batch.wait_seconds;
    std::this_thread::sleep_for(std::chrono::milliseconds(150));  // the training step
  }
  EXPECT_NEAR(loader.EpochWaitSeconds(), total_wait, 1e-12);
  EXPECT_LT(later_wait, 0.25 * inline_wait) << "workers " << later_wait << " s, inline " << inline_wait << " s";
  RecordProperty("inline_wait_s", std::to_string(inline_wait));
  RecordProperty("workers_later_wait_s", std::to_string(later_wait));
  loader.StartEpoch(1);
  EXPECT_EQ(loader.EpochWaitSeconds(), 0) << "per epoch";
}

TEST(BatchLoaderTest, ErrorsNameTheImageAndTheProblem) {
  Dataset dataset = RedKitchen(6);
  dataset.frames[3].image = dataset.frames[3].image.parent_path() / "absent.color.png";
  LoaderOptions options;
  options.batch_size = 2;
  options.shuffle = false;
  options.input.width = 16;
  options.input.height = 16;
  for (int workers : {0, 2}) {
    options.workers = workers;
    BatchLoader loader(dataset, MakeSequences(dataset, 1, 1), options);
    Batch batch;
    EXPECT_TRUE(loader.Next(&batch));
    try {
      loader.Next(&batch);
      ADD_FAILURE() << "no error for the missing image";
    } catch (const std::runtime_error& error) {
      EXPECT_NE(std::string(error.what()).find("absent.color.png: cannot read"), std::string::npos) << error.what();
    }
  }
  EXPECT_THROW(BatchLoader(dataset, {Window{5, 2}}, options), std::invalid_argument);
  EXPECT_THROW(BatchLoader(dataset, {Window{0, 2}, Window{1, 3}}, options), std::invalid_argument);
  EXPECT_THROW(BatchLoader(dataset, {}, options), std::invalid_argument);
  options.batch_size = 0;
  EXPECT_THROW(BatchLoader(dataset, {Window{0, 1}}, options), std::invalid_argument);
}

// End to end: a synthetic 640x480 frame shows bright spots where world points project with the
// 7-Scenes intrinsics. After the loader's rotation (input 640x480, so Preprocess maps pixels
// one to one) the spots must sit where the loader's label projects the points: < 0.5 px.
TEST(BatchLoaderTest, RotatedFramesShowThePointsWhereTheirLabelProjectsThem) {
  const double f = 585;
  const double cx = 320;
  const double cy = 240;
  const std::vector<Eigen::Vector3d> in_camera = {
      {-0.9, -0.6, 4}, {0.7, -0.5, 3.5}, {0.2, 0.1, 3}, {-0.5, 0.7, 4.5}, {0.9, 0.6, 4}};
  ScratchDir dir;
  fs::create_directories(dir.path() / "flight");
  std::string list;
  std::vector<geometry::CameraPose> poses;
  for (int i = 0; i < 4; ++i) {
    geometry::CameraPose pose;
    pose.position = Eigen::Vector3d(0.3 * i, -0.1 * i, 0.2);
    pose.orientation = geometry::CanonicalQuaternion(
        Eigen::Quaterniond(Eigen::AngleAxisd(0.4 * i + 0.2, Eigen::Vector3d(1, 2, 3 - i).normalized())));
    poses.push_back(pose);
    cv::Mat image(480, 640, CV_8UC3, cv::Scalar::all(0));
    for (const Eigen::Vector3d& point : in_camera) {
      const double u = f * point.x() / point.z() + cx;
      const double v = f * point.y() / point.z() + cy;
      for (int y = int(v) - 12; y <= int(v) + 12; ++y) {
        for (int x = int(u) - 12; x <= int(u) + 12; ++x) {
          const double g = 250 * std::exp(-((x - u) * (x - u) + (y - v) * (y - v)) / (2 * 3.0 * 3.0));
          image.at<cv::Vec3b>(y, x) = cv::Vec3b::all(uchar(std::lround(g)));
        }
      }
    }
    const std::string name = "flight/frame" + std::to_string(i) + ".png";
    cv::imwrite((dir.path() / name).string(), image);
    const Eigen::Quaterniond& q = pose.orientation;
    char line[256];
    std::snprintf(line, sizeof(line), "%s %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", name.c_str(), pose.position.x(),
                  pose.position.y(), pose.position.z(), q.w(), q.x(), q.y(), q.z());
    list += line;
  }
  dir.Write("poses_train.txt", list);
  const Dataset dataset = LoadDataset(dir.path(), Split::kTrain);
  LoaderOptions options;
  options.batch_size = 8;
  options.seed = 21;
  options.augment_rotation_deg = 20;
  options.input.width = 640;
  options.input.height = 480;
  BatchLoader loader(dataset, MakeSequences(dataset, 1, 1), options);
  const Batch batch = WholeEpoch(loader, 0).at(0);
  ASSERT_EQ(batch.batch, 8);
  double worst_px = 0;
  double largest_angle = 0;
  for (int b = 0; b < batch.batch; ++b) {
    const FrameRef& ref = batch.frames[b];
    largest_angle = std::max(largest_angle, std::abs(ref.rotation_deg));
    const geometry::CameraPose& truth = poses[ref.frame_index];
    geometry::CameraPose label;
    label.position = Eigen::Vector3d(batch.positions[b * 3], batch.positions[b * 3 + 1], batch.positions[b * 3 + 2]);
    label.orientation = Eigen::Quaterniond(batch.orientations[b * 4], batch.orientations[b * 4 + 1],
                                           batch.orientations[b * 4 + 2], batch.orientations[b * 4 + 3]);
    // Channel 0 of the int8 input, shifted so that black is 0.
    const int8_t* image = batch.images.data() + size_t(b) * 640 * 480 * 3;
    const int black = image[0];
    for (const Eigen::Vector3d& point : in_camera) {
      const Eigen::Vector3d world = truth.orientation.toRotationMatrix() * point + truth.position;
      const Eigen::Vector3d seen = label.orientation.toRotationMatrix().transpose() * (world - label.position);
      const double u = f * seen.x() / seen.z() + cx;
      const double v = f * seen.y() / seen.z() + cy;
      double sum = 0;
      double su = 0;
      double sv = 0;
      for (int y = int(v) - 14; y <= int(v) + 14; ++y) {
        for (int x = int(u) - 14; x <= int(u) + 14; ++x) {
          const double w = image[(size_t(y) * 640 + size_t(x)) * 3] - black;
          sum += w;
          su += w * x;
          sv += w * y;
        }
      }
      ASSERT_GT(sum, 1000) << "a spot near the projection";
      worst_px = std::max(worst_px, std::hypot(su / sum - u, sv / sum - v));
    }
  }
  EXPECT_GT(largest_angle, 5) << "the epoch holds rotated frames";
  EXPECT_LT(worst_px, 0.5);
  RecordProperty("worst_px", std::to_string(worst_px));
}

// With view_fixate a moved camera looks at the point its frame's centre saw: its optical axis
// meets the old one at the median depth of the frame's central half. Without it, the camera
// moved sideways keeps its heading and looks past that point.
TEST(BatchLoaderTest, FixatedViewsLookAtWhatTheFrameCentreSaw) {
  const Dataset dataset = RedKitchen(4);
  for (const bool fixate : {true, false}) {
    LoaderOptions options;
    options.batch_size = 8;
    options.seed = 5;
    options.input.width = options.input.height = 32;
    options.augment_views = 2;
    options.view_translation_m = 0.4;
    options.view_fixate = fixate;
    BatchLoader loader(dataset, MakeSequences(dataset, 1, 1), options);
    double worst_miss_m = 0;
    double smallest_miss_m = 1e9;
    int views = 0;
    for (const Batch& batch : WholeEpoch(loader, 0)) {
      for (size_t k = 0; k < batch.frames.size(); ++k) {
        const FrameRef& ref = batch.frames[k];
        if (ref.view < 0) continue;
        ++views;
        const FrameRecord& frame = dataset.frames[ref.frame_index];
        const cv::Mat depth = ReadDepthPng(frame.depth);
        const cv::Mat centre = depth(cv::Rect(depth.cols / 4, depth.rows / 4, depth.cols / 2, depth.rows / 2));
        std::vector<float> values;
        for (int y = 0; y < centre.rows; ++y) {
          for (int x = 0; x < centre.cols; ++x) {
            if (centre.at<float>(y, x) > 0) values.push_back(centre.at<float>(y, x));
          }
        }
        ASSERT_FALSE(values.empty());
        std::sort(values.begin(), values.end());
        const double d = values[values.size() / 2];
        const Eigen::Vector3d point = frame.pose.position + frame.pose.orientation * Eigen::Vector3d(0, 0, d);
        const Eigen::Vector3d centre_now(batch.positions[k * 3], batch.positions[k * 3 + 1],
                                         batch.positions[k * 3 + 2]);
        const Eigen::Quaterniond q(batch.orientations[k * 4], batch.orientations[k * 4 + 1],
                                   batch.orientations[k * 4 + 2], batch.orientations[k * 4 + 3]);
        const Eigen::Vector3d seen = q.normalized().conjugate() * (point - centre_now);
        ASSERT_GT(seen.z(), 0) << "the point lies ahead";
        const double miss_m = std::hypot(seen.x(), seen.y());  // off the new optical axis
        worst_miss_m = std::max(worst_miss_m, miss_m);
        smallest_miss_m = std::min(smallest_miss_m, miss_m);
      }
    }
    EXPECT_EQ(views, 8);
    if (fixate) {
      EXPECT_LT(worst_miss_m, 1e-5) << "float labels";
    } else {
      EXPECT_GT(smallest_miss_m, 0.01) << "a moved camera that keeps its heading";
    }
  }
}

}  // namespace
}  // namespace kestrel::data
