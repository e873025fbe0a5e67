// The synthetic renderer: geometry (perspective, occlusion, the roll of the rotation
// augmentation and the homography of a turned camera checked by pixels), determinism across
// thread counts, the BVH against a brute-force scan, and the depth (z-depth of known geometry,
// thread-count invariance, the depth warp of a moved and turned camera).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "tools/synth/camera.h"
#include "tools/synth/city.h"
#include "tools/synth/flight.h"
#include "tools/synth/random.h"
#include "tools/synth/renderer.h"
#include "tools/synth/scene.h"
#include "trainer/data/view_synthesis.h"
#include "trainer/geometry/pose.h"

namespace kestrel::synth {
namespace {

using Eigen::Vector3d;
using Eigen::Vector3f;

constexpr double kDeg = M_PI / 180.0;

geometry::CameraPose Pose(const Vector3d& position, double yaw_deg, double pitch_deg, double roll_deg) {
  geometry::CameraPose pose;
  pose.position = position;
  pose.orientation = CameraAttitude(yaw_deg * kDeg, pitch_deg * kDeg, roll_deg * kDeg);
  return pose;
}

// A plain grey ground under a clear sky, no haze, and light that is the same from every
// direction (sky light (1 + n_z) / 2 plus ground light (1 - n_z) / 2, no sun): a marker's
// pixels show its coverage, not its shading.
Scene MarkerScene() {
  Scene scene;
  scene.ground.blocks_per_side = 1;
  scene.ground.half_size = 1e6f;  // the whole ground is one block of plain lot
  scene.ground.block_pitch = 2e6f;
  scene.ground.road_width = 0.0f;
  scene.ground.sidewalk_width = 0.0f;
  scene.ground.uses = {BlockUse::kBuildings};
  scene.ground.lot = Vector3f::Constant(0.2f);
  scene.environment.cloud_cover = 0.0f;
  scene.environment.visibility = 1e9f;
  scene.environment.sun_radiance = Vector3f::Zero();
  scene.environment.sky_ambient = Vector3f::Ones();
  scene.environment.ground_bounce = Vector3f::Ones();
  return scene;
}

int Colour(Scene* scene, const Vector3f& albedo) {
  Material m;
  m.colours[0] = albedo;
  m.roughness = 0.0f;
  return scene->AddMaterial(m);
}

// The centroid of the pixels whose red channel dominates (a red marker), weighted by how much
// it dominates (the marker's coverage of the pixel), and their count.
int RedCentroid(const cv::Mat& bgr, Eigen::Vector2d* centroid) {
  double sx = 0, sy = 0, weight = 0;
  int count = 0;
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
      const double redness = p[2] - std::max(p[0], p[1]);
      if (redness < 20) continue;
      sx += redness * x;
      sy += redness * y;
      weight += redness;
      ++count;
    }
  }
  if (weight > 0) *centroid = Eigen::Vector2d(sx / weight, sy / weight);
  return count;
}

TEST(SynthRender, KnownPointsProjectWhereThePinholeModelSays) {
  Scene scene = MarkerScene();
  const int red = Colour(&scene, Vector3f(0.8f, 0.02f, 0.02f));
  const PinholeCamera camera = PinholeCamera::Centred(160, 120);
  const geometry::CameraPose pose = Pose(Vector3d(3, -20, 30), 80, 20, 10);  // a rolled, pitched camera
  // Markers of ~6 pixels across at several places in the image, one at a time.
  const std::vector<Eigen::Vector2d> targets = {{80, 60}, {30, 25}, {130, 95}, {120, 30}, {40, 100}};
  double worst = 0.0;
  for (const Eigen::Vector2d& target : targets) {
    const double depth = 25.0;
    const Vector3d world = pose.position + pose.orientation * (camera.DirectionThrough(target.x(), target.y()) * depth);
    Scene one = scene;
    const double radius = 3.0 * depth / camera.fx;
    one.AddShape(Sphere(world.cast<float>(), static_cast<float>(radius), red));
    one.Build();
    Eigen::Vector2d expected;
    ASSERT_TRUE(camera.Project(pose, world, &expected));
    EXPECT_NEAR((expected - target).norm(), 0.0, 1e-9);
    const cv::Mat image = Render(one, camera, pose, RenderOptions{4, 2});
    Eigen::Vector2d found;
    ASSERT_GT(RedCentroid(image, &found), 10) << "marker at " << target.transpose() << " not seen";
    EXPECT_LT((found - expected).norm(), 0.25)
        << "marker expected at " << expected.transpose() << ", seen at " << found.transpose();
    worst = std::max(worst, (found - expected).norm());
  }
  std::printf("markers seen within %.3f px of their projections\n", worst);
}

