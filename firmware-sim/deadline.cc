#include "firmware-sim/deadline.h"

namespace kestrel::fwsim {

FrameTiming DeadlineAccount::Schedule(double arrival_us, double compute_us) {
  FrameTiming t;
  t.arrival_us = arrival_us;
  t.start_us = frames_ > 0 && previous_finish_us_ > arrival_us ? previous_finish_us_ : arrival_us;
  t.compute_us = compute_us;
  t.finish_us = t.start_us + compute_us;
  return Count(t);
}

FrameTiming DeadlineAccount::Record(double arrival_us, double start_us, double finish_us) {
  FrameTiming t;
  t.arrival_us = arrival_us;
  t.start_us = start_us;
  t.finish_us = finish_us;
  t.compute_us = finish_us - start_us;
  return Count(t);
}

FrameTiming DeadlineAccount::Count(FrameTiming t) {
  t.late_start = frames_ > 0 && previous_finish_us_ > t.arrival_us;
  t.deadline_miss = t.response_us() > period_us_;
  t.overrun = t.compute_us > period_us_;
  deadline_misses_ += t.deadline_miss ? 1 : 0;
  overruns_ += t.overrun ? 1 : 0;
  late_starts_ += t.late_start ? 1 : 0;
  if (t.start_delay_us() > max_start_delay_us_) max_start_delay_us_ = t.start_delay_us();
  previous_finish_us_ = t.finish_us;
  ++frames_;
  return t;
}

}  // namespace kestrel::fwsim
