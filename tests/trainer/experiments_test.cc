// `kestrel experiments` through its library: the paper grid's plan and run configurations, and the
// smoke grid end to end on a handful of real frames (12 training frames of 7scenes-redkitchen
// seq-01, 6 test frames of seq-02, as a pose list): the report and its JSON hold every run and the
// int8 comparison, a second invocation skips the finished runs, an interrupted run is resumed,
// and a folder of another budget is refused.
#include <gtest/gtest.h>

#include <fstream>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "tests/trainer/test_data.h"
#include "trainer/data/dataset.h"
#include "trainer/experiments/grid.h"
#include "trainer/experiments/runner.h"
#include "trainer/train/trainer.h"

namespace kestrel::experiments {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Frames [first, first + count) of a split of redkitchen as a pose list file.
void WritePoseList(const data::Dataset& split, size_t first, size_t count, const fs::path& file) {
  std::ofstream out(file);
  out.precision(10);
  for (size_t i = first; i < first + count; ++i) {
    const data::FrameRecord& f = split.frames.at(i);
    const Eigen::Vector3d& c = f.pose.position;
    const Eigen::Quaterniond& q = f.pose.orientation;
    out << fs::absolute(f.image).string() << " " << c.x() << " " << c.y() << " " << c.z() << " " << q.w() << " "
        << q.x() << " " << q.y() << " " << q.z() << "\n";
  }
}

class SmokeGridTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const fs::path kitchen = testing::SharedData() / "7scenes-redkitchen";
    data_ = scratch_.path() / "data";
    fs::create_directories(data_);
    WritePoseList(data::LoadDataset(kitchen, data::Split::kTrain), 100, 12, data_ / "poses_train.txt");
    WritePoseList(data::LoadDataset(kitchen, data::Split::kTest), 0, 6, data_ / "poses_test.txt");
    options_.data = data_;
    options_.out = scratch_.path() / "out";
    options_.grid = "smoke";
    options_.budget = "smoke";
    options_.seeds = {1, 2};
    options_.threads = 1;
    options_.workers = 0;
    options_.command_line = "kestrel experiments (test)";
  }

  testing::ScratchDir scratch_;
  fs::path data_;
  ExperimentOptions options_;
};

json ReadJson(const fs::path& file) {
  std::ifstream in(file);
  return json::parse(in);
}