TEST(SynthRender, NearerSurfacesHideFartherOnes) {
  const PinholeCamera camera = PinholeCamera::Centred(120, 90);
  const geometry::CameraPose pose = Pose(Vector3d(0, 0, 10), 30, 10, 0);
  const Vector3d ahead = pose.orientation * Vector3d::UnitZ();
  Scene scene = MarkerScene();
  const int red = Colour(&scene, Vector3f(0.8f, 0.02f, 0.02f));
  const int green = Colour(&scene, Vector3f(0.02f, 0.8f, 0.02f));
  const int blue = Colour(&scene, Vector3f(0.02f, 0.02f, 0.8f));
  // Far first: the order shapes are added in must not matter.
  Scene spheres = scene;
  spheres.AddShape(Sphere((pose.position + 40.0 * ahead).cast<float>(), 4.0f, green));
  spheres.AddShape(Sphere((pose.position + 20.0 * ahead).cast<float>(), 1.0f, red));
  spheres.Build();
  cv::Mat image = Render(spheres, camera, pose, RenderOptions{2, 1});
  const cv::Vec3b centre = image.at<cv::Vec3b>(45, 60);
  EXPECT_GT(centre[2], 2 * centre[1]) << "the near red sphere must cover the image centre";
  // f = 109.7 px: the red disc spans ~5.5 px around the centre, the green one ~11 px.
  const cv::Vec3b ring = image.at<cv::Vec3b>(45, 60 + 8);
  EXPECT_GT(ring[1], 2 * ring[2]) << "the far green sphere shows around the red one";

  // A wall between the camera and the red marker hides it completely.
  Scene walled = scene;
  walled.AddShape(Sphere((pose.position + 20.0 * ahead).cast<float>(), 1.0f, red));
  const Vector3d wall_at = pose.position + 10.0 * ahead;
  walled.AddShape(MakeBox(Eigen::Vector2f(wall_at.x(), wall_at.y()), static_cast<float>(30 * kDeg + M_PI / 2), 8.0f,
                          0.5f, 0.0f, 20.0f, blue, blue));
  walled.Build();
  image = Render(walled, camera, pose, RenderOptions{2, 1});
  Eigen::Vector2d unused;
  EXPECT_EQ(RedCentroid(image, &unused), 0);
  const cv::Vec3b hidden = image.at<cv::Vec3b>(45, 60);
  EXPECT_GT(hidden[0], 2 * hidden[2]) << "the blue wall is what the centre pixel shows";
}

