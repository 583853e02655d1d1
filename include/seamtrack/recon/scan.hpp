#pragma once
// A segmented laser scan (RECON §2.2) and its on-disk format, parsed from text.
//
// The robot drives the sensor along straight segments; within a segment the sensor records
// `profiles` laser profiles at equal steps, and the robot pose is known at the segment's first
// and last profile. Each profile is a row of 3D points in the sensor (camera) frame, one per
// camera column (the point index j of RECON eq. 2). The pose of profile k of a segment is
// interpolated between the two poses (RECON eq. 1; linear in translation, SLERP in rotation).
//
// Pure code: the parsers take the files' text; the caller reads the files (docs/reconstruction.md
// has the format). Parsing never throws: errors name the file and line.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/core/pose.hpp"

#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace seamtrack::recon {

/// One measured point of a profile: its column (the point index across the stripe) and its
/// position in the profile frame (mm).
struct ProfilePoint {
  int column = 0;
  Vec3 p = Vec3::Zero();
};

struct Profile {
  std::vector<ProfilePoint> points;  // increasing column, no column twice
};

struct Segment {
  Transform start_pose = Transform::Identity();  // base_T_tool at the first profile
  Transform end_pose = Transform::Identity();    // base_T_tool at the last profile
  std::vector<Profile> profiles;                 // >= 2
  std::string file;                              // the profile file it came from (messages)
};

/// The frame the profile points are given in.
enum class ProfileFrame { camera, tool };
const char* to_string(ProfileFrame f);

/// The scanned joint (optional in scan.yaml; the cell config's joint otherwise).
struct ScanJoint {
  config::JointType type = config::JointType::lap;
  double thickness_mm = 0;       // lap: upper sheet; v_groove: plate
  double groove_angle_rad = 0;   // v_groove: included angle
};

struct Scan {
  ProfileFrame frame = ProfileFrame::camera;
  std::optional<ScanJoint> joint;
  Vec3 up = Vec3::UnitZ();  // base-frame direction out of the material (height of eq. 2)
  std::vector<Segment> segments;
  std::string truth_file;   // optional: a truth.json next to scan.yaml (simulated scans)
  std::size_t profile_count() const;
  std::size_t point_count() const;
};

/// scan.yaml as parsed: the segments with their file names and profile counts, no profiles yet.
struct ScanIndexEntry {
  Transform start_pose = Transform::Identity();
  Transform end_pose = Transform::Identity();
  int profiles = 0;
  std::string file;
};
struct ScanIndex {
  ProfileFrame frame = ProfileFrame::camera;
  std::optional<ScanJoint> joint;
  Vec3 up = Vec3::UnitZ();
  std::vector<ScanIndexEntry> segments;
  std::string truth_file;
};

struct ParseError {
  std::string file;
  int line = 0;  // 0: the file as a whole
  std::string message;
  std::string to_string() const;  // "file:line: message"
};

/// scan.yaml text -> index. Every error found is listed.
bool parse_scan_index(std::string_view yaml_text, const std::string& file_name, ScanIndex& out,
                      std::vector<ParseError>& errors);

/// One segment's profile CSV (header `profile,column,x_mm,y_mm,z_mm`, one row per point) ->
/// `profiles` profiles (a profile without points is allowed). Stops at the first 20 errors.
bool parse_profiles_csv(std::string_view csv_text, const std::string& file_name, int profiles,
                        std::vector<Profile>& out, std::vector<ParseError>& errors);

/// The text of scan.yaml and of one segment's CSV, for writers (the scan simulator).
std::string format_scan_index(const ScanIndex& index);
std::string format_profiles_csv(const std::vector<Profile>& profiles);

}  // namespace seamtrack::recon
