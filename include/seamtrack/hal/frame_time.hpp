#pragma once
// Frame time stamps of the camera backends on the cell's clock.

namespace seamtrack::hal {

/// Maps a host time stamp taken on another clock (Aravis's system time stamp is
/// CLOCK_REALTIME, V4L2's driver time stamp CLOCK_MONOTONIC) to the cell's clock (whatever it
/// counts from): the frame's age on the source clock, read just now, taken from the cell
/// clock's now. Exact when both clocks run at the same rate (over a frame's age of a few ms,
/// any slew of CLOCK_REALTIME is far below a microsecond). An age below 0 (the source clock
/// stepped back) gives now.
inline double to_cell_time(double cell_now_s, double source_now_s, double source_stamp_s) noexcept {
  const double age = source_now_s - source_stamp_s;
  return age > 0 ? cell_now_s - age : cell_now_s;
}

}  // namespace seamtrack::hal