// The rotation augmentation's label, checked by pixels: rendering the pose rolled by theta
// (geometry::RollCamera) gives the image of the unrolled pose rotated by theta about the
// principal point (OpenCV's getRotationMatrix2D, positive = counter-clockwise).
TEST(SynthRender, RolledPoseRendersTheRotatedImage) {
  const geometry::CameraPose pose = Pose(Vector3d(-50, -60, 25), 50, 12, 0);
  const Scene scene = GenerateCity(3, CityOptions{}, {pose.position});
  const PinholeCamera camera = PinholeCamera::Centred(200, 150);
  const RenderOptions options{2, 2};
  const cv::Mat original = Render(scene, camera, pose, options);
  const double radius = std::min(camera.cx, camera.cy) - 4.0;
  cv::Mat disc = cv::Mat::zeros(original.size(), CV_8U);
  cv::circle(disc, cv::Point(static_cast<int>(camera.cx), static_cast<int>(camera.cy)), static_cast<int>(radius), 255,
             cv::FILLED);
  const auto rotated = [&](double degrees) {
    cv::Mat out;
    cv::warpAffine(original, out, cv::getRotationMatrix2D(cv::Point2f(camera.cx, camera.cy), degrees, 1.0),
                   original.size(), cv::INTER_LINEAR, cv::BORDER_REPLICATE);
    return out;
  };
  const auto mean_abs_difference = [&](const cv::Mat& a, const cv::Mat& b) {
    cv::Mat difference;
    cv::absdiff(a, b, difference);
    const cv::Scalar mean = cv::mean(difference, disc);
    return (mean[0] + mean[1] + mean[2]) / 3.0;
  };
  for (const double theta : {12.0, -7.0}) {
    const cv::Mat rolled = Render(scene, camera, geometry::RollCamera(pose, theta * kDeg), options);
    const double same = mean_abs_difference(rolled, rotated(theta));
    const double opposite = mean_abs_difference(rolled, rotated(-theta));
    const double half = mean_abs_difference(rolled, rotated(0.5 * theta));
    const double none = mean_abs_difference(rolled, original);
    std::printf(
        "roll %+.0f deg: mean |rendered - rotated| on the central disc %.3f (opposite sign %.3f, half the "
        "angle %.3f, unrotated %.3f) grey levels\n",
        theta, same, opposite, half, none);
    EXPECT_LT(same, 4.0);
    EXPECT_LT(same, 0.3 * opposite);
    EXPECT_LT(same, 0.5 * half);
    EXPECT_LT(same, 0.3 * none);
  }
}

// The view the new-view geometry tests start from: a camera over a generated town, its
// intrinsics for the trainer's warps, and the render settings.
struct TownView {
  geometry::CameraPose pose = Pose(Vector3d(-40, -70, 22), 35, 14, 0);
  Scene scene = GenerateCity(4, CityOptions{}, {pose.position});
  PinholeCamera camera = PinholeCamera::Centred(200, 150);
  data::CameraIntrinsics intrinsics = data::Pinhole(camera.fx, camera.fy, camera.cx, camera.cy);
  RenderOptions options{2, 2};
};

// The 3-D rotation augmentation's geometry, checked by pixels: rendering the camera turned by R
// about its centre (geometry::MoveCamera) gives the unturned render warped by H = K R K^-1
// (data::RotateView) inside the part the unturned camera saw, for pan, tilt and roll alone.
TEST(SynthRender, TurnedPoseRendersTheHomographyWarp) {
  const TownView town;
  const geometry::CameraPose& pose = town.pose;
  const Scene& scene = town.scene;
  const PinholeCamera& camera = town.camera;
  const data::CameraIntrinsics& intrinsics = town.intrinsics;
  const RenderOptions& options = town.options;
  const cv::Mat original = Render(scene, camera, pose, options);
  const cv::Mat white(original.size(), CV_8UC3, cv::Scalar::all(255));
  struct Turn {
    const char* name;
    Eigen::Matrix3d rotation;
  };
  for (const Turn& turn :
       {Turn{"pan", geometry::CameraRotation(9 * kDeg, 0, 0)}, Turn{"tilt", geometry::CameraRotation(0, -7 * kDeg, 0)},
        Turn{"roll", geometry::CameraRotation(0, 0, 12 * kDeg)}}) {
    const cv::Mat rendered = Render(scene, camera, geometry::MoveCamera(pose, turn.rotation), options);
    cv::Mat seen;  // where the unturned camera saw, two pixels in from the edge of it
    cv::erode(data::RotateView(white, intrinsics, turn.rotation, data::UnknownFill::kBlack) > 250, seen,
              cv::Mat::ones(5, 5, CV_8U));
    cv::cvtColor(seen, seen, cv::COLOR_BGR2GRAY);
    const auto mean_abs_difference = [&](const cv::Mat& a) {
      cv::Mat difference;
      cv::absdiff(a, rendered, difference);
      const cv::Scalar mean = cv::mean(difference, seen);
      return (mean[0] + mean[1] + mean[2]) / 3.0;
    };
    const double same =
        mean_abs_difference(data::RotateView(original, intrinsics, turn.rotation, data::UnknownFill::kBlack));
    const double inverse = mean_abs_difference(
        data::RotateView(original, intrinsics, turn.rotation.transpose(), data::UnknownFill::kBlack));
    const double none = mean_abs_difference(original);
    std::printf(
        "%s: mean |rendered - homography warp| %.3f grey levels over %.0f%% of the view (inverse turn %.3f, "
        "unturned %.3f)\n",
        turn.name, same, 100.0 * cv::countNonZero(seen) / double(seen.total()), inverse, none);
    EXPECT_LT(same, 4.0) << turn.name;
    EXPECT_LT(same, 0.3 * inverse) << turn.name;
    EXPECT_LT(same, 0.3 * none) << turn.name;
  }
}

