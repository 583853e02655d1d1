// seamtrack locate: localise a job's workpiece in a measured cloud (MULTI §3.2.2, ASSY) and
// print the pose, the fit, each part's assembly variation and the welds in the base frame.
// seamtrack cloud: write the example stiffened-panel job, or a synthetic RGB-D cloud of a job.
#include "cli.hpp"

#if SEAMTRACK_HAVE_LOCATE
#include "seamtrack/job/job.hpp"
#include "seamtrack/locate/file_depth_camera.hpp"
#include "seamtrack/locate/locate.hpp"
#include "seamtrack/locate/synth.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <numbers>
#include <sstream>
#endif

namespace seamtrack::cli {

#if SEAMTRACK_HAVE_LOCATE
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// "X,Y,Z,RX,RY,RZ" in mm and degrees (robot pose convention, R = Rz·Ry·Rx).
bool parse_pose(const std::string& text, Transform& out, std::string& error) {
  return parse_pose_text(text, out, error);
}

nlohmann::ordered_json vec_json(const Vec3& v) {
  auto r = [](double x) { return std::round(x * 1e4) / 1e4; };
  return nlohmann::ordered_json::array({r(v.x()), r(v.y()), r(v.z())});
}
nlohmann::ordered_json pose_json(const Transform& t) {
  const XyzRxRyRz p = xyzrpy_from_transform(t);
  nlohmann::ordered_json j;
  j["xyz_mm"] = vec_json({p.x_mm, p.y_mm, p.z_mm});
  j["rpy_deg"] = vec_json(Vec3(p.rx_rad, p.ry_rad, p.rz_rad) / kDeg);
  return j;
}
std::string pose_text(const Transform& t) {
  const XyzRxRyRz p = xyzrpy_from_transform(t);
  char buf[160];
  std::snprintf(buf, sizeof buf, "%.3f,%.3f,%.3f,%.4f,%.4f,%.4f", p.x_mm, p.y_mm, p.z_mm, p.rx_rad / kDeg,
                p.ry_rad / kDeg, p.rz_rad / kDeg);
  return buf;
}
std::string vec_text(const Vec3& v) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "[%.3f, %.3f, %.3f]", v.x(), v.y(), v.z());
  return buf;
}

std::optional<job::Job> load_job_or_report(const std::string& path, const char* cmd) {
  job::JobLoad jl = job::load_job(path);
  if (!jl.ok()) {
    for (const auto& e : jl.errors) std::cerr << "seamtrack " << cmd << ": " << e.to_string() << '\n';
    return std::nullopt;
  }
  return std::move(*jl.job);
}

struct LocateArgs {
  std::string job, cloud, camera_pose;
  bool json = false;
};

