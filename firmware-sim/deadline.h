// Deadline accounting of a camera that delivers a frame every `period` and an onboard computer
// that processes the frames one at a time, in order, none skipped (docs/firmware-sim.md,
// "Deadline accounting"). Times in microseconds from the first frame's arrival.
//
// For frame i with arrival a_i and compute time c_i (the runtime's Push, measured):
//   start     s_i = max(a_i, f_{i-1})     (fast mode; the real-time mode measures it)
//   finish    f_i = s_i + c_i
//   response  r_i = f_i - a_i
//   deadline miss:  r_i > period  (the pose is not ready when the next frame is due)
//   overrun:        c_i > period  (the frame alone is longer than a period)
//   late start:     f_{i-1} > a_i (the previous frame was still running when this one came)
//   start delay:    s_i - a_i     (in real time this includes the wake-up from the sleep)
// A miss is counted whether the frame overran itself or started late behind one that did.
#ifndef KESTREL_FIRMWARE_SIM_DEADLINE_H_
#define KESTREL_FIRMWARE_SIM_DEADLINE_H_

#include <cstdint>

namespace kestrel::fwsim {

struct FrameTiming {
  double arrival_us = 0;
  double start_us = 0;
  double finish_us = 0;
  double compute_us = 0;
  bool deadline_miss = false;
  bool overrun = false;
  bool late_start = false;
  double response_us() const { return finish_us - arrival_us; }
  double start_delay_us() const { return start_us - arrival_us; }
};

class DeadlineAccount {
 public:
  explicit DeadlineAccount(double period_us) : period_us_(period_us) {}

  // Fast mode: the start follows from the arrival and the previous finish.
  FrameTiming Schedule(double arrival_us, double compute_us);
  // Real-time mode: start and finish as measured on the clock.
  FrameTiming Record(double arrival_us, double start_us, double finish_us);

  double period_us() const { return period_us_; }
  int64_t frames() const { return frames_; }
  int64_t deadline_misses() const { return deadline_misses_; }
  int64_t overruns() const { return overruns_; }
  int64_t late_starts() const { return late_starts_; }
  double max_start_delay_us() const { return max_start_delay_us_; }

 private:
  FrameTiming Count(FrameTiming timing);

  double period_us_;
  double previous_finish_us_ = 0;
  int64_t frames_ = 0;
  int64_t deadline_misses_ = 0;
  int64_t overruns_ = 0;
  int64_t late_starts_ = 0;
  double max_start_delay_us_ = 0;
};

}  // namespace kestrel::fwsim

#endif  // KESTREL_FIRMWARE_SIM_DEADLINE_H_
