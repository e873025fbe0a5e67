#include "trainer/model_file/input_spec.h"

namespace kestrel::model_file {

fb::InputSpecT MakeInputSpec(const data::InputConfig& input) {
  const InputTransform transform = data::MakeInputTransform(input);
  fb::InputSpecT spec;
  spec.width = input.width;
  spec.height = input.height;
  spec.channels = input.Channels();
  spec.color_order = input.order == ChannelOrder::kGray  ? fb::ColorOrder::GRAY
                     : input.order == ChannelOrder::kBgr ? fb::ColorOrder::BGR
                                                         : fb::ColorOrder::RGB;
  spec.resize = transform.mode == ResizeMode::kCenterCrop ? fb::ResizeMode::CENTER_CROP : fb::ResizeMode::WHOLE_VIEW;
  spec.resize_shorter_side = transform.mode == ResizeMode::kCenterCrop ? transform.resize_shorter_side : 0;
  spec.resample = transform.resample == ResampleFilter::kAreaWhenReducing ? fb::ResampleFilter::AREA_WHEN_REDUCING
                                                                          : fb::ResampleFilter::BILINEAR;
  for (int c = 0; c < input.Channels(); ++c) {
    spec.pixel_multiplier_q16.push_back(transform.pixel_multiplier_q16[c]);
    spec.pixel_offset_q16.push_back(transform.pixel_offset_q16[c]);
    spec.mean.push_back(input.mean[size_t(c)]);
    spec.std.push_back(input.std_dev[size_t(c)]);
  }
  return spec;
}

}  // namespace kestrel::model_file
