#include "seamtrack/core/lookahead.hpp"

#include <cmath>
#include <limits>
#include <stdexcept>

namespace seamtrack {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool valid_pose(const Transform& t) {
  if (!t.matrix().allFinite()) return false;
  const Mat3 r = t.linear();
  return (r.transpose() * r - Mat3::Identity()).cwiseAbs().maxCoeff() < 1e-6 && r.determinant() > 0;
}
}  // namespace

const char* to_string(BufferPush s) {
  switch (s) {
    case BufferPush::ok: return "ok";
    case BufferPush::full: return "full";
    case BufferPush::invalid: return "invalid";
    case BufferPush::out_of_order: return "out_of_order";
  }
  return "?";
}

LookaheadBuffer::LookaheadBuffer(std::size_t capacity) : newest_t_s_(kNaN), newest_s_mm_(kNaN) {
  if (capacity == 0) throw std::invalid_argument("LookaheadBuffer capacity must be > 0");
  ring_.resize(capacity);
}

BufferPush LookaheadBuffer::push(const PathPoint& p) noexcept {
  if (!std::isfinite(p.s_mm) || !std::isfinite(p.t_s) || !valid_pose(p.path) || !valid_pose(p.target)) {
    return BufferPush::invalid;
  }
  if (std::isfinite(newest_s_mm_) && p.s_mm < newest_s_mm_) return BufferPush::out_of_order;
  if (full()) {
    ++dropped_;
    return BufferPush::full;
  }
  ring_[(head_ + count_) % ring_.size()] = p;
  ++count_;
  newest_t_s_ = p.t_s;
  newest_s_mm_ = p.s_mm;
  return BufferPush::ok;
}

const PathPoint* LookaheadBuffer::back() const noexcept {
  return count_ ? &ring_[(head_ + count_ - 1) % ring_.size()] : nullptr;
}

const PathPoint* LookaheadBuffer::at(std::size_t i) const noexcept {
  return i < count_ ? &ring_[(head_ + i) % ring_.size()] : nullptr;
}

bool LookaheadBuffer::pop() noexcept {
  if (count_ == 0) return false;
  head_ = (head_ + 1) % ring_.size();
  --count_;
  return true;
}

void LookaheadBuffer::clear() noexcept {
  head_ = count_ = 0;
  // A new path may restart its arc length: forget the order check, keep newest_t_s_.
  newest_s_mm_ = kNaN;
}

double LookaheadBuffer::span_mm() const noexcept {
  if (count_ < 2) return 0;
  return back()->s_mm - front()->s_mm;
}

double LookaheadBuffer::lookahead_mm(const Vec3& tool_mm) const noexcept {
  if (count_ == 0) return 0;
  return (front()->target.translation() - tool_mm).norm() + span_mm();
}

}  // namespace seamtrack
