#include "trainer/eval/plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "trainer/util/atomic_file.h"

namespace kestrel::eval {
namespace {

const cv::Scalar kWhite(255, 255, 255);
const cv::Scalar kBlack(0, 0, 0);
const cv::Scalar kGrid(225, 225, 225);
// Colour-blind-safe (Okabe-Ito), BGR.
const cv::Scalar kBlue(178, 114, 0);
const cv::Scalar kOrange(0, 159, 230);
const cv::Scalar kGreen(115, 158, 0);
const cv::Scalar kVermillion(0, 94, 213);
const cv::Scalar kLightVermillion(170, 190, 245);
const cv::Scalar kGray(150, 150, 150);

constexpr int kFont = cv::FONT_HERSHEY_SIMPLEX;
constexpr double kTickScale = 0.45;
constexpr double kLabelScale = 0.55;
constexpr double kTitleScale = 0.7;

struct Range {
  double low = 0;
  double high = 1;
};

// About `target` round ticks (1, 2 or 5 times a power of ten) covering [low, high].
std::vector<double> Ticks(Range range, int target) {
  const double span = range.high - range.low;
  const double raw = span / target;
  const double power = std::pow(10.0, std::floor(std::log10(raw)));
  double step = power;
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    step = m * power;
    if (step >= raw) break;
  }
  std::vector<double> ticks;
  for (double t = std::ceil(range.low / step) * step; t <= range.high + 1e-9 * span; t += step) {
    ticks.push_back(std::abs(t) < 1e-12 * span ? 0.0 : t);
  }
  return ticks;
}

std::string TickText(double value, const std::vector<double>& ticks) {
  const double step = ticks.size() > 1 ? ticks[1] - ticks[0] : 1;
  const int decimals = std::max(0, int(std::ceil(-std::log10(step) - 1e-9)));
  char text[32];
  std::snprintf(text, sizeof(text), "%.*f", decimals, value);
  return text;
}

void Text(cv::Mat& canvas, const std::string& text, cv::Point anchor, double scale, const cv::Scalar& colour,
          double align_x = 0, double align_y = 0, int thickness = 1) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, kFont, scale, thickness, &baseline);
  const cv::Point origin(anchor.x - int(align_x * size.width), anchor.y + int((1 - align_y) * size.height));
  cv::putText(canvas, text, origin, kFont, scale, colour, thickness, cv::LINE_AA);
}

// Text turned 90 degrees counter-clockwise, centred on `centre` (y axis labels).
void VerticalText(cv::Mat& canvas, const std::string& text, cv::Point centre, double scale) {
  int baseline = 0;
  const cv::Size size = cv::getTextSize(text, kFont, scale, 1, &baseline);
  cv::Mat strip(size.height + baseline + 4, size.width + 4, CV_8UC3, kWhite);
  cv::putText(strip, text, cv::Point(2, size.height + 2), kFont, scale, kBlack, 1, cv::LINE_AA);
  cv::Mat turned;
  cv::rotate(strip, turned, cv::ROTATE_90_COUNTERCLOCKWISE);
  const cv::Rect place(centre.x - turned.cols / 2, centre.y - turned.rows / 2, turned.cols, turned.rows);
  turned.copyTo(canvas(place & cv::Rect(0, 0, canvas.cols, canvas.rows)));
}

// A plot area: data coordinates to pixels.
struct Axes {
  cv::Rect area;
  Range x;
  Range y;
  cv::Point2d Map(double u, double v) const {
    return cv::Point2d(area.x + (u - x.low) / (x.high - x.low) * area.width,
                       area.y + area.height - (v - y.low) / (y.high - y.low) * area.height);
  }
  // Drawing functions take integer points; 4 fractional bits keep lines smooth.
  cv::Point Pixel(double u, double v) const {
    const cv::Point2d p = Map(u, v);
    return cv::Point(int(std::lround(p.x * 16)), int(std::lround(p.y * 16)));
  }
};
constexpr int kShift = 4;