int run_locate(const LocateArgs& a) {
  const auto job = load_job_or_report(a.job, "locate");
  if (!job) return kBadInput;
  Transform base_T_camera = Transform::Identity();
  if (!a.camera_pose.empty()) {
    std::string err;
    if (!parse_pose(a.camera_pose, base_T_camera, err)) {
      std::cerr << "seamtrack locate: --camera-pose: " << err << '\n';
      return kBadInput;
    }
  }
  locate::FileDepthCamera camera(a.cloud);
  const hal::DepthGrab grab = camera.grab_cloud(1.0);
  if (!grab.ok) {
    std::cerr << "seamtrack locate: " << grab.error << '\n';
    return kBadInput;
  }
  auto created = locate::Localiser::from_job(*job);
  if (!created.localiser) {
    std::cerr << "seamtrack locate: " << a.job << ": " << created.error << '\n';
    return kBadInput;
  }
  const locate::Result r = created.localiser->locate(grab.points_mm, base_T_camera);
  const auto welds = locate::welds_in_base(*job, r);
  if (a.json) {
    nlohmann::ordered_json j;
    j["job"] = job->name;
    j["status"] = locate::to_string(r.status);
    j["reason"] = r.reason.empty() ? nullptr : nlohmann::ordered_json(r.reason);
    j["pose"] = pose_json(r.base_T_cad);
    j["fitness"] = std::round(r.fitness * 1e4) / 1e4;
    j["rmse_mm"] = std::round(r.rmse_mm * 1e4) / 1e4;
    j["seconds"] = std::round(r.seconds * 1e3) / 1e3;
    j["points"] = {{"input", r.filter.input}, {"after_pass_through", r.filter.after_pass_through},
                   {"after_voxel", r.filter.after_voxel}, {"background_plane", r.filter.background_plane},
                   {"after_outliers", r.filter.after_outliers}, {"model", r.model_points}};
    auto parts = nlohmann::ordered_json::array();
    for (const auto& p : r.parts) {
      nlohmann::ordered_json o;
      o["name"] = p.name;
      o["reference"] = p.reference;
      o["ok"] = p.ok;
      o["reason"] = p.reason.empty() ? nullptr : nlohmann::ordered_json(p.reason);
      o["variation_translation_mm"] = vec_json(p.variation.translation());
      o["variation_rotation_deg"] = std::round(rotation_angle_between(Mat3::Identity(), p.variation.linear()) / kDeg * 1e4) / 1e4;
      o["centroid_shift_mm"] = vec_json(p.centroid_shift_mm);
      o["fitness"] = std::round(p.fitness * 1e4) / 1e4;
      o["rmse_mm"] = std::round(p.rmse_mm * 1e4) / 1e4;
      o["measured_points"] = p.measured_points;
      parts.push_back(o);
    }
    j["parts"] = parts;
    auto wj = nlohmann::ordered_json::array();
    for (const auto& w : welds) {
      nlohmann::ordered_json o;
      o["name"] = w.name;
      o["part"] = w.part;
      o["start_mm"] = vec_json(w.start_mm);
      o["end_mm"] = vec_json(w.end_mm);
      o["start_posture_rpy_deg"] = vec_json(rpy_from_rotation(w.start_posture) / kDeg);
      o["scan_direction"] = vec_json(w.scan_direction);
      o["posture_change_mm"] = w.posture_change_mm ? vec_json(*w.posture_change_mm) : nullptr;
      wj.push_back(o);
    }
    j["welds"] = wj;
    std::cout << j.dump(2) << '\n';
  } else {
    std::printf("job %s: %s%s%s\n", job->name.c_str(), locate::to_string(r.status), r.reason.empty() ? "" : ": ",
                r.reason.c_str());
    std::printf("pose (X,Y,Z mm, RX,RY,RZ deg): %s\n", pose_text(r.base_T_cad).c_str());
    std::printf("fitness %.3f, inlier RMSE %.3f mm, %.2f s; points %zu -> %zu (background plane %zu), model %zu\n",
                r.fitness, r.rmse_mm, r.seconds, r.filter.input, r.filter.after_outliers, r.filter.background_plane,
                r.model_points);
    for (const auto& p : r.parts) {
      if (p.reference) {
        std::printf("part %-14s reference, fitness %.3f\n", p.name.c_str(), p.fitness);
        continue;
      }
      std::printf("part %-14s T_AV %s mm, %.3f deg; centroid shift %s mm; fitness %.3f%s%s\n", p.name.c_str(),
                  vec_text(p.variation.translation()).c_str(),
                  rotation_angle_between(Mat3::Identity(), p.variation.linear()) / kDeg,
                  vec_text(p.centroid_shift_mm).c_str(), p.fitness, p.ok ? "" : ": ", p.reason.c_str());
    }
    for (const auto& w : welds) {
      std::printf("weld %-16s start %s end %s mm, start posture (deg) %s\n", w.name.c_str(), vec_text(w.start_mm).c_str(),
                  vec_text(w.end_mm).c_str(), vec_text(rpy_from_rotation(w.start_posture) / kDeg).c_str());
    }
  }
  return r.ok() ? kOk : kFailed;
}

