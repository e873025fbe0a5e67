// Renders a scene through a pinhole camera by ray casting: exact intersections with the ground
// and the shapes, supersampling on a regular n x n grid inside each pixel, footprint-filtered
// procedural textures, sun light with cast shadows, sky and ground ambient light, haze with
// distance, and a sky with sun and clouds. Linear light, written out with a 2.2 gamma.
//
// Each pixel is a pure function of the scene, camera and pose, so the image (and the depth,
// RenderWithDepth) is bit-identical whatever the number of threads.
#ifndef KESTREL_TOOLS_SYNTH_RENDERER_H_
#define KESTREL_TOOLS_SYNTH_RENDERER_H_

#include <opencv2/core.hpp>

#include "tools/synth/camera.h"
#include "tools/synth/scene.h"
#include "trainer/geometry/pose.h"

namespace kestrel::synth {

struct RenderOptions {
  int supersample = 2;  // n: n x n rays per pixel
  int threads = 0;      // 0: std::thread::hardware_concurrency()
};

// An 8-bit BGR image (OpenCV's channel order) of camera.width x camera.height.
cv::Mat Render(const Scene& scene, const PinholeCamera& camera, const geometry::CameraPose& pose,
               const RenderOptions& options);

// The same image (bit for bit), and in *depth_m (when not null) each pixel's depth: CV_32F, the
// z-depth (along the optical axis, metres) of the first surface the ray through the pixel's
// centre hits, 0 where it hits none (the sky). With an odd supersample n the centre ray is one
// of the n x n; with an even n it is one more intersection per pixel (no shading, no shadow
// ray). Like the image, the depth does not depend on the thread count.
cv::Mat RenderWithDepth(const Scene& scene, const PinholeCamera& camera, const geometry::CameraPose& pose,
                        const RenderOptions& options, cv::Mat* depth_m);

}  // namespace kestrel::synth

#endif  // KESTREL_TOOLS_SYNTH_RENDERER_H_
