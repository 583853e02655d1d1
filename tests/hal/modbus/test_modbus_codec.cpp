// The register encoding of the modbus backends (pure functions).
#include "modbus_codec.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>

namespace seamtrack::hal::modbus {
namespace {

using config::ModbusValueType;
using config::ModbusWordOrder;

Encoding enc(ModbusValueType t, ModbusWordOrder o = ModbusWordOrder::high_first, bool swap = false) {
  Encoding e;
  e.type = t;
  e.order = o;
  e.byte_swap = swap;
  return e;
}

// 123.456f = 0x42F6E979: the example value of docs/protocols.md.
TEST(ModbusCodec, Float32InTheFourOrders) {
  std::uint16_t r[2] = {};
  ASSERT_TRUE(encode_value(123.456, 1, enc(ModbusValueType::float32), r));
  EXPECT_EQ(r[0], 0x42F6);  // ABCD
  EXPECT_EQ(r[1], 0xE979);
  ASSERT_TRUE(encode_value(123.456, 1, enc(ModbusValueType::float32, ModbusWordOrder::low_first), r));
  EXPECT_EQ(r[0], 0xE979);  // CDAB
  EXPECT_EQ(r[1], 0x42F6);
  ASSERT_TRUE(encode_value(123.456, 1, enc(ModbusValueType::float32, ModbusWordOrder::high_first, true), r));
  EXPECT_EQ(r[0], 0xF642);  // BADC
  EXPECT_EQ(r[1], 0x79E9);
  ASSERT_TRUE(encode_value(123.456, 1, enc(ModbusValueType::float32, ModbusWordOrder::low_first, true), r));
  EXPECT_EQ(r[0], 0x79E9);  // DCBA
  EXPECT_EQ(r[1], 0xF642);
  for (auto o : {ModbusWordOrder::high_first, ModbusWordOrder::low_first})
    for (bool s : {false, true}) {
      const Encoding e = enc(ModbusValueType::float32, o, s);
      ASSERT_TRUE(encode_value(-0.015625, 1, e, r));
      double back = 0;
      ASSERT_TRUE(decode_value(r, 1, e, back));
      EXPECT_EQ(back, -0.015625);
    }
}

TEST(ModbusCodec, Int32AndInt16WithScale) {
  std::uint16_t r[2] = {};
  // -12.34 mm at 0.01 mm per count = -1234 = 0xFFFFFB2E.
  ASSERT_TRUE(encode_value(-12.34, 100, enc(ModbusValueType::int32), r));
  EXPECT_EQ(r[0], 0xFFFF);
  EXPECT_EQ(r[1], 0xFB2E);
  double back = 0;
  ASSERT_TRUE(decode_value(r, 100, enc(ModbusValueType::int32), back));
  EXPECT_NEAR(back, -12.34, 1e-12);
  ASSERT_TRUE(encode_value(-12.34, 100, enc(ModbusValueType::int32, ModbusWordOrder::low_first), r));
  EXPECT_EQ(r[0], 0xFB2E);
  EXPECT_EQ(r[1], 0xFFFF);
  ASSERT_TRUE(encode_value(-12.34, 100, enc(ModbusValueType::int16), r));
  EXPECT_EQ(r[0], 0xFB2E);
  ASSERT_TRUE(encode_value(-12.34, 100, enc(ModbusValueType::int16, ModbusWordOrder::high_first, true), r));
  EXPECT_EQ(r[0], 0x2EFB);
  ASSERT_TRUE(decode_value(r, 100, enc(ModbusValueType::int16, ModbusWordOrder::high_first, true), back));
  EXPECT_NEAR(back, -12.34, 1e-12);
  // Rounded to the nearest count.
  ASSERT_TRUE(encode_value(0.006, 100, enc(ModbusValueType::int16), r));
  EXPECT_EQ(r[0], 1);
}

TEST(ModbusCodec, RefusesWhatDoesNotFit) {
  std::uint16_t r[2] = {0xAAAA, 0xAAAA};
  EXPECT_FALSE(encode_value(327.68, 100, enc(ModbusValueType::int16), r));   // 32768 counts
  EXPECT_TRUE(encode_value(327.67, 100, enc(ModbusValueType::int16), r));
  EXPECT_FALSE(encode_value(-327.69, 100, enc(ModbusValueType::int16), r));
  EXPECT_FALSE(encode_value(3e7, 100, enc(ModbusValueType::int32), r));
  EXPECT_FALSE(encode_value(1e39, 1, enc(ModbusValueType::float32), r));
  EXPECT_FALSE(encode_value(std::nan(""), 1, enc(ModbusValueType::float32), r));
  EXPECT_FALSE(encode_value(std::numeric_limits<double>::infinity(), 1, enc(ModbusValueType::int32), r));
  // A NaN or an infinity read back is refused.
  const std::uint16_t nan_regs[2] = {0x7FC0, 0x0000};
  const std::uint16_t inf_regs[2] = {0x7F80, 0x0000};
  double v = 1;
  EXPECT_FALSE(decode_value(nan_regs, 1, enc(ModbusValueType::float32), v));
  EXPECT_FALSE(decode_value(inf_regs, 1, enc(ModbusValueType::float32), v));
}

TEST(ModbusCodec, SixValuesRoundTripAndRefuseAsAWhole) {
  for (auto t : {ModbusValueType::float32, ModbusValueType::int32, ModbusValueType::int16}) {
    const Encoding e = enc(t, ModbusWordOrder::low_first);
    std::uint16_t r[12] = {};
    const Vec3 lin(10.5, -20.25, 3), ang(0.1, -0.2, 0.3);
    ASSERT_TRUE(encode_six(lin, ang, 10, 1000, e, r));
    Vec3 l, a;
    ASSERT_TRUE(decode_six(r, 10, 1000, e, l, a));
    EXPECT_NEAR((l - lin).norm(), 0, 0.1);  // int16 at 0.1 mm per count: rounding
    EXPECT_NEAR((a - ang).norm(), 0, 0.001);
    std::uint16_t before[12];
    std::copy(r, r + 12, before);
    EXPECT_FALSE(encode_six(lin, Vec3(0, 0, 1e36), 10, 1000, e, r));
    EXPECT_TRUE(std::equal(r, r + 12, before));  // nothing written
  }
}

TEST(ModbusCodec, PoseOrientations) {
  const Vec3 rpy(0.1, -0.4, 2.0);
  const Transform t = pose_from_six(Vec3(1, 2, 3), rpy, config::ModbusOrientation::rpy);
  EXPECT_TRUE(t.linear().isApprox(rotation_from_rpy(0.1, -0.4, 2.0), 1e-12));
  Vec3 xyz, rot;
  six_from_pose(t, config::ModbusOrientation::rotation_vector, xyz, rot);
  const Transform u = pose_from_six(xyz, rot, config::ModbusOrientation::rotation_vector);
  EXPECT_TRUE(u.matrix().isApprox(t.matrix(), 1e-12));
  six_from_pose(t, config::ModbusOrientation::rpy, xyz, rot);
  EXPECT_NEAR((rot - rpy).norm(), 0, 1e-12);
  EXPECT_NEAR((xyz - Vec3(1, 2, 3)).norm(), 0, 1e-12);
}

}  // namespace
}  // namespace seamtrack::hal::modbus
