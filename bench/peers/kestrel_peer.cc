#include "bench/peers/kestrel_peer.h"

#include <cstring>

#include "trainer/model_file/model_file.h"
#include "trainer/onnx/onnx_export.h"

#include "kestrel/schema/kestrel_model_generated.h"
#include "tools/host/kernel_choice.h"
#include "tools/host/timing.h"

namespace kestrel::peers {
namespace {

SessionOptions CarriedState(kernels::KernelChoice kernels, WorkerPool* workers) {
  SessionOptions options;
  options.head_mode = HeadMode::kCarriedState;
  options.kernels = kernels;
  options.workers = workers;
  return options;
}

float Dequantize(const fb::Tensor& t, int32_t q) {
  return t.quantization()->scale()->Get(0) * static_cast<float>(q - t.quantization()->zero_point()->Get(0));
}

}  // namespace

KestrelPeer::KestrelPeer(const std::string& model_path, kernels::KernelChoice kernels, int threads,
                         std::vector<int8_t> input, std::string name)
    : workers_(host::MakeWorkers(threads)),
      session_(model_file::ReadFileAligned(model_path), CarriedState(kernels, workers_.get()), model_path),
      input_(std::move(input)),
      name_(std::move(name)) {
  details_ = std::string("kernels ") + session_.session().kernel_table().name + ", " + std::to_string(threads) +
             (threads == 1 ? " thread" : " threads") + ", Session::PushInput (carried state, reset per frame)";
}

std::vector<double> KestrelPeer::Time(int frames) {
  std::vector<double> ms;
  Pose pose;
  for (int f = 0; f < frames; ++f) {
    session_.session().Reset();
    const double start = host::NowMs();
    host::CheckStatus(session_.session().PushInput(input_.data(), input_.size(), &pose), "kestrel push");
    ms.push_back(host::NowMs() - start);
  }
  return ms;
}

// (Tensors are read while the frame runs: after it the planner may have reused their memory.)
Tensors KestrelPeer::Outputs() {
  const Model& model = session_.model();
  const std::map<int32_t, std::vector<int8_t>> int8 = Int8Tensors();
  Tensors tensors;
  Tensor& p = tensors["pose"];
  p.dims = {1, 7};
  p.values.assign(last_pose_.position, last_pose_.position + 3);
  p.values.insert(p.values.end(), last_pose_.orientation, last_pose_.orientation + 4);
  const fb::Tensor& feature = model.tensor(model.feature_tensor());
  Tensor& f = tensors["feature"];
  f.dims = {1, ElementCount(feature)};
  for (const int8_t q : int8.at(model.feature_tensor())) f.values.push_back(Dequantize(feature, q));
  return tensors;
}

std::map<int32_t, std::vector<int8_t>> KestrelPeer::Int8Tensors() {
  struct Capture {
    const Model* model;
    std::map<int32_t, std::vector<int8_t>> tensors;
  } capture{&session_.model(), {}};
  OperatorObserver observer;
  observer.context = &capture;
  observer.after_operator = [](void* context, Stage, int32_t, int32_t index, const void* data, int32_t pixel_stride) {
    auto* c = static_cast<Capture*>(context);
    const fb::Tensor& t = c->model->tensor(index);
    if (t.type() != fb::ElementType::INT8) return;
    const auto* values = static_cast<const int8_t*>(data);
    std::vector<int8_t>& out = c->tensors[index];
    if (t.shape()->size() != 4) {
      out.assign(values, values + ElementCount(t));
      return;
    }
    const int32_t h = t.shape()->Get(1), w = t.shape()->Get(2), channels = t.shape()->Get(3);
    out.resize(size_t(h) * w * channels);
    for (int32_t y = 0; y < h; ++y)
      for (int32_t x = 0; x < w; ++x)
        for (int32_t ch = 0; ch < channels; ++ch)
          out[(size_t(ch) * h + y) * w + x] = values[size_t(y * w + x) * size_t(pixel_stride) + size_t(ch)];
  };
  Session& session = session_.session();
  session.set_observer(observer);
  session.Reset();
  const Status status = session.PushInput(input_.data(), input_.size(), &last_pose_);
  session.set_observer(OperatorObserver());
  host::CheckStatus(status, "kestrel push");
  return capture.tensors;
}

std::vector<int8_t> KestrelInputTensor(const std::string& model_path, const Frame& frame) {
  SessionOptions options;
  options.head_mode = HeadMode::kCarriedState;
  host::HostSession host_session(model_file::ReadFileAligned(model_path), options, model_path);
  struct Capture {
    const Interpreter* interpreter;
    int32_t tensor;
    size_t bytes;
    std::vector<int8_t> values;
  } capture{&host_session.session().interpreter(),
            host_session.model().input_tensor(),
            TensorBytes(host_session.model().tensor(host_session.model().input_tensor())),
            {}};
  OperatorObserver observer;
  observer.context = &capture;
  observer.before_operator = [](void* context, Stage stage, int32_t index) {
    auto* c = static_cast<Capture*>(context);
    if (stage != Stage::kBackbone || index != 0) return;
    const auto* data = reinterpret_cast<const int8_t*>(c->interpreter->tensor_data(c->tensor));
    c->values.assign(data, data + c->bytes);
  };
  host_session.session().set_observer(observer);
  Pose pose;
  host::CheckStatus(host_session.session().Push(frame, &pose), "kestrel push");
  return capture.values;
}

PeerInput MakePeerInput(const Model& model, const std::vector<int8_t>& q) {
  const fb::Tensor& t = model.tensor(model.input_tensor());
  const int64_t h = t.shape()->Get(1), w = t.shape()->Get(2), c = t.shape()->Get(3);
  const float scale = t.quantization()->scale()->Get(0);
  const int32_t zero_point = t.quantization()->zero_point()->Get(0);
  PeerInput input;
  input.image.dims = {1, c, h, w};
  input.image.values.resize(size_t(c * h * w));
  for (int64_t y = 0; y < h; ++y)
    for (int64_t x = 0; x < w; ++x)
      for (int64_t ch = 0; ch < c; ++ch) {
        input.image.values[size_t((ch * h + y) * w + x)] =
            scale * static_cast<float>(q[size_t((y * w + x) * c + ch)] - zero_point);
      }
  const std::vector<std::string> names = onnx_export::OnnxTensorNames(model);
  for (int32_t i = 0; i < model.tensor_count(); ++i) {
    const fb::Tensor& s = model.tensor(i);
    if (!s.is_state()) continue;
    input.state[names[size_t(i)]] = {{1, ElementCount(s)}, std::vector<float>(size_t(ElementCount(s)), 0.0f)};
  }
  return input;
}

}  // namespace kestrel::peers