std::string ReadText(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

TEST(PaperGrid, PlansTheTablesWithEqualFramesPerStep) {
  const Grid grid = MakeGrid("paper");
  ASSERT_EQ(grid.tables.size(), 5u);
  std::set<std::string> variants;
  for (const Table& t : grid.tables) {
    for (const Group& g : t.groups) {
      for (const Row& r : g.rows) {
        if (r.best_length_of.empty()) variants.insert(r.variant.Name());
      }
    }
  }
  // Tables 1-4 share their FC rows: 2 FC + 2 FC with rotation + 8 LSTM.
  EXPECT_EQ(variants.size(), 12u);
  const Row& final_row = grid.tables.back().groups.back().rows.back();
  EXPECT_EQ(final_row.best_length_of, "table4");
  EXPECT_TRUE(final_row.variant.rotation);
  EXPECT_EQ(final_row.variant.view, data::InputResize::kWholeView);

  const Budget budget = MakeBudget("small");
  RunEnvironment env;
  env.data = "DATA";
  for (int length : {1, 5, 10, 20}) {
    const Variant v{data::InputResize::kWholeView, false, model::HeadKind::kLstm, length};
    const train::TrainConfig c = RunConfig(v, budget, 7, env);
    EXPECT_EQ(c.sequence_stride, length);
    EXPECT_EQ(c.batch_size * c.sequence_length, budget.frames_per_batch);
    EXPECT_EQ(c.seed, 7u);
  }
  EXPECT_EQ(RunName({data::InputResize::kCrop, true, model::HeadKind::kLstm, 10}, 2), "crop-lstm10-rot-s2");
  Budget odd = budget;
  odd.frames_per_batch = 12;
  EXPECT_THROW(RunConfig({data::InputResize::kCrop, false, model::HeadKind::kLstm, 5}, odd, 1, env),
               std::invalid_argument);
  EXPECT_THROW(MakeGrid("tables"), std::invalid_argument);
  EXPECT_THROW(MakeBudget("huge"), std::invalid_argument);
}

// The views grid: the paper's final row with the new views, every row the same number of steps.
TEST(ViewsGrid, NewViewsRowsTakeTheStepsOfThePapersRow) {
  const Grid grid = MakeGrid("views");
  ASSERT_EQ(grid.tables.size(), 1u);
  const std::vector<Row>& rows = grid.tables[0].groups[0].rows;
  ASSERT_EQ(rows.size(), 6u);
  const Budget budget = MakeBudget("cpu");
  RunEnvironment env;
  env.data = "DATA";
  std::vector<std::string> names;
  for (const Row& row : rows) {
    const train::TrainConfig c = RunConfig(row.variant, budget, 1, env);
    names.push_back(row.variant.Name());
    const int copies = 2 + c.augment_views;  // as is, rotated, views
    EXPECT_EQ(c.epochs * copies, budget.epochs * 2) << row.variant.Name();
    EXPECT_EQ(c.augment_rotation_deg, 20);
    EXPECT_EQ(c.augment_pan_deg > 0, row.variant.turn_3d);
    EXPECT_EQ(c.augment_views > 0, row.variant.depth_views);
    const std::string command = TrainCommand(c, "RUN");
    EXPECT_EQ(command.find("--augment-pan 15 --augment-tilt 10") != std::string::npos, row.variant.turn_3d) << command;
    EXPECT_EQ(command.find("--augment-views 1 --view-translation 0.3 --view-rotation 5") != std::string::npos,
              row.variant.depth_views && !row.variant.fixated)
        << command;
    EXPECT_EQ(c.view_fixate, row.variant.fixated);
    EXPECT_EQ(
        command.find("--augment-views 2 --view-translation 0.5 --view-rotation 10 --view-fixate") != std::string::npos,
        row.variant.fixated)
        << command;
  }
  EXPECT_EQ(names, (std::vector<std::string>{"whole-lstm20-rot", "whole-lstm20-rot-3d", "whole-lstm20-rot-views",
                                             "whole-lstm20-rot-3d-views", "whole-lstm20-rot-fixated-views",
                                             "whole-lstm20-rot-3d-fixated-views"}));
}

TEST_F(SmokeGridTest, RunsReportsAndSkipsFinishedRuns) {
  const ExperimentResult first = RunExperiments(options_);
  ASSERT_EQ(first.runs.size(), 4u);  // 2 configurations x 2 seeds
  for (const RunRecord& r : first.runs) {
    EXPECT_EQ(r.state, "trained") << r.name;
    EXPECT_EQ(r.outcome, "finished") << r.name;
    EXPECT_EQ(r.test.frames, 6) << r.name;
    EXPECT_EQ(r.epochs, 1) << r.name;
    // 12 frames, 4 per step; rotation adds a rotated copy of each.
    EXPECT_EQ(r.global_step, r.variant.rotation ? 6 : 3) << r.name;
    EXPECT_TRUE(fs::exists(options_.out / "runs" / r.name / "experiment.json")) << r.name;
  }
  EXPECT_EQ(first.int8.at("mismatched_values").get<int64_t>(), 0);
  EXPECT_EQ(first.int8.at("frames").get<int>(), 6);
  EXPECT_TRUE(fs::exists(options_.out / "final" / "whole-lstm2-rot-s1.kestrel"));

  const json report = ReadJson(first.report_json);
  ASSERT_EQ(report.at("runs").size(), 4u);
  for (const json& run : report["runs"]) {
    EXPECT_EQ(run.at("test").at("frames").get<int>(), 6);
    EXPECT_EQ(run.at("curve").size(), 2u);  // epoch 0 (untrained) and epoch 1
  }
  const json& row = report.at("tables").at(0).at("groups").at(0).at("rows").at(1);
  EXPECT_EQ(row.at("variant"), "whole-lstm2-rot");
  EXPECT_EQ(row.at("median_position_m").at("values").size(), 2u);
  EXPECT_EQ(report.at("baselines").at("mean_pose").at("frames").get<int>(), 6);
  EXPECT_LE(report.at("baselines").at("nearest_pose_bound").at("median_position_m").get<double>(),
            report.at("baselines").at("nearest_thumbnail").at("median_position_m").get<double>());
  EXPECT_EQ(report.at("findings").size(), 1u);

  const std::string md = ReadText(first.report_md);
  for (const RunRecord& r : first.runs) EXPECT_NE(md.find(r.name), std::string::npos) << r.name;
  EXPECT_NE(md.find("0 mismatched"), std::string::npos);
  EXPECT_NE(md.find("mean training pose"), std::string::npos);
  EXPECT_NE(md.find("figures/crop-fc-s1-curves.png"), std::string::npos);
  EXPECT_TRUE(fs::exists(options_.out / "figures" / "crop-fc-s1-curves.png"));
  EXPECT_TRUE(fs::exists(options_.out / "figures" / "whole-lstm2-rot-s1-trajectory.png"));

  const ExperimentResult second = RunExperiments(options_);
  ASSERT_EQ(second.runs.size(), 4u);
  for (size_t i = 0; i < second.runs.size(); ++i) {
    EXPECT_EQ(second.runs[i].state, "skipped") << second.runs[i].name;
    EXPECT_EQ(second.runs[i].test.median_position_m, first.runs[i].test.median_position_m);
    EXPECT_EQ(second.runs[i].test.median_orientation_deg, first.runs[i].test.median_orientation_deg);
  }
  EXPECT_EQ(second.int8.at("mismatched_values").get<int64_t>(), 0);

  // The same folder under another budget is another experiment.
  ExperimentOptions other = options_;
  other.budget = "small";
  EXPECT_THROW(RunExperiments(other), std::invalid_argument);
}

TEST_F(SmokeGridTest, ResumesAnInterruptedRun) {
  options_.seeds = {1};
  // crop-fc-s1 stopped after its first step, as a killed run leaves it (checkpoint, no experiment.json).
  RunEnvironment env{data_.string(), options_.threads, options_.workers, ""};
  train::TrainConfig config =
      RunConfig(MakeGrid("smoke").tables[0].groups[0].rows[0].variant, MakeBudget("smoke"), 1, env);
  config.max_steps = 1;
  const fs::path run_dir = options_.out / "runs" / "crop-fc-s1";
  ASSERT_EQ(train::Train(config, run_dir).global_step, 1);
  ASSERT_FALSE(fs::exists(run_dir / "experiment.json"));

  const ExperimentResult result = RunExperiments(options_);
  ASSERT_EQ(result.runs.size(), 2u);
  EXPECT_EQ(result.runs[0].name, "crop-fc-s1");
  EXPECT_EQ(result.runs[0].state, "resumed");
  EXPECT_EQ(result.runs[0].global_step, 3);
  EXPECT_EQ(result.runs[0].epochs, 1);
  EXPECT_EQ(result.runs[1].state, "trained");
}

}  // namespace
}  // namespace kestrel::experiments
