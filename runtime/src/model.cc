#include "kestrel/model.h"

#include "check_support.h"
#include "kestrel/crc32.h"
#include "kestrel/schema/kestrel_model_generated.h"
#include "model_verifier.h"
#include "ops/operator.h"

namespace kestrel {

const char* StageName(Stage stage) {
  switch (stage) {
    case Stage::kBackbone:
      return "backbone";
    case Stage::kRecurrent:
      return "head_recurrent";
    case Stage::kReadout:
      return "head_readout";
  }
  return "unknown stage";
}

const char* OperatorTypeName(fb::OperatorOptions type) {
  if (type == fb::OperatorOptions::NONE) return "NONE";
  const ops::OperatorDef* def = ops::OperatorDefOf(type);
  return def != nullptr ? def->name : "unknown";
}

size_t ElementBytes(fb::ElementType type) {
  switch (type) {
    case fb::ElementType::INT8:
      return 1;
    case fb::ElementType::INT16:
      return 2;
    case fb::ElementType::INT32:
      return 4;
  }
  return 0;
}

int64_t ElementCount(const fb::Tensor& tensor) {
  int64_t count = 1;
  for (const int32_t dim : *tensor.shape()) count *= dim;
  return count;
}

size_t TensorBytes(const fb::Tensor& tensor) {
  return static_cast<size_t>(ElementCount(tensor)) * ElementBytes(tensor.type());
}

int32_t Model::tensor_count() const { return static_cast<int32_t>(model_->tensors()->size()); }

const fb::Tensor& Model::tensor(int32_t index) const { return *model_->tensors()->Get(static_cast<uint32_t>(index)); }

int32_t Model::input_tensor() const { return model_->input_tensor(); }
int32_t Model::feature_tensor() const { return model_->feature_tensor(); }
int32_t Model::output_tensor() const { return model_->output_tensor(); }

Status Model::Load(const uint8_t* data, size_t size, const LoadOptions& options) {
  data_ = nullptr;
  size_ = 0;
  model_ = nullptr;
  const fb::Model* model = nullptr;
  KESTREL_RETURN_IF_ERROR(VerifyModel(data, size, options, &model));
  data_ = data;
  size_ = size;
  model_ = model;
  return Status::Ok();
}

const uint8_t* Model::constant_data(int32_t index) const {
  const uint32_t buffer = tensor(index).buffer();
  if (buffer == 0) return nullptr;
  return model_->buffers()->Get(buffer)->data()->data();
}

int32_t Model::operator_count(Stage stage) const {
  const auto* list = check::OperatorList(*model_, stage);
  return list == nullptr ? 0 : static_cast<int32_t>(list->size());
}

const fb::Operator& Model::op(Stage stage, int32_t index) const {
  return *check::OperatorList(*model_, stage)->Get(static_cast<uint32_t>(index));
}

uint32_t Model::ComputeWeightsCrc() const { return WeightsCrc(*model_); }

bool Model::ComputeFileCrc(uint32_t* crc) const {
  const uint8_t* field = FileCrcField(data_);
  if (field == nullptr) return false;
  *crc = FileCrc32(data_, size_, static_cast<size_t>(field - data_));
  return true;
}

IntegrityCoverage Model::integrity_coverage() const {
  return model_->file_crc32().has_value() ? IntegrityCoverage::kWholeFile : IntegrityCoverage::kWeightsOnly;
}

const char* IntegrityCoverageName(IntegrityCoverage coverage) {
  switch (coverage) {
    case IntegrityCoverage::kWholeFile:
      return "whole file";
    case IntegrityCoverage::kWeightsOnly:
      return "weights only";
  }
  return "unknown";
}

uint32_t FileCrc32(const uint8_t* data, size_t size, size_t field_offset) {
  static constexpr uint8_t kZeros[4] = {0, 0, 0, 0};
  uint32_t crc = Crc32(data, field_offset);
  crc = Crc32(kZeros, sizeof(kZeros), crc);
  return Crc32(data + field_offset + sizeof(kZeros), size - field_offset - sizeof(kZeros), crc);
}

PoseVariances Model::pose_variances() const {
  PoseVariances v;
  const fb::PoseCovariance* covariance = model_ != nullptr ? model_->pose_covariance() : nullptr;
  if (covariance == nullptr) return v;  // verified: when present, both lists hold 3 finite values
  v.known = true;
  for (uint32_t i = 0; i < 3; ++i) {
    v.position[i] = covariance->position_variance()->Get(i);
    v.orientation[i] = covariance->orientation_variance()->Get(i);
  }
  v.held_out_frames = covariance->held_out_frames();
  return v;
}

Status Model::Reverify() const {
  if (model_ == nullptr) return Status::Error(StatusCode::kInvalidArgument, "model: not loaded");
  const fb::Model* root = nullptr;
  KESTREL_RETURN_IF_ERROR(VerifyModel(data_, size_, LoadOptions(), &root));
  if (root != model_) {
    return Status::Error(StatusCode::kInvalidModel, "model: the root table moved since Load (its offset changed)");
  }
  return Status::Ok();
}

InputTransform ModelInputTransform(const Model& model) {
  const fb::InputSpec& spec = *model.fb().input();
  InputTransform t;
  t.width = spec.width();
  t.height = spec.height();
  switch (spec.color_order()) {
    case fb::ColorOrder::RGB:
      t.order = ChannelOrder::kRgb;
      break;
    case fb::ColorOrder::BGR:
      t.order = ChannelOrder::kBgr;
      break;
    case fb::ColorOrder::GRAY:
      t.order = ChannelOrder::kGray;
      break;
  }
  t.mode = spec.resize() == fb::ResizeMode::CENTER_CROP ? ResizeMode::kCenterCrop : ResizeMode::kWholeView;
  t.resize_shorter_side = spec.resize_shorter_side();
  switch (spec.resample()) {
    case fb::ResampleFilter::BILINEAR:
      t.resample = ResampleFilter::kBilinear;
      break;
    case fb::ResampleFilter::AREA_WHEN_REDUCING:
      t.resample = ResampleFilter::kAreaWhenReducing;
      break;
  }
  for (uint32_t c = 0; c < spec.pixel_multiplier_q16()->size(); ++c) {
    t.pixel_multiplier_q16[c] = spec.pixel_multiplier_q16()->Get(c);
    t.pixel_offset_q16[c] = spec.pixel_offset_q16()->Get(c);
  }
  return t;
}

}  // namespace kestrel