void DrawFrame(cv::Mat& canvas, const Axes& axes, const std::string& x_label, const std::string& y_label,
               const std::string& title) {
  const std::vector<double> x_ticks = Ticks(axes.x, 6);
  const std::vector<double> y_ticks = Ticks(axes.y, 5);
  for (double t : x_ticks) {
    const int px = int(std::lround(axes.Map(t, 0).x));
    cv::line(canvas, {px, axes.area.y}, {px, axes.area.br().y}, kGrid, 1);
    cv::line(canvas, {px, axes.area.br().y}, {px, axes.area.br().y + 5}, kBlack, 1);
    Text(canvas, TickText(t, x_ticks), {px, axes.area.br().y + 9}, kTickScale, kBlack, 0.5, 0);
  }
  int widest = 0;
  for (double t : y_ticks) {
    const int py = int(std::lround(axes.Map(0, t).y));
    cv::line(canvas, {axes.area.x, py}, {axes.area.br().x, py}, kGrid, 1);
    cv::line(canvas, {axes.area.x - 5, py}, {axes.area.x, py}, kBlack, 1);
    const std::string text = TickText(t, y_ticks);
    int baseline = 0;
    widest = std::max(widest, cv::getTextSize(text, kFont, kTickScale, 1, &baseline).width);
    Text(canvas, text, {axes.area.x - 9, py}, kTickScale, kBlack, 1, 0.5);
  }
  cv::rectangle(canvas, axes.area, kBlack, 1);
  Text(canvas, x_label, {axes.area.x + axes.area.width / 2, axes.area.br().y + 32}, kLabelScale, kBlack, 0.5, 0);
  VerticalText(canvas, y_label, {axes.area.x - widest - 26, axes.area.y + axes.area.height / 2}, kLabelScale);
  Text(canvas, title, {axes.area.x + axes.area.width / 2, axes.area.y - 12}, kLabelScale, kBlack, 0.5, 1);
}

struct LegendEntry {
  std::string label;
  cv::Scalar colour;
  bool line;  // a line sample, else a dot
};

void DrawLegend(cv::Mat& canvas, const Axes& axes, const std::vector<LegendEntry>& entries) {
  int widest = 0;
  for (const LegendEntry& entry : entries) {
    int baseline = 0;
    widest = std::max(widest, cv::getTextSize(entry.label, kFont, kTickScale, 1, &baseline).width);
  }
  const int row = 20;
  const cv::Rect box(axes.area.br().x - widest - 52, axes.area.y + 8, widest + 44, row * int(entries.size()) + 8);
  cv::rectangle(canvas, box, kWhite, cv::FILLED);
  cv::rectangle(canvas, box, kGray, 1);
  for (size_t i = 0; i < entries.size(); ++i) {
    const int y = box.y + 14 + row * int(i);
    if (entries[i].line) {
      cv::line(canvas, {box.x + 8, y}, {box.x + 30, y}, entries[i].colour, 2, cv::LINE_AA);
    } else {
      cv::circle(canvas, {box.x + 19, y}, 4, entries[i].colour, cv::FILLED, cv::LINE_AA);
    }
    Text(canvas, entries[i].label, {box.x + 36, y}, kTickScale, kBlack, 0, 0.5);
  }
}

// A curve through the finite values; NaN breaks it.
void DrawCurve(cv::Mat& canvas, const Axes& axes, const std::vector<double>& x, const std::vector<double>& y,
               const cv::Scalar& colour) {
  for (size_t i = 0; i < x.size(); ++i) {
    if (!std::isfinite(y[i])) continue;
    if (i > 0 && std::isfinite(y[i - 1])) {
      cv::line(canvas, axes.Pixel(x[i - 1], y[i - 1]), axes.Pixel(x[i], y[i]), colour, 2, cv::LINE_AA, kShift);
    }
    cv::circle(canvas, axes.Pixel(x[i], y[i]), 3 << kShift, colour, cv::FILLED, cv::LINE_AA, kShift);
  }
}