/// The simulated cell's scenario of a scanned job (seamtrackd --job on the simulated cell):
/// each weld's TRUE seam (its part at its true place) as a fillet workpiece, the first as
/// `workpiece`, the torch starting 40 mm above its start.
std::string write_job_scenario(const std::string& path, const job::Job& job, const locate::ScanSpec& s) {
  const locate::Result truth = locate::true_result(job, s.base_T_cad, s.variations);
  const std::vector<locate::WeldInBase> welds = locate::welds_in_base(job, truth);
  std::ofstream f(path);
  if (!f) return "cannot write " + path;
  auto v3 = [](const Vec3& v) {
    char b[128];
    std::snprintf(b, sizeof b, "[%.4f, %.4f, %.4f]", v.x(), v.y(), v.z());
    return std::string(b);
  };
  f << "# The simulated cell of job '" << job.name << "' as scanned (seamtrack cloud --scenario-out): each weld's\n"
    << "# true seam; the torch starts 40 mm above the first weld's start.\n"
    << "seed: " << s.seed << "\nduration_s: 3600\n";
  for (std::size_t i = 0; i < welds.size(); ++i) {
    const job::Weld& w = job.welds[i];
    if (w.joint != config::JointType::fillet) return w.name + ": the simulated cell builds fillet welds only";
    const std::string ind = i == 0 ? "  " : "    ";
    f << (i == 0 ? "workpiece:\n" : (i == 1 ? "more_workpieces:\n  - " : "  - "));
    f << (i == 0 ? ind : "") << "joint: fillet\n"
      << ind << "groove_angle_deg: 90\n"
      << ind << "up: " << v3(-welds[i].start_posture.col(2)) << "   # out of the corner, toward the torch\n"
      << ind << "seam:\n"
      << ind << "  points_mm: [" << v3(welds[i].start_mm) << ", " << v3(welds[i].end_mm) << "]   # " << w.name << "\n";
  }
  f << "imaging:\n  pixel_noise: 2\nrobot:\n  start_offset_mm: [0, 0, 40]\nfaults: []\n";
  return f ? std::string() : "cannot write " + path;
}

struct CloudArgs {
  std::string write_panel, job, out, placement = "800,0,0,0,0,30", camera_pose, scenario_out;
  std::vector<std::string> vary;
  std::uint64_t seed = 1;
  double noise_mm = 0.5;
  bool json = false;
};

int run_cloud(const CloudArgs& a) {
  if (!a.write_panel.empty()) {
    const std::string err = locate::write_panel_job(a.write_panel, "panel", locate::stiffened_panel());
    if (!err.empty()) {
      std::cerr << "seamtrack cloud: " << err << '\n';
      return kFailed;
    }
    std::cout << a.write_panel << "/panel.yaml\n";
    return kOk;
  }
  if (a.job.empty() || a.out.empty()) {
    std::cerr << "seamtrack cloud: expected --write-panel DIR, or --job FILE and --out CLOUD.ply\n";
    return kBadInput;
  }
  const auto job = load_job_or_report(a.job, "cloud");
  if (!job) return kBadInput;
  std::vector<locate::PartModel> parts;
  for (const auto& p : job->parts) {
    auto m = locate::read_mesh(p.file);
    if (!m.mesh) {
      std::cerr << "seamtrack cloud: " << m.error << '\n';
      return kBadInput;
    }
    parts.push_back({p.name, std::move(*m.mesh)});
  }
  locate::ScanSpec s;
  std::string err;
  if (!parse_pose(a.placement, s.base_T_cad, err)) {
    std::cerr << "seamtrack cloud: --placement: " << err << '\n';
    return kBadInput;
  }
  for (const std::string& v : a.vary) {
    const auto eq = v.find('=');
    Transform t;
    if (eq == std::string::npos || !job->find_part(v.substr(0, eq)) ||
        !parse_pose(v.substr(eq + 1) + (std::count(v.begin(), v.end(), ',') == 2 ? ",0,0,0" : ""), t, err)) {
      std::cerr << "seamtrack cloud: --vary " << v << ": expected PART=DX,DY,DZ[,RX,RY,RZ] (mm, deg) with a part of the job"
                << (err.empty() ? "" : " (" + err + ")") << '\n';
      return kBadInput;
    }
    s.variations[v.substr(0, eq)] = t;
  }
  if (!a.camera_pose.empty()) {
    if (!parse_pose(a.camera_pose, s.base_T_camera, err)) {
      std::cerr << "seamtrack cloud: --camera-pose: " << err << '\n';
      return kBadInput;
    }
  } else {
    // 1.1 m from the model's centre, 30° off the vertical.
    Vec3 c = Vec3::Zero();
    std::size_t n = 0;
    for (const auto& p : parts)
      for (const Vec3& v : p.mesh.vertices) {
        c += v;
        ++n;
      }
    c = s.base_T_cad * (c / static_cast<double>(n));
    const Vec3 eye = c + 1100 * Vec3(std::sin(30 * kDeg) * std::cos(200 * kDeg), std::sin(30 * kDeg) * std::sin(200 * kDeg),
                                     std::cos(30 * kDeg));
    s.base_T_camera = locate::look_at(eye, c);
  }
  s.seed = a.seed;
  s.depth_noise_mm = a.noise_mm;
  const locate::Cloud cloud = locate::synthetic_scan(parts, s);
  if (std::string e = locate::write_cloud(a.out, cloud); !e.empty()) {
    std::cerr << "seamtrack cloud: " << e << '\n';
    return kFailed;
  }
  if (!a.scenario_out.empty()) {
    if (std::string e = write_job_scenario(a.scenario_out, *job, s); !e.empty()) {
      std::cerr << "seamtrack cloud: --scenario-out: " << e << '\n';
      return kFailed;
    }
  }
  if (a.json) {
    nlohmann::ordered_json j;
    j["cloud"] = a.out;
    j["points"] = cloud.size();
    j["placement"] = pose_json(s.base_T_cad);
    j["camera_pose"] = pose_text(s.base_T_camera);
    std::cout << j.dump(2) << '\n';
  } else {
    std::printf("%s: %zu points; camera pose (for locate --camera-pose): %s\n", a.out.c_str(), cloud.size(),
                pose_text(s.base_T_camera).c_str());
  }
  return kOk;
}

}  // namespace
#endif

