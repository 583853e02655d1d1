#include "modbus_codec.hpp"

#include <bit>
#include <cmath>
#include <limits>

namespace seamtrack::hal::modbus {
namespace {

std::uint16_t swap16(std::uint16_t v) noexcept {
  return static_cast<std::uint16_t>(((v & 0xffU) << 8) | (v >> 8));
}

void put32(std::uint32_t v, const Encoding& e, std::uint16_t* out) noexcept {
  auto hi = static_cast<std::uint16_t>(v >> 16);
  auto lo = static_cast<std::uint16_t>(v & 0xffffU);
  if (e.byte_swap) {
    hi = swap16(hi);
    lo = swap16(lo);
  }
  if (e.order == config::ModbusWordOrder::high_first) {
    out[0] = hi;
    out[1] = lo;
  } else {
    out[0] = lo;
    out[1] = hi;
  }
}

std::uint32_t get32(const std::uint16_t* in, const Encoding& e) noexcept {
  std::uint16_t hi = e.order == config::ModbusWordOrder::high_first ? in[0] : in[1];
  std::uint16_t lo = e.order == config::ModbusWordOrder::high_first ? in[1] : in[0];
  if (e.byte_swap) {
    hi = swap16(hi);
    lo = swap16(lo);
  }
  return (static_cast<std::uint32_t>(hi) << 16) | lo;
}

}  // namespace

bool encode_value(double value, double scale, const Encoding& e, std::uint16_t* out) noexcept {
  const double v = value * scale;
  if (!std::isfinite(v)) return false;
  switch (e.type) {
    case config::ModbusValueType::float32: {
      if (std::abs(v) > static_cast<double>(std::numeric_limits<float>::max())) return false;
      put32(std::bit_cast<std::uint32_t>(static_cast<float>(v)), e, out);
      return true;
    }
    case config::ModbusValueType::int32: {
      const double r = std::nearbyint(v);
      if (r < -2147483648.0 || r > 2147483647.0) return false;
      put32(std::bit_cast<std::uint32_t>(static_cast<std::int32_t>(r)), e, out);
      return true;
    }
    case config::ModbusValueType::int16: {
      const double r = std::nearbyint(v);
      if (r < -32768.0 || r > 32767.0) return false;
      const auto u = std::bit_cast<std::uint16_t>(static_cast<std::int16_t>(r));
      out[0] = e.byte_swap ? swap16(u) : u;
      return true;
    }
  }
  return false;
}

bool decode_value(const std::uint16_t* in, double scale, const Encoding& e, double& out) noexcept {
  double v = 0;
  switch (e.type) {
    case config::ModbusValueType::float32: {
      const float f = std::bit_cast<float>(get32(in, e));
      if (!std::isfinite(f)) return false;
      v = static_cast<double>(f);
      break;
    }
    case config::ModbusValueType::int32:
      v = static_cast<double>(std::bit_cast<std::int32_t>(get32(in, e)));
      break;
    case config::ModbusValueType::int16: {
      const std::uint16_t u = e.byte_swap ? swap16(in[0]) : in[0];
      v = static_cast<double>(std::bit_cast<std::int16_t>(u));
      break;
    }
  }
  out = v / scale;
  return std::isfinite(out);
}

bool encode_six(const Vec3& linear, const Vec3& angular, double linear_scale, double angular_scale,
                const Encoding& e, std::uint16_t* out) noexcept {
  const int w = registers_per_value(e.type);
  std::uint16_t tmp[12] = {};
  for (int i = 0; i < 3; ++i) {
    if (!encode_value(linear[i], linear_scale, e, tmp + i * w)) return false;
    if (!encode_value(angular[i], angular_scale, e, tmp + (3 + i) * w)) return false;
  }
  for (int i = 0; i < 6 * w; ++i) out[i] = tmp[i];
  return true;
}

bool decode_six(const std::uint16_t* in, double linear_scale, double angular_scale, const Encoding& e,
                Vec3& linear, Vec3& angular) noexcept {
  const int w = registers_per_value(e.type);
  Vec3 l, a;
  for (int i = 0; i < 3; ++i) {
    if (!decode_value(in + i * w, linear_scale, e, l[i])) return false;
    if (!decode_value(in + (3 + i) * w, angular_scale, e, a[i])) return false;
  }
  linear = l;
  angular = a;
  return true;
}

Transform pose_from_six(const Vec3& xyz_mm, const Vec3& rot_rad, config::ModbusOrientation o) noexcept {
  const Mat3 r = o == config::ModbusOrientation::rpy ? rotation_from_rpy(rot_rad.x(), rot_rad.y(), rot_rad.z())
                                                     : matrix_from_rotation_vector(rot_rad);
  return make_transform(r, xyz_mm);
}

void six_from_pose(const Transform& t, config::ModbusOrientation o, Vec3& xyz_mm, Vec3& rot_rad) noexcept {
  xyz_mm = t.translation();
  rot_rad = o == config::ModbusOrientation::rpy ? rpy_from_rotation(t.linear()) : rotation_vector_from_matrix(t.linear());
}

}  // namespace seamtrack::hal::modbus