// Encoded in memory, then written atomically: a run killed while plotting keeps its last plot.
void Save(const cv::Mat& canvas, const std::filesystem::path& png) {
  std::vector<uchar> encoded;
  bool ok = false;
  try {
    ok = cv::imencode(".png", canvas, encoded);
  } catch (const cv::Exception& error) {
    throw std::runtime_error(png.string() + ": cannot encode the plot: " + error.what());
  }
  if (!ok) throw std::runtime_error(png.string() + ": cannot encode the plot");
  util::WriteFileAtomically(png, encoded.data(), encoded.size());
}

Range ZeroToMax(const std::vector<double>& values) {
  double high = 0;
  for (double v : values) {
    if (std::isfinite(v)) high = std::max(high, v);
  }
  return Range{0, high > 0 ? high * 1.08 : 1};
}

}  // namespace

void PlotErrorCurves(const std::vector<EpochErrors>& epochs, const std::filesystem::path& png,
                     const std::string& title) {
  if (epochs.empty()) throw std::invalid_argument("error curves: no epochs");
  std::vector<double> x;
  // Per split: position and orientation medians per epoch.
  struct Curve {
    const char* label;
    cv::Scalar colour;
    std::vector<double> position, orientation;
  };
  std::vector<Curve> curves = {{"train", kBlue, {}, {}}, {"validation", kGreen, {}, {}}, {"test", kOrange, {}, {}}};
  for (const EpochErrors& e : epochs) {
    x.push_back(e.epoch);
    curves[0].position.push_back(e.train_position_m);
    curves[0].orientation.push_back(e.train_orientation_deg);
    curves[1].position.push_back(e.val_position_m);
    curves[1].orientation.push_back(e.val_orientation_deg);
    curves[2].position.push_back(e.test_position_m);
    curves[2].orientation.push_back(e.test_orientation_deg);
  }
  std::vector<double> all_position, all_orientation;
  for (const Curve& c : curves) {
    all_position.insert(all_position.end(), c.position.begin(), c.position.end());
    all_orientation.insert(all_orientation.end(), c.orientation.begin(), c.orientation.end());
  }
  Range epoch_range{*std::min_element(x.begin(), x.end()), *std::max_element(x.begin(), x.end())};
  if (epoch_range.high == epoch_range.low) epoch_range = Range{epoch_range.low - 1, epoch_range.high + 1};
  cv::Mat canvas(520, 1240, CV_8UC3, kWhite);
  Text(canvas, title, {canvas.cols / 2, 14}, kTitleScale, kBlack, 0.5, 0, 2);
  const Axes position{cv::Rect(95, 80, 500, 360), epoch_range, ZeroToMax(all_position)};
  const Axes orientation{cv::Rect(715, 80, 500, 360), epoch_range, ZeroToMax(all_orientation)};
  DrawFrame(canvas, position, "epoch", "median position error (m)", "Position");
  DrawFrame(canvas, orientation, "epoch", "median orientation error (deg)", "Orientation");
  std::vector<LegendEntry> legend;
  for (const Curve& c : curves) {
    const bool measured = std::any_of(c.position.begin(), c.position.end(), [](double v) { return std::isfinite(v); });
    if (!measured) continue;  // a run without a validation split has no validation curve
    DrawCurve(canvas, position, x, c.position, c.colour);
    DrawCurve(canvas, orientation, x, c.orientation, c.colour);
    legend.push_back({c.label, c.colour, true});
  }
  DrawLegend(canvas, position, legend);
  DrawLegend(canvas, orientation, legend);
  Save(canvas, png);
}

