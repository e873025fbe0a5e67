#include "tools/synth/renderer.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "tools/synth/pattern.h"

namespace kestrel::synth {
namespace {

using Eigen::Vector3f;

// cos of the sun's angular radius (0.27 degrees).
constexpr float kSunDiscCos = 0.999989f;

Vector3f Sky(const Environment& env, const Vector3f& d, float footprint_per_metre) {
  Vector3f sky = Mix(env.sky_horizon, env.sky_zenith, std::pow(std::max(d.z(), 0.0f), 0.45f));
  if (d.z() > 0.01f && env.cloud_cover > 0.0f) {
    // Clouds: fractal noise on a flat layer, thinned by the cover and faded towards the horizon.
    const float t = env.cloud_height / d.z();
    const float n = Fbm(t * d.x(), t * d.y(), 1500.0f, 5, t * footprint_per_metre, env.cloud_seed);
    const float density =
        SmoothStep(1.0f - env.cloud_cover, 1.3f - env.cloud_cover, n) * SmoothStep(0.01f, 0.15f, d.z());
    const Vector3f cloud = Mix(env.sky_horizon, Vector3f::Constant(0.95f), 0.6f + 0.4f * n);
    sky = Mix(sky, cloud, density);
  }
  const float s = std::max(d.dot(env.sun_direction), 0.0f);
  if (s > kSunDiscCos) return env.sun_radiance * 5.0f;
  return sky + env.sun_radiance * (0.06f * std::pow(s, 6.0f) + 0.25f * std::pow(s, 300.0f));
}

// The light arriving along `ray`; *distance (when asked for) gets the first hit's distance along
// the ray, 0 for the sky.
Vector3f Radiance(const Scene& scene, const Ray& ray, float footprint_per_metre, float* distance) {
  const Environment& env = scene.environment;
  SurfaceHit hit;
  const bool found = scene.Intersect(ray, kInfinity, &hit);
  if (distance != nullptr) *distance = found ? hit.t : 0.0f;
  if (!found) return Sky(env, ray.direction, footprint_per_metre);
  const Vector3f p = ray.origin + hit.t * ray.direction;
  const Vector3f& n = hit.normal;
  // The sample's footprint grows with distance and, stretched, at grazing angles.
  const float footprint = hit.t * footprint_per_metre / std::max(std::abs(n.dot(ray.direction)), 0.25f);
  const Vector3f albedo = hit.material == kGroundMaterial ? GroundAlbedo(scene.ground, p.x(), p.y(), footprint)
                                                          : Albedo(scene.material(hit.material), hit, footprint);
  Vector3f light = env.sky_ambient * (0.5f + 0.5f * n.z()) + env.ground_bounce * (0.5f - 0.5f * n.z());
  const float n_dot_l = n.dot(env.sun_direction);
  if (n_dot_l > 0.0f) {
    // Start the shadow ray just off the surface, beyond the float error of p.
    const Ray shadow(p + n * (2e-3f + 2e-6f * hit.t), env.sun_direction);
    if (!scene.Occluded(shadow, kInfinity)) light += env.sun_radiance * n_dot_l;
  }
  const float haze = 1.0f - std::exp(-hit.t / env.visibility);
  return Mix(albedo.cwiseProduct(light), env.sky_horizon, haze);
}

uint8_t Encode(float linear) { return static_cast<uint8_t>(255.0f * std::pow(Saturate(linear), 1.0f / 2.2f) + 0.5f); }

}  // namespace

cv::Mat RenderWithDepth(const Scene& scene, const PinholeCamera& camera, const geometry::CameraPose& pose,
                        const RenderOptions& options, cv::Mat* depth_m) {
  if (options.supersample < 1 || options.supersample > 16) {
    throw std::invalid_argument("supersample " + std::to_string(options.supersample) + ": must be 1 to 16");
  }
  cv::Mat image(camera.height, camera.width, CV_8UC3);
  if (depth_m != nullptr) depth_m->create(camera.height, camera.width, CV_32F);
  const Eigen::Matrix3d rotation = pose.orientation.normalized().toRotationMatrix();
  const Vector3f origin = pose.position.cast<float>();
  const int n = options.supersample;
  const float footprint_per_metre = static_cast<float>(1.0 / (std::max(camera.fx, camera.fy) * n));
  const float weight = 1.0f / static_cast<float>(n * n);
  // An odd n has a sample on the pixel centre, whose hit gives the depth; an even n casts one
  // more ray (intersection only, no shading) through the centre.
  const int centre_sample = n % 2 == 1 ? (n / 2) * n + n / 2 : -1;

  const auto render_row = [&](int y) {
    auto* out = image.ptr<uint8_t>(y);
    float* depth_row = depth_m != nullptr ? depth_m->ptr<float>(y) : nullptr;
    for (int x = 0; x < camera.width; ++x) {
      Vector3f sum = Vector3f::Zero();
      float centre_distance = 0.0f;
      for (int sy = 0; sy < n; ++sy) {
        for (int sx = 0; sx < n; ++sx) {
          // Sample (sx, sy) of the n x n grid over the pixel's square.
          const double u = x + (sx + 0.5) / n - 0.5;
          const double v = y + (sy + 0.5) / n - 0.5;
          const Vector3f direction = (rotation * camera.DirectionThrough(u, v)).normalized().cast<float>();
          const bool centre = depth_row != nullptr && sy * n + sx == centre_sample;
          sum += Radiance(scene, Ray(origin, direction), footprint_per_metre, centre ? &centre_distance : nullptr);
        }
      }
      if (depth_row != nullptr) {
        // z-depth: the distance along the unit ray times the ray's cosine to the optical axis,
        // 1 / |(u - cx) / fx, (v - cy) / fy, 1)|.
        const Eigen::Vector3d through = camera.DirectionThrough(x, y);
        if (centre_sample < 0) {
          const Ray ray(origin, (rotation * through).normalized().cast<float>());
          SurfaceHit hit;
          centre_distance = scene.Intersect(ray, kInfinity, &hit) ? hit.t : 0.0f;
        }
        depth_row[x] = static_cast<float>(centre_distance / through.norm());
      }
      sum *= weight;
      out[3 * x + 0] = Encode(sum.z());
      out[3 * x + 1] = Encode(sum.y());
      out[3 * x + 2] = Encode(sum.x());
    }
  };

  int threads = options.threads > 0 ? options.threads : static_cast<int>(std::thread::hardware_concurrency());
  threads = std::clamp(threads, 1, camera.height);
  std::atomic<int> next_row{0};
  const auto work = [&] {
    for (int y = next_row++; y < camera.height; y = next_row++) render_row(y);
  };
  std::vector<std::thread> pool;
  for (int i = 1; i < threads; ++i) pool.emplace_back(work);
  work();
  for (std::thread& t : pool) t.join();
  return image;
}

cv::Mat Render(const Scene& scene, const PinholeCamera& camera, const geometry::CameraPose& pose,
               const RenderOptions& options) {
  return RenderWithDepth(scene, camera, pose, options, nullptr);
}

}  // namespace kestrel::synth