Run add_locate(CLI::App& app) {
  auto* sub = app.add_subcommand("locate", "Localise a job's workpiece in a measured point cloud (pose, parts, welds)");
#if SEAMTRACK_HAVE_LOCATE
  auto a = std::make_shared<LocateArgs>();
  sub->add_option("--job", a->job, "Job file (YAML)")->required();
  sub->add_option("--cloud", a->cloud, "Measured cloud (PLY, PCD), camera frame, mm")->required();
  sub->add_option("--camera-pose", a->camera_pose,
                  "Where the camera was, base frame: X,Y,Z,RX,RY,RZ (mm, deg); default: the cloud is in the base frame");
  sub->add_flag("--json", a->json, "JSON output");
  return [a] { return run_locate(*a); };
#else
  return [] {
    std::cerr << "seamtrack locate: built without Open3D (install libopen3d-dev and reconfigure)\n";
    return kFailed;
  };
#endif
}

Run add_cloud(CLI::App& app) {
  auto* sub = app.add_subcommand("cloud", "Write the example stiffened-panel job, or a synthetic RGB-D cloud of a job");
#if SEAMTRACK_HAVE_LOCATE
  auto a = std::make_shared<CloudArgs>();
  sub->add_option("--write-panel", a->write_panel, "Write the stiffened panel's meshes and panel.yaml into DIR");
  sub->add_option("--job", a->job, "Job file whose model is scanned");
  sub->add_option("--out", a->out, "Cloud file to write (.ply, .pcd), camera frame");
  sub->add_option("--placement", a->placement, "Workpiece pose in the base frame X,Y,Z,RX,RY,RZ (mm, deg)")->capture_default_str();
  sub->add_option("--vary", a->vary, "Assembly variation PART=DX,DY,DZ[,RX,RY,RZ] (mm, deg; CAD frame), repeatable");
  sub->add_option("--camera-pose", a->camera_pose, "Camera pose X,Y,Z,RX,RY,RZ; default 1.1 m away, 30° off vertical");
  sub->add_option("--seed", a->seed, "Seed of the noise and clutter")->capture_default_str();
  sub->add_option("--noise-mm", a->noise_mm, "Depth noise sigma at 1 m (grows with depth²)")->capture_default_str();
  sub->add_option("--scenario-out", a->scenario_out,
                  "Also write the simulated cell's scenario of the scanned workpiece (its welds' true seams, "
                  "the torch starting above the first) for seamtrackd --job on the simulated cell");
  sub->add_flag("--json", a->json, "JSON output");
  return [a] { return run_cloud(*a); };
#else
  return [] {
    std::cerr << "seamtrack cloud: built without Open3D (install libopen3d-dev and reconfigure)\n";
    return kFailed;
  };
#endif
}

}  // namespace seamtrack::cli