TEST(SynthRender, ImageDoesNotDependOnTheThreadCount) {
  const geometry::CameraPose pose = Pose(Vector3d(10, -90, 30), 95, 15, 4);
  const Scene scene = GenerateCity(5, CityOptions{}, {pose.position});
  const PinholeCamera camera = PinholeCamera::Centred(96, 72);
  const cv::Mat one = Render(scene, camera, pose, RenderOptions{2, 1});
  for (const int threads : {2, 3, 7}) {
    const cv::Mat many = Render(scene, camera, pose, RenderOptions{2, threads});
    EXPECT_EQ(cv::norm(one, many, cv::NORM_INF), 0.0) << threads << " threads";
  }
  EXPECT_GT(
      cv::norm(one, Render(scene, camera, Pose(Vector3d(12, -90, 30), 95, 15, 4), RenderOptions{2, 1}), cv::NORM_L1),
      0.0)
      << "a moved camera must see something else";
}

TEST(SynthRender, BvhFindsTheSameHitsAsABruteForceScan) {
  const Scene scene = GenerateCity(11, CityOptions{}, {});
  ASSERT_GT(scene.shapes().size(), 100u);
  Random rng(4);
  int hits = 0;
  for (int i = 0; i < 20000; ++i) {
    const Vector3f origin(rng.Uniform(-150, 150), rng.Uniform(-150, 150), rng.Uniform(1, 80));
    const Vector3f direction = Vector3f(rng.Normal(0, 1), rng.Normal(0, 1), rng.Normal(-0.3, 0.5)).normalized();
    const Ray ray(origin, direction);
    float nearest = kInfinity;
    int material = -2;
    for (const Shape& shape : scene.shapes()) {
      SurfaceHit hit;
      if (Intersect(shape, ray, nearest, &hit)) {
        nearest = hit.t;
        material = hit.material;
      }
    }
    SurfaceHit hit;
    const bool found = scene.Intersect(ray, kInfinity, &hit);
    const bool ground_first = direction.z() < 0 && -origin.z() / direction.z() < nearest;
    if (ground_first) {
      ASSERT_TRUE(found);
      EXPECT_EQ(hit.material, kGroundMaterial) << "ray " << i;
      continue;
    }
    ASSERT_EQ(found, nearest < kInfinity) << "ray " << i;
    if (!found) continue;
    ++hits;
    EXPECT_NEAR(hit.t, nearest, 1e-4f * nearest) << "ray " << i;
    EXPECT_EQ(hit.material, material) << "ray " << i;
    EXPECT_EQ(scene.Occluded(ray, kInfinity), true) << "ray " << i;
  }
  EXPECT_GT(hits, 1000);
}

TEST(SynthRender, CameraAttitudeFollowsTheStatedAxes) {
  // Heading east, level: camera z east, x south, y down.
  Eigen::Matrix3d r = CameraAttitude(0, 0, 0).toRotationMatrix();
  EXPECT_TRUE(r.col(2).isApprox(Vector3d::UnitX(), 1e-12));
  EXPECT_TRUE(r.col(0).isApprox(-Vector3d::UnitY(), 1e-12));
  EXPECT_TRUE(r.col(1).isApprox(-Vector3d::UnitZ(), 1e-12));
  // Heading north, pitched 30 degrees down, rolled 10 degrees right side down.
  r = CameraAttitude(90 * kDeg, 30 * kDeg, 10 * kDeg).toRotationMatrix();
  EXPECT_NEAR(r.col(2).y(), std::cos(30 * kDeg), 1e-12);
  EXPECT_NEAR(r.col(2).z(), -std::sin(30 * kDeg), 1e-12);
  EXPECT_NEAR(r.col(0).z(), -std::sin(10 * kDeg) * std::cos(30 * kDeg), 1e-12);  // roll is about the optical axis
  EXPECT_GT(r.col(0).x(), 0.9);                                                  // right is east
}

