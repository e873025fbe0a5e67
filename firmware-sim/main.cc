// kestrel-fw-sim: the onboard computer around the runtime (docs/firmware-sim.md).
//
//   kestrel-fw-sim --model M --stream S [--rate HZ] [--realtime] [--csv FILE] [--json] [--quiet]
//                  [--mode window|carried] [--window L] [--kernels NAME] [--reset-every N] [--gap-reset K]
//                  [--inject bitflip-weights|truncate-frame|drop-frame|stale-state]
//                  [--inject-rate R] [--seed S] [--recheck-every N]
//                  [--arena-limit BYTES] [--max-frames N]
//   kestrel-fw-sim --model M --bitflip-trials N|all [--bitflip-region weights|file] [--seed S] [--json]
//
// The command line is parsed here by hand: firmware-sim links nothing but the runtime and
// follows its rules (no exceptions, no heap), which rules out CLI11.
#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "firmware-sim/bitflip_trials.h"
#include "firmware-sim/json_writer.h"
#include "firmware-sim/mavlink_sender.h"
#include "firmware-sim/simulator.h"
#include "firmware-sim/stack_meter.h"

namespace kestrel::fwsim {
namespace {

// Exit codes.
constexpr int kExitOk = 0;
constexpr int kExitUsage = 1;
constexpr int kExitSetup = 2;          // model file, stream, arena or frame buffer
constexpr int kExitModelRejected = 3;  // the model failed verification (a flipped bit: expected)
constexpr int kExitReloadFailed = 4;   // a weight check failed and the model did not load again
constexpr int kExitGuarantee = 5;      // an invalid output or a heap allocation was seen

// stdio buffers of our own: glibc would otherwise allocate them at the first write, which can
// be inside the frame loop.
char g_stdout_buffer[1 << 16];
char g_csv_buffer[1 << 16];

constexpr const char* kUsage =
    "usage: kestrel-fw-sim --model FILE --stream FILE [options]\n"
    "       kestrel-fw-sim --model FILE --bitflip-trials N|all [--bitflip-region weights|file] [--seed S] [--json]\n"
    "\n"
    "Runs a Kestrel model on a raw frame stream (docs/frame-stream.md) as the onboard computer would:\n"
    "static memory only, frame by frame at the camera rate, with latency, deadline, memory, heap and\n"
    "stack accounting (docs/firmware-sim.md).\n"
    "\n"
    "  --model FILE          Kestrel model\n"
    "  --stream FILE         raw frame stream (.kstream)\n"
    "  --rate HZ             camera rate (default: the stream's frame_rate_hz)\n"
    "  --realtime            sleep to each frame's arrival (default: fast, deadlines only accounted)\n"
    "  --csv FILE            per-frame rows: timing, status, pose, raw outputs, errors\n"
    "  --json                print one JSON object (instead of per-frame lines and a summary)\n"
    "  --quiet               no per-frame lines, no progress\n"
    "  --mode window|carried LSTM head: sliding window of the last L features, or carried state (window)\n"
    "  --window L            sliding window length (0: the model's sequence_length)\n"
    "  --kernels NAME        kernel table: auto (the fastest this CPU runs), reference, avx2, avx512_vnni,\n"
    "                        neon, neon_dot (auto)\n"
    "  --reset-every N       reset the head before every N-th frame (0: never)\n"
    "  --gap-reset K         reset the head when K or more frames are missing before a frame (1; 0: never)\n"
    "  --inject KIND         bitflip-weights | truncate-frame | drop-frame | stale-state\n"
    "  --inject-rate R       probability per frame (0.1); bitflip-weights without --recheck-every flips\n"
    "                        one bit before the load\n"
    "  --seed S              seed of the injected faults (1)\n"
    "  --recheck-every N     re-verify the weights (CRC) before every N-th frame; reload on failure (0: never)\n"
    "  --arena-limit BYTES   use at most this much of the static arena (default: all of it)\n"
    "  --max-frames N        stop after N records of the stream (0: all)\n"
    "  --bitflip-trials N    flip N random single bits of the model, one at a time, and load each;\n"
    "                        'all': every bit of the region in turn\n"
    "  --bitflip-region R    where the trials flip: weights (first to last weight buffer) or file\n"
    "  --mavlink udp:A.B.C.D:PORT  send one MAVLink v2 message per valid pose (docs/mavlink.md)\n"
    "  --mavlink-message M   odometry (ODOMETRY #331, the default) or vision (VISION_POSITION_ESTIMATE #102)\n"
    "  --mavlink-frames FILE world -> NED and camera -> body setup (default: identity world, forward camera)\n";

struct CommandLine {
  SimOptions sim;
  const char* csv_path = nullptr;
  bool json = false;
  bool quiet = false;
  int64_t bitflip_trials = 0;
  bool bitflip_every_bit = false;  // --bitflip-trials all
  FlipRegion region = FlipRegion::kWeights;
  const char* mavlink_target = nullptr;
  const char* mavlink_frames = nullptr;
  MavlinkMessage mavlink_message = MavlinkMessage::kOdometry;
};

// `format` has at most one %s, filled with `value`.
int UsageError(const char* format, const char* value = "") {
  std::fprintf(stderr, "kestrel-fw-sim: ");
  std::fprintf(stderr, format, value);
  std::fprintf(stderr, "\n(--help for usage)\n");
  return kExitUsage;
}

bool ParseInteger(const char* text, int64_t min, int64_t* out) {
  errno = 0;
  char* end = nullptr;
  const long long value = std::strtoll(text, &end, 10);
  if (errno != 0 || end == text || *end != '\0' || value < min) return false;
  *out = value;
  return true;
}

bool ParseReal(const char* text, double* out) {
  errno = 0;
  char* end = nullptr;
  const double value = std::strtod(text, &end);
  if (errno != 0 || end == text || *end != '\0' || !std::isfinite(value)) return false;
  *out = value;
  return true;
}

// Returns kExitOk, kExitUsage, or -1 for --help.
int Parse(int argc, char** argv, CommandLine* c) {
  for (int i = 1; i < argc; ++i) {
    const char* flag = argv[i];
    if (std::strcmp(flag, "--help") == 0 || std::strcmp(flag, "-h") == 0) return -1;
    if (std::strcmp(flag, "--realtime") == 0) {
      c->sim.realtime = true;
      continue;
    }
    if (std::strcmp(flag, "--json") == 0) {
      c->json = true;
      continue;
    }
    if (std::strcmp(flag, "--quiet") == 0) {
      c->quiet = true;
      continue;
    }
    if (i + 1 >= argc) return UsageError("%s needs a value", flag);
    const char* value = argv[++i];
    int64_t integer = 0;
    double real = 0;
    if (std::strcmp(flag, "--model") == 0) {
      c->sim.model_path = value;
    } else if (std::strcmp(flag, "--mavlink") == 0) {
      c->mavlink_target = value;
    } else if (std::strcmp(flag, "--mavlink-frames") == 0) {
      c->mavlink_frames = value;
    } else if (std::strcmp(flag, "--mavlink-message") == 0) {
      if (std::strcmp(value, "odometry") == 0) {
        c->mavlink_message = MavlinkMessage::kOdometry;
      } else if (std::strcmp(value, "vision") == 0) {
        c->mavlink_message = MavlinkMessage::kVisionPositionEstimate;
      } else {
        return UsageError("--mavlink-message: '%s', expected odometry or vision", value);
      }
    } else if (std::strcmp(flag, "--stream") == 0) {
      c->sim.stream_path = value;
    } else if (std::strcmp(flag, "--csv") == 0) {
      c->csv_path = value;
    } else if (std::strcmp(flag, "--rate") == 0) {
      if (!ParseReal(value, &real) || real <= 0) return UsageError("--rate: '%s' is not a positive rate in Hz", value);
      c->sim.rate_hz = real;
    } else if (std::strcmp(flag, "--mode") == 0) {
      if (std::strcmp(value, "window") == 0) {
        c->sim.head_mode = HeadMode::kSlidingWindow;
      } else if (std::strcmp(value, "carried") == 0) {
        c->sim.head_mode = HeadMode::kCarriedState;
      } else {
        return UsageError("--mode: '%s', expected window or carried", value);
      }
    } else if (std::strcmp(flag, "--window") == 0) {
      if (!ParseInteger(value, 0, &integer) || integer > Model::kMaxSequenceLength) {
        return UsageError("--window: '%s' is not a window length 0..1024", value);
      }
      c->sim.window_length = static_cast<int32_t>(integer);
    } else if (std::strcmp(flag, "--kernels") == 0) {
      if (!kernels::ParseKernelChoice(value, &c->sim.kernels)) {
        return UsageError("--kernels: '%s', expected auto, reference, avx2, avx512_vnni, neon or neon_dot", value);
      }
    } else if (std::strcmp(flag, "--reset-every") == 0) {
      if (!ParseInteger(value, 0, &c->sim.reset_every))
        return UsageError("--reset-every: '%s' is not a count >= 0", value);
    } else if (std::strcmp(flag, "--gap-reset") == 0) {
      if (!ParseInteger(value, 0, &c->sim.gap_reset)) return UsageError("--gap-reset: '%s' is not a count >= 0", value);
    } else if (std::strcmp(flag, "--inject") == 0) {
      if (!ParseFaultKind(value, &c->sim.inject) || c->sim.inject == FaultKind::kNone) {
        return UsageError("--inject: '%s', expected bitflip-weights, truncate-frame, drop-frame or stale-state", value);
      }
    } else if (std::strcmp(flag, "--inject-rate") == 0) {
      if (!ParseReal(value, &real) || real < 0 || real > 1) {
        return UsageError("--inject-rate: '%s' is not a probability 0..1", value);
      }
      c->sim.inject_rate = real;
    } else if (std::strcmp(flag, "--seed") == 0) {
      if (!ParseInteger(value, 0, &integer)) return UsageError("--seed: '%s' is not a seed >= 0", value);
      c->sim.seed = static_cast<uint64_t>(integer);
    } else if (std::strcmp(flag, "--recheck-every") == 0) {
      if (!ParseInteger(value, 0, &c->sim.recheck_every)) {
        return UsageError("--recheck-every: '%s' is not a count >= 0", value);
      }
    } else if (std::strcmp(flag, "--arena-limit") == 0) {
      if (!ParseInteger(value, 1, &integer)) return UsageError("--arena-limit: '%s' is not a byte count > 0", value);
      c->sim.arena_limit = static_cast<size_t>(integer);
    } else if (std::strcmp(flag, "--max-frames") == 0) {
      if (!ParseInteger(value, 0, &c->sim.max_frames))
        return UsageError("--max-frames: '%s' is not a count >= 0", value);
    } else if (std::strcmp(flag, "--bitflip-trials") == 0) {
      if (std::strcmp(value, "all") == 0) {
        c->bitflip_every_bit = true;
        c->bitflip_trials = 1;
      } else if (!ParseInteger(value, 1, &c->bitflip_trials)) {
        return UsageError("--bitflip-trials: '%s' is not a count > 0 or 'all'", value);
      }
    } else if (std::strcmp(flag, "--bitflip-region") == 0) {
      if (std::strcmp(value, "weights") == 0) {
        c->region = FlipRegion::kWeights;
      } else if (std::strcmp(value, "file") == 0) {
        c->region = FlipRegion::kFile;
      } else {
        return UsageError("--bitflip-region: '%s', expected weights or file", value);
      }
    } else {
      return UsageError("unknown option %s", flag);
    }
  }
  if (c->sim.model_path == nullptr) return UsageError("--model is required");
  if (c->bitflip_trials == 0 && c->sim.stream_path == nullptr) {
    return UsageError("--stream is required (or --bitflip-trials)");
  }
  return kExitOk;
}

void WriteOutcomes(JsonObjectWriter& json, const char* prefix, const FlipOutcomes& o) {
  char key[96];
  const struct {
    const char* name;
    int64_t value;
  } fields[] = {{"flips", o.flips},
                {"detected_by_crc", o.detected_by_crc},
                {"rejected_by_verifier", o.rejected_by_verifier},
                {"loaded_same_output", o.loaded_same_output},
                {"loaded_different_output", o.loaded_different_output}};
  for (const auto& f : fields) {
    std::snprintf(key, sizeof(key), "%s_%s", prefix, f.name);
    json.Integer(key, f.value);
  }
}

double Share(int64_t part, int64_t whole) {
  return whole > 0 ? static_cast<double>(part) / static_cast<double>(whole) : 0;
}

int RunTrials(const CommandLine& c) {
  BitflipOptions options;
  options.model_path = c.sim.model_path;
  options.trials = c.bitflip_trials;
  options.every_bit = c.bitflip_every_bit;
  options.seed = c.sim.seed;
  options.region = c.region;
  options.progress = !c.quiet && std::getenv("KESTREL_QUIET") == nullptr;
  const BitflipReport r = RunBitflipTrials(options);
  if (!r.status.ok()) {
    std::fprintf(stderr, "kestrel-fw-sim: %s: %s: %s\n", c.sim.model_path, StatusCodeName(r.status.code()),
                 r.status.message());
    return kExitSetup;
  }
  const int64_t detected = r.in_values.detected_by_crc + r.in_values.rejected_by_verifier +
                           r.outside_values.detected_by_crc + r.outside_values.rejected_by_verifier;
  if (c.json) {
    JsonObjectWriter json(stdout);
    json.String("model", c.sim.model_path);
    json.String("region", c.region == FlipRegion::kWeights ? "weights" : "file");
    json.Integer("seed", static_cast<int64_t>(c.sim.seed));
    json.String("integrity", IntegrityCoverageName(r.coverage));
    json.Integer("trials", r.trials);
    json.Integer("region_begin", static_cast<int64_t>(r.region_begin));
    json.Integer("region_end", static_cast<int64_t>(r.region_end));
    json.Integer("value_bytes", static_cast<int64_t>(r.value_bytes));
    WriteOutcomes(json, "value", r.in_values);
    WriteOutcomes(json, "outside", r.outside_values);
    json.Number("value_share", Share(r.in_values.flips, r.trials));
    json.Number("crc_detection_rate", Share(r.in_values.detected_by_crc, r.in_values.flips));
    json.Number("detection_rate", Share(detected, r.trials));
    json.Integer("silent_corruptions", r.in_values.loaded_different_output + r.outside_values.loaded_different_output);
    json.Integer("loaded_undetected", r.trials - detected);
    json.Integer("heap_allocations", r.heap_allocations);
    json.Number("seconds", r.seconds);
  } else {
    std::printf("%" PRId64 " single-bit flips%s in bytes %" PRIu64 "..%" PRIu64 " of %s (%.1f s; its CRCs cover %s)\n",
                r.trials, c.bitflip_every_bit ? " (every bit)" : "", r.region_begin, r.region_end, c.sim.model_path,
                r.seconds, IntegrityCoverageName(r.coverage));
    const struct {
      const char* label;
      const FlipOutcomes& o;
    } rows[] = {{"in weight values", r.in_values}, {"outside values  ", r.outside_values}};
    for (const auto& row : rows) {
      std::printf("  %s %6" PRId64 " flips: CRC %" PRId64 ", verifier %" PRId64 ", loaded same pose %" PRId64
                  ", loaded different pose %" PRId64 "\n",
                  row.label, row.o.flips, row.o.detected_by_crc, row.o.rejected_by_verifier, row.o.loaded_same_output,
                  row.o.loaded_different_output);
    }
    std::printf(
        "CRC detection rate of flips in weight values: %.4f; detected overall: %.4f; loaded undetected: %" PRId64 "\n",
        Share(r.in_values.detected_by_crc, r.in_values.flips), Share(detected, r.trials), r.trials - detected);
  }
  return kExitOk;
}

void PrintJson(const CommandLine& c, const SimReport& r) {
  JsonObjectWriter json(stdout);
  json.String("model", c.sim.model_path);
  json.String("stream", c.sim.stream_path);
  json.String("outcome", SimOutcomeName(r.outcome));
  json.String("status", r.status.ok() ? "ok" : StatusCodeName(r.status.code()));
  json.String("message", r.status.ok() ? nullptr : r.status.message());
  json.String("mode", r.head_mode == HeadMode::kCarriedState ? "carried" : "window");
  json.Integer("window_length", r.window_length);
  json.String("kernels", r.kernels);
  json.Bool("realtime", r.realtime);
  json.Number("stream_rate_hz", r.stream_rate_hz);
  json.Number("rate_hz", r.rate_hz);
  json.Integer("stream_frames", r.stream_frames);
  json.Integer("frames", r.frames);
  json.Integer("poses", r.poses);
  json.Integer("frame_errors", r.frame_errors);
  json.Integer("invalid_outputs", r.invalid_outputs);
  json.Number("latency_ms_p50", r.latency_ms_p50);
  json.Number("latency_ms_p99", r.latency_ms_p99);
  json.Number("latency_ms_max", r.latency_ms_max);
  json.Number("response_ms_p99", r.response_ms_p99);
  json.Integer("deadline_misses", r.deadline_misses);
  json.Integer("overruns", r.overruns);
  json.Integer("late_starts", r.late_starts);
  json.Number("start_delay_ms_max", r.start_delay_ms_max);
  json.Integer("frames_missing", r.frames_missing);
  json.Integer("resets_gap", r.resets_gap);
  json.Integer("resets_periodic", r.resets_periodic);
  json.Integer("model_bytes", static_cast<int64_t>(r.model_bytes));
  json.Integer("weight_bytes", static_cast<int64_t>(r.weight_bytes));
  json.Integer("arena_bytes", static_cast<int64_t>(r.arena_bytes));
  json.Integer("arena_lower_bound_bytes", static_cast<int64_t>(r.arena_lower_bound_bytes));
  json.Integer("arena_capacity_bytes", static_cast<int64_t>(r.arena_capacity_bytes));
  json.Integer("heap_allocations", r.heap_allocations);
  if (r.stack_measured) {
    json.Integer("stack_bytes", static_cast<int64_t>(r.stack_bytes));
    json.Integer("stack_bytes_push", static_cast<int64_t>(r.stack_bytes_push));
  } else {
    json.Null("stack_bytes");
    json.Null("stack_bytes_push");
  }
  json.String("stack_measurement", r.stack_measured ? "painted high-water mark of the runtime calls"
                                                    : "not measured (AddressSanitizer build)");
  json.Integer("ground_truth_frames", r.ground_truth_frames);
  if (r.ground_truth_frames > 0) {
    json.Number("position_error_m_median", r.position_error_m_median);
    json.Number("orientation_error_deg_median", r.orientation_error_deg_median);
  } else {
    json.Null("position_error_m_median");
    json.Null("orientation_error_deg_median");
  }
  json.String("inject", FaultKindName(r.inject));
  json.Number("inject_rate", r.inject == FaultKind::kNone ? 0 : r.inject_rate);
  json.Integer("seed", static_cast<int64_t>(r.seed));
  json.Integer("faults_injected", r.faults_injected);
  json.Integer("weight_checks", r.weight_checks);
  json.Number("weight_check_ms_mean", r.weight_check_ms_mean);
  json.Integer("weight_corruptions_detected", r.weight_corruptions_detected);
  json.Integer("reloads", r.reloads);
  json.Integer("poses_from_corrupt_weights", r.poses_from_corrupt_weights);
  json.Integer("detection_delay_frames_max", r.detection_delay_frames_max);
}

void PrintSummary(const SimReport& r) {
  std::printf("%" PRId64 " frames (%u in the stream, %" PRId64 " missing), %" PRId64 " poses, %" PRId64
              " frame errors, %" PRId64 " invalid outputs\n",
              r.frames, r.stream_frames, r.frames_missing, r.poses, r.frame_errors, r.invalid_outputs);
  std::printf("latency p50 %.3f ms, p99 %.3f ms; at %.3f Hz (%s): %" PRId64 " deadline misses, %" PRId64
              " overruns, %" PRId64 " late starts\n",
              r.latency_ms_p50, r.latency_ms_p99, r.rate_hz, r.realtime ? "real time" : "fast", r.deadline_misses,
              r.overruns, r.late_starts);
  std::printf("kernels %s; arena %zu bytes (capacity %zu), heap allocations %" PRId64 ", ",
              r.kernels != nullptr ? r.kernels : "-", r.arena_bytes, r.arena_capacity_bytes, r.heap_allocations);
  if (r.stack_measured) {
    std::printf("stack %zu bytes (%zu per frame)\n", r.stack_bytes, r.stack_bytes_push);
  } else {
    std::printf("stack not measured (AddressSanitizer build)\n");
  }
  if (r.ground_truth_frames > 0) {
    std::printf("median error %.3f m, %.2f deg over %" PRId64 " frames\n", r.position_error_m_median,
                r.orientation_error_deg_median, r.ground_truth_frames);
  }
  if (r.inject != FaultKind::kNone) {
    std::printf("%s: %" PRId64 " faults injected, %" PRId64 " weight corruptions detected, %" PRId64 " reloads\n",
                FaultKindName(r.inject), r.faults_injected, r.weight_corruptions_detected, r.reloads);
  }
}

int Main(int argc, char** argv) {
  // Line-buffered: in real time each pose shows when it is made.
  std::setvbuf(stdout, g_stdout_buffer, _IOLBF, sizeof(g_stdout_buffer));
  CommandLine c;
  const int parsed = Parse(argc, argv, &c);
  if (parsed < 0) {
    std::fputs(kUsage, stdout);
    return kExitOk;
  }
  if (parsed != kExitOk) return parsed;
  if (c.bitflip_trials > 0) return RunTrials(c);

  FILE* csv = nullptr;
  if (c.csv_path != nullptr) {
    csv = std::fopen(c.csv_path, "w");
    if (csv == nullptr) {
      std::fprintf(stderr, "kestrel-fw-sim: %s: cannot create: %s\n", c.csv_path, std::strerror(errno));
      return kExitSetup;
    }
    std::setvbuf(csv, g_csv_buffer, _IOFBF, sizeof(g_csv_buffer));
  }
  c.sim.csv = csv;
  MavlinkSender sender;
  if (c.mavlink_target != nullptr) {
    mavlink::FrameSetup setup;
    double fit_rms = 0;
    Status opened = Status::Ok();
    if (c.mavlink_frames != nullptr) opened = ReadFrameSetup(c.mavlink_frames, &setup, &fit_rms);
    if (opened.ok()) opened = sender.Open(c.mavlink_target, c.mavlink_message, setup);
    if (!opened.ok()) {
      std::fprintf(stderr, "kestrel-fw-sim: %s\n", opened.message());
      return kExitSetup;
    }
    if (fit_rms > 0) std::fprintf(stderr, "kestrel-fw-sim: world -> NED fitted, residual %.4f m rms\n", fit_rms);
    c.sim.on_pose = &MavlinkSender::SendCallback;
    c.sim.on_pose_context = &sender;
  }
  c.sim.text = c.json || c.quiet ? nullptr : stdout;
  c.sim.progress = !c.quiet && c.json && std::getenv("KESTREL_QUIET") == nullptr;
  const SimReport r = RunSimulation(c.sim);
  if (csv != nullptr && std::fclose(csv) != 0) {
    std::fprintf(stderr, "kestrel-fw-sim: %s: write failed: %s\n", c.csv_path, std::strerror(errno));
    return kExitSetup;
  }
  if (c.mavlink_target != nullptr) {
    std::fprintf(stderr, "kestrel-fw-sim: mavlink: %lld messages sent to %s, %lld failed\n",
                 static_cast<long long>(sender.sent()), c.mavlink_target, static_cast<long long>(sender.send_errors()));
  }
  if (!r.status.ok()) {
    std::fprintf(stderr, "kestrel-fw-sim: %s: %s: %s\n", r.subject, StatusCodeName(r.status.code()),
                 r.status.message());
  }
  if (c.json) {
    PrintJson(c, r);
  } else if (r.outcome == SimOutcome::kCompleted || r.frames > 0) {
    PrintSummary(r);
  }
  switch (r.outcome) {
    case SimOutcome::kCompleted:
      break;
    case SimOutcome::kModelRejected:
      return kExitModelRejected;
    case SimOutcome::kReloadFailed:
      return kExitReloadFailed;
    case SimOutcome::kSetupFailed:
    case SimOutcome::kStreamError:
      return kExitSetup;
  }
  return r.invalid_outputs > 0 || r.heap_allocations > 0 ? kExitGuarantee : kExitOk;
}

}  // namespace
}  // namespace kestrel::fwsim

int main(int argc, char** argv) { return kestrel::fwsim::Main(argc, argv); }
