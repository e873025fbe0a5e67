#include "trainer/integer_reference/golden.h"

#include <algorithm>
#include <cstring>
#include <random>
#include <set>
#include <stdexcept>

#include "kestrel/model.h"
#include "kestrel/schema/kestrel_golden_generated.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "trainer/integer_reference/recording_session.h"
#include "trainer/model_file/model_file.h"

namespace kestrel::integer_reference {
namespace {

constexpr uint32_t kGoldenFormatVersion = 1;

int64_t ElementCountOf(const fb::TensorT& t) {
  int64_t n = 1;
  for (int d : t.shape) n *= d;
  return n;
}

std::vector<uint8_t> Encode(const std::vector<int64_t>& values, fb::ElementType type) {
  const size_t bytes = ElementBytes(type);
  std::vector<uint8_t> out(values.size() * bytes);
  for (size_t i = 0; i < values.size(); ++i) {
    const int32_t v = static_cast<int32_t>(values[i]);
    if (bytes == 1) {
      out[i] = static_cast<uint8_t>(static_cast<int8_t>(v));
    } else if (bytes == 2) {
      const int16_t h = static_cast<int16_t>(v);
      std::memcpy(&out[2 * i], &h, 2);
    } else {
      std::memcpy(&out[4 * i], &v, 4);
    }
  }
  return out;
}

const fb::Model& VerifiedModel(const std::vector<uint8_t>& model_bytes) {
  flatbuffers::Verifier verifier(model_bytes.data(), model_bytes.size());
  if (!fb::VerifyModelBuffer(verifier)) throw std::runtime_error("golden: the model bytes are not a Kestrel model");
  return *fb::GetModel(model_bytes.data());
}

}  // namespace

Frame GoldenCamera::AsFrame() const {
  Frame frame;
  frame.pixels = bgr.data();
  frame.size_bytes = bgr.size();
  frame.width = width;
  frame.height = height;
  frame.stride_bytes = 3 * width;
  frame.format = PixelFormat::kBgr888;
  return frame;
}

GoldenSet MakeGolden(const std::vector<uint8_t>& model_bytes, HeadMode mode, int window,
                     const std::vector<std::vector<int8_t>>& inputs, const std::vector<std::string>& sources,
                     const std::vector<GoldenCamera>& cameras) {
  if (cameras.size() > inputs.size()) {
    throw std::invalid_argument("golden: " + std::to_string(cameras.size()) + " camera frames for " +
                                std::to_string(inputs.size()) + " inputs");
  }
  IntegerReference reference(model_bytes, mode, window);
  const fb::ModelT& model = reference.model();
  GoldenSet golden;
  golden.model_weights_crc32 = model.weights_crc32;
  golden.mode = mode;
  golden.window = reference.window();
  // A concat's inputs are channel slices of its output: storing the output covers them.
  std::set<int> concat_inputs;
  for (const auto* ops : {&model.backbone, &model.head_recurrent, &model.head_readout}) {
    for (const auto& op : *ops) {
      if (op->options.type == fb::OperatorOptions::ConcatOptions)
        concat_inputs.insert(op->inputs.begin(), op->inputs.end());
    }
  }
  for (size_t f = 0; f < inputs.size(); ++f) {
    GoldenFrame frame;
    frame.input = inputs[f];
    if (f < cameras.size()) frame.camera = cameras[f];
    frame.pose = reference.Push(inputs[f]);
    frame.source = f < sources.size() ? sources[f] : "";
    for (size_t i = 0; i < model.tensors.size(); ++i) {
      const int index = static_cast<int>(i);
      if (model.tensors[i]->buffer != 0 || index == model.input_tensor || concat_inputs.count(index)) continue;
      const std::vector<int64_t>& values = reference.tensor(index);
      if (static_cast<int64_t>(values.size()) == ElementCountOf(*model.tensors[i])) frame.tensors[index] = values;
    }
    golden.frames.push_back(std::move(frame));
  }
  return golden;
}

std::vector<std::vector<int8_t>> DeterministicInputs(const std::vector<uint8_t>& model_bytes, int frames,
                                                     uint32_t seed) {
  if (frames < 0) throw std::invalid_argument("golden: frames must not be negative, got " + std::to_string(frames));
  const fb::Model* model = &VerifiedModel(model_bytes);
  if (model->tensors() == nullptr || model->input_tensor() < 0 ||
      static_cast<uint32_t>(model->input_tensor()) >= model->tensors()->size()) {
    throw std::runtime_error("golden: the model has no input tensor");
  }
  const size_t size = TensorBytes(*model->tensors()->Get(static_cast<uint32_t>(model->input_tensor())));
  std::mt19937 random(seed);
  std::vector<std::vector<int8_t>> inputs(static_cast<size_t>(frames), std::vector<int8_t>(size));
  for (std::vector<int8_t>& input : inputs) {
    for (int8_t& value : input) value = static_cast<int8_t>(static_cast<uint8_t>(random() >> 24));
  }
  return inputs;
}

GoldenCamera DeterministicCamera(const std::vector<uint8_t>& model_bytes, uint32_t seed) {
  const fb::InputSpec* spec = VerifiedModel(model_bytes).input();
  if (spec == nullptr) throw std::runtime_error("golden: the model has no input spec");
  GoldenCamera camera;
  camera.width = 3 * spec->width() + 1;
  camera.height = 2 * spec->height() + 3;
  camera.bgr.resize(size_t(camera.width) * size_t(camera.height) * 3);
  std::mt19937 random(seed);
  for (uint8_t& value : camera.bgr) value = static_cast<uint8_t>(random() >> 24);
  return camera;
}

GoldenSet MakeDeterministicGolden(const std::vector<uint8_t>& model_bytes, HeadMode mode, int window, int frames,
                                  uint32_t seed) {
  std::vector<std::string> sources;
  for (int f = 0; f < frames; ++f)
    sources.push_back("mt19937 seed " + std::to_string(seed) + " frame " + std::to_string(f));
  std::vector<std::vector<int8_t>> inputs = DeterministicInputs(model_bytes, frames, seed);
  std::vector<GoldenCamera> cameras;
  if (frames > 0) {
    cameras.push_back(DeterministicCamera(model_bytes, seed));
    const model_file::AlignedBytes aligned(model_bytes);
    Model model;
    const Status loaded = model.Load(aligned.data(), aligned.size());
    if (!loaded.ok()) throw std::runtime_error(std::string("golden: the model does not load: ") + loaded.message());
    const Status status =
        Preprocess(cameras[0].AsFrame(), ModelInputTransform(model), CropOffset(), inputs[0].data(), inputs[0].size());
    if (!status.ok())
      throw std::runtime_error(std::string("golden: preprocessing the camera frame: ") + status.message());
    sources[0] = "mt19937 seed " + std::to_string(seed) + " camera frame " + std::to_string(cameras[0].width) + "x" +
                 std::to_string(cameras[0].height) + " through the model's input spec";
  }
  return MakeGolden(model_bytes, mode, window, inputs, sources, cameras);
}

std::vector<uint8_t> SerializeGolden(const GoldenSet& golden, const std::vector<uint8_t>& model_bytes) {
  const fb::Model* model = &VerifiedModel(model_bytes);
  fb::GoldenT g;
  g.format_version = kGoldenFormatVersion;
  g.model_weights_crc32 = golden.model_weights_crc32;
  g.head_mode =
      golden.mode == HeadMode::kCarriedState ? fb::GoldenHeadMode::CARRIED_STATE : fb::GoldenHeadMode::SLIDING_WINDOW;
  g.window = golden.window;
  for (const GoldenFrame& frame : golden.frames) {
    auto f = std::make_unique<fb::GoldenFrameT>();
    f->input = frame.input;
    f->pose.assign(frame.pose.begin(), frame.pose.end());
    f->source = frame.source;
    if (!frame.camera.empty()) {
      f->camera_width = frame.camera.width;
      f->camera_height = frame.camera.height;
      f->camera_bgr = frame.camera.bgr;
    }
    for (const auto& [index, values] : frame.tensors) {
      auto t = std::make_unique<fb::TensorValuesT>();
      t->tensor = index;
      t->data = Encode(values, model->tensors()->Get(index)->type());
      f->tensors.push_back(std::move(t));
    }
    g.frames.push_back(std::move(f));
  }
  flatbuffers::FlatBufferBuilder builder;
  builder.Finish(fb::Golden::Pack(builder, &g), fb::GoldenIdentifier());
  return {builder.GetBufferPointer(), builder.GetBufferPointer() + builder.GetSize()};
}

GoldenSet ParseGolden(const std::vector<uint8_t>& bytes, const std::vector<uint8_t>& model_bytes) {
  flatbuffers::Verifier verifier(bytes.data(), bytes.size());
  if (!fb::VerifyGoldenBuffer(verifier)) throw std::runtime_error("golden: the bytes are not a Kestrel golden file");
  flatbuffers::Verifier model_verifier(model_bytes.data(), model_bytes.size());
  if (!fb::VerifyModelBuffer(model_verifier))
    throw std::runtime_error("golden: the model bytes are not a Kestrel model");
  const fb::Golden* g = fb::GetGolden(bytes.data());
  const fb::Model* model = fb::GetModel(model_bytes.data());
  if (g->format_version() != kGoldenFormatVersion) {
    throw std::runtime_error("golden: format version " + std::to_string(g->format_version()) + ", this build reads " +
                             std::to_string(kGoldenFormatVersion));
  }
  if (g->model_weights_crc32() != model->weights_crc32()) {
    throw std::runtime_error("golden: the vectors belong to a model with weights CRC " +
                             std::to_string(g->model_weights_crc32()) + ", this model's is " +
                             std::to_string(model->weights_crc32()));
  }
  GoldenSet golden;
  golden.model_weights_crc32 = g->model_weights_crc32();
  golden.mode =
      g->head_mode() == fb::GoldenHeadMode::CARRIED_STATE ? HeadMode::kCarriedState : HeadMode::kSlidingWindow;
  golden.window = g->window();
  if (g->frames() == nullptr) return golden;
  const uint32_t tensor_count = model->tensors() ? model->tensors()->size() : 0;
  for (const fb::GoldenFrame* f : *g->frames()) {
    GoldenFrame frame;
    if (f->input()) frame.input.assign(f->input()->begin(), f->input()->end());
    if (!f->pose() || f->pose()->size() != 7) throw std::runtime_error("golden: a frame lacks its 7 pose values");
    for (uint32_t i = 0; i < 7; ++i) frame.pose[i] = f->pose()->Get(i);
    if (f->source()) frame.source = f->source()->str();
    if (f->camera_bgr() != nullptr) {
      const int64_t width = f->camera_width(), height = f->camera_height();
      if (width < 1 || height < 1 || width > kMaxImageSide || height > kMaxImageSide ||
          int64_t(f->camera_bgr()->size()) != width * height * 3) {
        throw std::runtime_error("golden: frame " + std::to_string(golden.frames.size()) + "'s camera frame is " +
                                 std::to_string(width) + "x" + std::to_string(height) + " with " +
                                 std::to_string(f->camera_bgr()->size()) + " bytes, expected 3 per pixel");
      }
      frame.camera.width = int32_t(width);
      frame.camera.height = int32_t(height);
      frame.camera.bgr.assign(f->camera_bgr()->begin(), f->camera_bgr()->end());
    }
    if (f->tensors()) {
      for (const fb::TensorValues* t : *f->tensors()) {
        if (t->tensor() < 0 || static_cast<uint32_t>(t->tensor()) >= tensor_count || !t->data()) {
          throw std::runtime_error("golden: tensor index " + std::to_string(t->tensor()) + " is not in the model");
        }
        const fb::Tensor& def = *model->tensors()->Get(t->tensor());
        if (t->data()->size() != TensorBytes(def)) {
          throw std::runtime_error("golden: tensor " + std::to_string(t->tensor()) + " holds " +
                                   std::to_string(t->data()->size()) + " bytes, its shape needs " +
                                   std::to_string(TensorBytes(def)));
        }
        frame.tensors[t->tensor()] = ReadTensorValues(def, t->data()->data(), 0);
      }
    }
    golden.frames.push_back(std::move(frame));
  }
  return golden;
}

GoldenReplay ReplayGolden(const std::vector<uint8_t>& model_bytes, const GoldenSet& golden,
                          kernels::KernelChoice kernels, WorkerPool* workers) {
  RecordingSession session(model_bytes, golden.mode, golden.window, kernels, workers);
  if (session.model().fb().weights_crc32() != golden.model_weights_crc32) {
    throw std::runtime_error("golden replay: the golden vectors belong to another model (weights CRC differs)");
  }
  GoldenReplay replay;
  replay.kernels = session.kernel_table().name;
  for (size_t f = 0; f < golden.frames.size(); ++f) {
    const GoldenFrame& frame = golden.frames[f];
    const std::array<int32_t, 7> pose =
        frame.camera.empty() ? session.Push(frame.input) : session.PushFrame(frame.camera.AsFrame());
    auto compare = [&](const std::string& what, int64_t expected, int64_t actual) {
      ++replay.compared_values;
      if (expected == actual) return;
      ++replay.mismatched_values;
      replay.max_abs_diff = std::max(replay.max_abs_diff, expected > actual ? expected - actual : actual - expected);
      if (replay.first_mismatch.empty()) {
        replay.first_mismatch = "frame " + std::to_string(f) + ", " + what + ": golden " + std::to_string(expected) +
                                ", runtime " + std::to_string(actual);
      }
    };
    if (!frame.camera.empty()) {
      // What the model's InputSpec made of the camera frame against what the maker's did.
      const std::vector<int64_t>& input = session.tensors().at(session.model().input_tensor());
      if (input.size() != frame.input.size()) {
        throw std::runtime_error("golden replay: frame " + std::to_string(f) + " stores " +
                                 std::to_string(frame.input.size()) + " input values, the model's input has " +
                                 std::to_string(input.size()));
      }
      for (size_t e = 0; e < input.size(); ++e) {
        compare("input tensor (the model's InputSpec on the camera frame) element " + std::to_string(e), frame.input[e],
                input[e]);
      }
    }
    for (const auto& [index, expected] : frame.tensors) {
      const fb::Tensor& t = session.model().tensor(index);
      const std::string name = "tensor '" + std::string(t.name() ? t.name()->c_str() : "?") + "'";
      const auto found = session.tensors().find(index);
      if (found == session.tensors().end() || found->second.size() != expected.size()) {
        replay.mismatched_values += static_cast<int64_t>(expected.size());
        if (replay.first_mismatch.empty()) {
          replay.first_mismatch = "frame " + std::to_string(f) + ", " + name + " was not written";
        }
        continue;
      }
      for (size_t e = 0; e < expected.size(); ++e) {
        compare(name + " element " + std::to_string(e), expected[e], found->second[e]);
      }
    }
    for (int i = 0; i < 7; ++i) compare("pose value " + std::to_string(i), frame.pose[i], pose[i]);
    ++replay.frames;
  }
  return replay;
}

}  // namespace kestrel::integer_reference