// The ground plane z = 0 seen from height h: a camera looking straight down sees z-depth h at
// every pixel (whatever its ray's angle: the ground is perpendicular to the optical axis); a
// tilted, rolled one sees, at pixel (u, v) with camera ray d = ((u - cx) / fx, (v - cy) / fy, 1)
// turned into the world as w = R d, the ground at c + s w with s = h / -w_z, whose z-depth is s
// (d's z is 1); above the horizon, 0. Both the odd supersample (depth from the centre sample) and
// the even one (one more ray) are checked.
TEST(SynthDepth, FlatGroundIsAtTheDepthThePinholeGeometrySays) {
  Scene scene = MarkerScene();
  scene.Build();
  const PinholeCamera camera = PinholeCamera::Centred(96, 72);
  const double h = 25.0;
  for (const int supersample : {1, 2, 3}) {
    cv::Mat depth;
    RenderWithDepth(scene, camera, Pose(Vector3d(5, -3, h), 30, 90, 0), RenderOptions{supersample, 2}, &depth);
    ASSERT_EQ(depth.type(), CV_32F);
    double min = 0, max = 0;
    cv::minMaxLoc(depth, &min, &max);
    EXPECT_NEAR(min, h, 1e-5 * h) << "supersample " << supersample;
    EXPECT_NEAR(max, h, 1e-5 * h) << "supersample " << supersample;
  }
  const geometry::CameraPose tilted = Pose(Vector3d(5, -3, h), 30, 12, 9);  // the horizon is in view
  const Eigen::Matrix3d r = tilted.orientation.toRotationMatrix();
  for (const int supersample : {2, 3}) {
    cv::Mat depth;
    RenderWithDepth(scene, camera, tilted, RenderOptions{supersample, 2}, &depth);
    int ground = 0, sky = 0;
    for (int v = 0; v < camera.height; ++v) {
      for (int u = 0; u < camera.width; ++u) {
        const Vector3d w = r * camera.DirectionThrough(u, v);
        const float found = depth.at<float>(v, u);
        const double sine = -w.z() / w.norm();  // of the ray's angle below the horizon
        if (sine > 0.02) {
          ++ground;
          EXPECT_NEAR(found, h / -w.z(), 1e-5 * h / -w.z()) << "pixel " << u << "," << v;
        } else if (sine < -1e-3) {
          ++sky;
          EXPECT_EQ(found, 0.0f) << "pixel " << u << "," << v << " looks above the horizon";
        }
      }
    }
    EXPECT_GT(ground, camera.width * camera.height / 2);
    EXPECT_GT(sky, camera.width * 5);
  }
}

TEST(SynthDepth, ARoofIsNearerThanTheGroundByTheBuildingsHeight) {
  Scene scene = MarkerScene();
  const int grey = Colour(&scene, Vector3f::Constant(0.5f));
  scene.AddShape(MakeBox(Eigen::Vector2f(0, 0), 0.0f, 6.0f, 6.0f, 0.0f, 12.0f, grey, grey));
  scene.Build();
  const PinholeCamera camera = PinholeCamera::Centred(64, 48);
  cv::Mat depth;
  const cv::Mat image = RenderWithDepth(scene, camera, Pose(Vector3d(0, 0, 30), 0, 90, 0), RenderOptions{2, 1}, &depth);
  EXPECT_NEAR(depth.at<float>(24, 32), 30.0 - 12.0, 1e-4);  // the roof under the centre
  EXPECT_NEAR(depth.at<float>(0, 0), 30.0, 1e-4);           // the ground in the corner
  EXPECT_EQ(
      cv::norm(image, Render(scene, camera, Pose(Vector3d(0, 0, 30), 0, 90, 0), RenderOptions{2, 1}), cv::NORM_INF),
      0.0)
      << "asking for the depth must not change the image";
}