void PlotTrajectory(const std::vector<geometry::CameraPose>& train, const std::vector<geometry::CameraPose>& test,
                    const std::vector<geometry::CameraPose>& predicted, const std::filesystem::path& png,
                    const std::string& title) {
  if (!predicted.empty() && predicted.size() != test.size()) {
    throw std::invalid_argument("trajectory plot: " + std::to_string(predicted.size()) + " predictions for " +
                                std::to_string(test.size()) + " test frames");
  }
  if (train.empty() && test.empty()) throw std::invalid_argument("trajectory plot: no poses");
  // Spread of the ground truth per world axis: the least spread one is up.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto* poses : {&train, &test}) {
    for (const geometry::CameraPose& pose : *poses) mean += pose.position;
  }
  mean /= double(train.size() + test.size());
  Eigen::Vector3d spread = Eigen::Vector3d::Zero();
  for (const auto* poses : {&train, &test}) {
    for (const geometry::CameraPose& pose : *poses) spread += (pose.position - mean).cwiseAbs2();
  }
  int up = 0;
  spread.minCoeff(&up);
  const int horizontal = up == 0 ? 1 : 0;
  const int vertical = up == 2 ? 1 : 2;

  Range h{std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  Range v = h;
  for (const auto* poses : {&train, &test, &predicted}) {
    for (const geometry::CameraPose& pose : *poses) {
      if (!pose.position.allFinite()) continue;
      h = Range{std::min(h.low, pose.position[horizontal]), std::max(h.high, pose.position[horizontal])};
      v = Range{std::min(v.low, pose.position[vertical]), std::max(v.high, pose.position[vertical])};
    }
  }
  const cv::Rect area(95, 70, 720, 720);
  // Equal metres per pixel on both axes, with a margin.
  const double half = 0.55 * std::max({h.high - h.low, v.high - v.low, 1e-3});
  const double hc = 0.5 * (h.low + h.high);
  const double vc = 0.5 * (v.low + v.high);
  const Axes axes{area, Range{hc - half, hc + half}, Range{vc - half, vc + half}};

  cv::Mat canvas(880, 860, CV_8UC3, kWhite);
  Text(canvas, title, {canvas.cols / 2, 14}, kTitleScale, kBlack, 0.5, 0, 2);
  const char* names[3] = {"x (m)", "y (m)", "z (m)"};
  DrawFrame(canvas, axes, names[horizontal], names[vertical],
            std::string("camera centres from above (") + "xyz"[up] + " up)");
  cv::Mat plot = canvas(area);
  const auto pixel = [&](const geometry::CameraPose& pose) {
    const cv::Point p = axes.Pixel(pose.position[horizontal], pose.position[vertical]);
    return cv::Point(p.x - (area.x << kShift), p.y - (area.y << kShift));
  };
  for (const geometry::CameraPose& pose : train) {
    cv::circle(plot, pixel(pose), 2 << kShift, kGray, cv::FILLED, cv::LINE_AA, kShift);
  }
  if (!predicted.empty()) {
    for (size_t i = 0; i < test.size(); ++i) {
      if (!predicted[i].position.allFinite()) continue;
      cv::line(plot, pixel(test[i]), pixel(predicted[i]), kLightVermillion, 1, cv::LINE_AA, kShift);
    }
  }
  for (const geometry::CameraPose& pose : test) {
    cv::circle(plot, pixel(pose), 3 << kShift, kGreen, cv::FILLED, cv::LINE_AA, kShift);
  }
  for (const geometry::CameraPose& pose : predicted) {
    if (pose.position.allFinite())
      cv::circle(plot, pixel(pose), 3 << kShift, kVermillion, cv::FILLED, cv::LINE_AA, kShift);
  }
  cv::rectangle(canvas, area, kBlack, 1);
  std::vector<LegendEntry> legend = {{"train ground truth", kGray, false}, {"test ground truth", kGreen, false}};
  if (!predicted.empty()) {
    legend.push_back({"prediction", kVermillion, false});
    legend.push_back({"truth to prediction", kLightVermillion, true});
  }
  DrawLegend(canvas, axes, legend);
  Save(canvas, png);
}

}  // namespace kestrel::eval
