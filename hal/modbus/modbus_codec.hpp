#pragma once
// Register encoding of the modbus backends (docs/protocols.md, section modbus): pure
// functions, no I/O, no allocation.
//
// A value is physical × scale (mm, mm/s, rad, rad/s in; register units out), stored as
//   float32: IEEE 754 single, two registers;  int32: two's complement, two registers;
//   int16: two's complement, one register.
// Word order (32-bit types): high_first = the register at the lower address holds the high
// 16 bits (ABCD), low_first = it holds the low 16 bits (CDAB). byte_swap swaps the two
// bytes inside every register (BADC, DCBA). Modbus itself sends each register big-endian.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/core/pose.hpp"

#include <cstddef>
#include <cstdint>

namespace seamtrack::hal::modbus {

struct Encoding {
  config::ModbusValueType type = config::ModbusValueType::float32;
  config::ModbusWordOrder order = config::ModbusWordOrder::high_first;
  bool byte_swap = false;
};

/// Registers per value: 2 for float32 and int32, 1 for int16.
constexpr int registers_per_value(config::ModbusValueType t) noexcept {
  return t == config::ModbusValueType::int16 ? 1 : 2;
}

/// Registers of one value. False (out left unchanged) when value × scale is not finite or
/// does not fit the type (int16/int32 range after rounding to the nearest integer; float32
/// range).
bool encode_value(double value, double scale, const Encoding& e, std::uint16_t* out) noexcept;
/// One value from its registers, divided by the scale. False when the registers hold a
/// float32 NaN or infinity.
bool decode_value(const std::uint16_t* in, double scale, const Encoding& e, double& out) noexcept;

/// Six values (three linear with linear_scale, then three angular with angular_scale) into
/// 6 × registers_per_value registers. False when any does not encode (nothing written).
bool encode_six(const Vec3& linear, const Vec3& angular, double linear_scale, double angular_scale,
                const Encoding& e, std::uint16_t* out) noexcept;
/// The inverse of encode_six. False when any value does not decode.
bool decode_six(const std::uint16_t* in, double linear_scale, double angular_scale, const Encoding& e,
                Vec3& linear, Vec3& angular) noexcept;

/// The tool pose from its six values (x y z in mm; rx ry rz as rpy angles, R = Rz·Ry·Rx, or
/// as a rotation vector, in rad).
Transform pose_from_six(const Vec3& xyz_mm, const Vec3& rot_rad, config::ModbusOrientation o) noexcept;
/// The inverse (for tests and the documentation's examples).
void six_from_pose(const Transform& t, config::ModbusOrientation o, Vec3& xyz_mm, Vec3& rot_rad) noexcept;

}  // namespace seamtrack::hal::modbus