// The new training views' geometry, checked by pixels: the renderer's image and depth at one
// pose, forward-warped by data::WarpToPose to a camera moved and turned in its own frame, give
// the renderer's image at that camera wherever source pixels landed (edges of objects aside:
// the known mask is eroded by a pixel). The unwarped image is the yardstick.
TEST(SynthDepth, DepthWarpToAMovedCameraRendersItsView) {
  const TownView town;
  const geometry::CameraPose& pose = town.pose;
  const Scene& scene = town.scene;
  const PinholeCamera& camera = town.camera;
  const data::CameraIntrinsics& intrinsics = town.intrinsics;
  const RenderOptions& options = town.options;
  cv::Mat depth;
  const cv::Mat original = RenderWithDepth(scene, camera, pose, options, &depth);
  struct Move {
    const char* name;
    Eigen::Matrix3d rotation;
    Vector3d translation;
  };
  for (const Move& move : {Move{"sideways 1.5 m", Eigen::Matrix3d::Identity(), Vector3d(1.5, 0, 0)},
                           Move{"forward 3 m", Eigen::Matrix3d::Identity(), Vector3d(0, 0, 3)},
                           Move{"up 1 m, pan 5 deg", geometry::CameraRotation(5 * kDeg, 0, 0), Vector3d(0, -1, 0)},
                           Move{"back 2 m, tilt -4 deg, roll 6 deg", geometry::CameraRotation(0, -4 * kDeg, 6 * kDeg),
                                Vector3d(0.5, 0, -2)}}) {
    const geometry::CameraPose target = geometry::MoveCamera(pose, move.rotation, move.translation);
    const cv::Mat rendered = Render(scene, camera, target, options);
    const data::ViewWarp warp = data::WarpToPose(original, depth, intrinsics, pose, target, data::UnknownFill::kBlack);
    cv::Mat landed;
    cv::erode(warp.known == 255, landed, cv::Mat::ones(3, 3, CV_8U));
    const auto mean_abs_difference = [&](const cv::Mat& a) {
      cv::Mat difference;
      cv::absdiff(a, rendered, difference);
      const cv::Scalar mean = cv::mean(difference, landed);
      return (mean[0] + mean[1] + mean[2]) / 3.0;
    };
    const double warped = mean_abs_difference(warp.image);
    const double unwarped = mean_abs_difference(original);
    const double share = cv::countNonZero(landed) / double(landed.total());
    std::printf("%s: mean |rendered - depth warp| %.3f grey levels over %.0f%% of the view (unwarped %.3f)\n",
                move.name, warped, 100.0 * share, unwarped);
    EXPECT_GT(share, 0.35) << move.name;
    EXPECT_LT(warped, 6.0) << move.name;
    EXPECT_LT(warped, 0.4 * unwarped) << move.name;
  }
}

TEST(SynthDepth, DepthDoesNotDependOnTheThreadCount) {
  const geometry::CameraPose pose = Pose(Vector3d(10, -90, 30), 95, 15, 4);
  const Scene scene = GenerateCity(5, CityOptions{}, {pose.position});
  const PinholeCamera camera = PinholeCamera::Centred(96, 72);
  for (const int supersample : {2, 3}) {
    cv::Mat one;
    RenderWithDepth(scene, camera, pose, RenderOptions{supersample, 1}, &one);
    EXPECT_GT(cv::countNonZero(one), 0);
    EXPECT_LT(cv::countNonZero(one), camera.width * camera.height) << "the skyline's sky has no depth";
    for (const int threads : {2, 3, 7}) {
      cv::Mat many;
      RenderWithDepth(scene, camera, pose, RenderOptions{supersample, threads}, &many);
      ASSERT_EQ(many.size(), one.size());
      EXPECT_EQ(std::memcmp(one.data, many.data, one.total() * one.elemSize()), 0)
          << threads << " threads, supersample " << supersample;
    }
  }
}

}  // namespace
}  // namespace kestrel::synth
