// seamtrackd: the seam-tracking daemon of one welding cell.
#include "seamtrack/config/cell_config.hpp"
#include "seamtrack/job/taught_weld.hpp"
#include "seamtrack/runtime/check_config.hpp"
#include "seamtrack/runtime/daemon.hpp"
#include "seamtrack/runtime/logging.hpp"
#include "seamtrack/version.hpp"

#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#if SEAMTRACK_HAVE_LOCATE
#include "seamtrack/job/job.hpp"
#include "seamtrack/locate/file_depth_camera.hpp"
#include "seamtrack/locate/locate.hpp"
#include "job_plan.hpp"

#include <numbers>
#endif

#include <atomic>
#include <csignal>
#include <iostream>

namespace {

std::atomic<bool> g_stop{false}, g_reload{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler stores to it");

extern "C" void on_signal(int) { g_stop.store(true, std::memory_order_release); }
extern "C" void on_hangup(int) { g_reload.store(true, std::memory_order_release); }

struct JobArgs {
  std::string job, cloud, camera_pose;
  int max_welds = 0;
};

#if SEAMTRACK_HAVE_LOCATE
/// --job: the workpiece localised in the measured cloud (MULTI §3.2.2, ASSY), its welds
/// placed with their parts; false (logged) when a file is bad or the match is refused.
bool localise_job(const JobArgs& a, seamtrack::runtime::DaemonJob& out) {
  using namespace seamtrack;
  constexpr double kDeg = std::numbers::pi / 180.0;
  const job::JobLoad jl = job::load_job(a.job);
  if (!jl.ok()) {
    spdlog::error("--job {}: not a valid job:", a.job);
    for (const auto& e : jl.errors) spdlog::error("  {}", e.to_string());
    return false;
  }
  const job::Job& job = *jl.job;
  Transform base_T_camera = Transform::Identity();
  if (std::string err; !a.camera_pose.empty() && !parse_pose_text(a.camera_pose, base_T_camera, err)) {
    spdlog::error("--camera-pose: {}", err);
    return false;
  }
  locate::FileDepthCamera camera(a.cloud);
  const hal::DepthGrab grab = camera.grab_cloud(1.0);
  if (!grab.ok) {
    spdlog::error("--cloud: {}", grab.error);
    return false;
  }
  auto made = locate::Localiser::from_job(job);
  if (!made.localiser) {
    spdlog::error("--job {}: {}", a.job, made.error);
    return false;
  }
  const locate::Localiser& loc = *made.localiser;
  const locate::Result r = loc.locate(grab.points_mm, base_T_camera);
  const XyzRxRyRz pose = xyzrpy_from_transform(r.base_T_cad);
  spdlog::info("job '{}' localised in {:.2f} s: {}{}{}; fitness {:.3f}, rmse {:.3f} mm; pose [{:.2f}, {:.2f}, {:.2f}] mm "
               "[{:.3f}, {:.3f}, {:.3f}] deg",
               job.name, r.seconds, locate::to_string(r.status), r.reason.empty() ? "" : ": ", r.reason, r.fitness,
               r.rmse_mm, pose.x_mm, pose.y_mm, pose.z_mm, pose.rx_rad / kDeg, pose.ry_rad / kDeg, pose.rz_rad / kDeg);
  for (const locate::PartResult& p : r.parts)
    if (!p.reference)
      spdlog::info("  part {}: {}, shifted [{:.2f}, {:.2f}, {:.2f}] mm from its CAD place", p.name,
                   p.ok ? "ok" : "not matched", p.centroid_shift_mm.x(), p.centroid_shift_mm.y(),
                   p.centroid_shift_mm.z());
  if (!r.ok()) {
    spdlog::error("--job {}: the localisation was refused: no job to run", a.job);
    return false;
  }
  const std::vector<locate::WeldInBase> placed = locate::welds_in_base(job, r);
  out.name = job.name;
  out.welds.clear();
  for (std::size_t i = 0; i < placed.size() && (a.max_welds <= 0 || static_cast<int>(i) < a.max_welds); ++i) {
    const job::Weld& w = job.welds[i];
    const runtime::JobWeldPlan p = programs::plan_weld(w, placed[i]);
    spdlog::info("  weld {}: x0 [{:.2f}, {:.2f}, {:.2f}] mm, x1 [{:.2f}, {:.2f}, {:.2f}] mm", w.name, p.planned_start_mm.x(),
                 p.planned_start_mm.y(), p.planned_start_mm.z(), placed[i].end_mm.x(), placed[i].end_mm.y(),
                 placed[i].end_mm.z());
    out.welds.push_back(p);
  }
  // The moves between welds cross 30 mm above the whole workpiece as localised: the top of
  // the model's bounding box along the CAD Z (the tallest part), the CAD Z being its up.
  double top = -1e18;
  for (const locate::PartModel& m : loc.parts())
    for (const Vec3& v : m.mesh.vertices) top = std::max(top, v.z());
  out.runner.transit.up = r.base_T_cad.linear().col(2);
  out.runner.transit.plane_point_mm = r.base_T_cad * Vec3(0, 0, top);
  out.runner.transit.clearance_mm = 30;
  return !out.welds.empty();
}
#endif

/// --weld: one seam taught in the base frame, a job of one weld (no localisation).
bool taught_weld_job(const std::string& path, const seamtrack::config::CellConfig& cell,
                     seamtrack::runtime::DaemonJob& out) {
  using namespace seamtrack;
  const job::TaughtWeldLoad tl = job::load_taught_weld(path);
  if (!tl.ok()) {
    spdlog::error("--weld {}: not a valid taught weld:", path);
    for (const auto& e : tl.errors) spdlog::error("  {}", e.to_string());
    return false;
  }
  const job::TaughtWeld& w = *tl.weld;
  if (w.joint && *w.joint != cell.joint.type) {
    spdlog::error("--weld {}: the seam is a {} joint but the cell's joint.type is {}", path, config::to_string(*w.joint),
                  config::to_string(cell.joint.type));
    return false;
  }
  runtime::SingleSeam ss;
  ss.name = w.name.empty() ? std::string("seam") : w.name;
  ss.start_mm = w.start_mm;
  ss.frame = w.start_posture();
  ss.end_mm = w.end_mm;
  ss.search = w.search;
  ss.clearance_mm = w.clearance_mm;
  out = runtime::single_seam_job(ss, cell.joint.type);
  const runtime::JobWeldPlan& p = out.welds.front();
  spdlog::info("seam '{}' taught at [{:.2f}, {:.2f}, {:.2f}] mm along [{:.3f}, {:.3f}, {:.3f}], {}; start {}", p.name,
               w.start_mm.x(), w.start_mm.y(), w.start_mm.z(), w.direction.x(), w.direction.y(), w.direction.z(),
               w.end_mm ? fmt::format("ending at [{:.2f}, {:.2f}, {:.2f}] mm", w.end_mm->x(), w.end_mm->y(), w.end_mm->z())
                        : std::string("to the plates' end"),
               w.search ? "searched" : "as taught");
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"seamtrackd: real-time laser seam tracking for robotic arc welding (one cell per config file)",
               "seamtrackd"};
  app.set_version_flag("--version", std::string("seamtrackd ") + seamtrack::kVersion);
  std::string config_path, check_path, log_level;
  app.add_option("--config,-c", config_path, "Cell config file (YAML) to run")->type_name("FILE");
  app.add_option("--check-config", check_path,
                 "Validate a cell config and exit: 0 valid (one-line summary), 2 invalid (all errors), "
                 "1 unreadable")
      ->type_name("FILE");
  app.add_option("--log-level", log_level, "Override logging.level: trace|debug|info|warn|error|critical|off");
  seamtrack::runtime::DaemonOptions run;
  app.add_option("--scenario", run.scenario,
                 "Simulated cell only: the scenario to run instead of camera.sim.scenario")
      ->type_name("FILE");
  app.add_option("--run-for-s", run.max_run_s, "Stop after this many seconds (0: until SIGTERM / SIGINT)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_flag("--start", run.start, "Start the job at once (as `seamtrack ctl start`); else wait IDLE for it");
  app.add_flag("--once", run.once,
               "Exit when the first job ends: 0 the seam finished or a stop was asked, 3 a fault");
  JobArgs job;
  auto* job_opt = app.add_option("--job", job.job,
                                 "A multi-weld job (YAML, docs/jobs.md): localised at start-up in --cloud, each start "
                                 "runs its welds")
                      ->type_name("FILE");
  app.add_option("--cloud", job.cloud, "With --job: the measured point cloud of the workpiece (PLY or PCD)")
      ->type_name("FILE")
      ->needs(job_opt);
  app.add_option("--camera-pose", job.camera_pose,
                 "With --job: the RGB-D camera's pose in the robot base, X,Y,Z,RX,RY,RZ (mm, deg)")
      ->needs(job_opt);
  app.add_option("--welds", job.max_welds, "With --job: only its first N welds (default all)")->needs(job_opt);
  std::string weld_path;
  app.add_option("--weld", weld_path,
                 "One seam taught in the robot's base frame (YAML, docs/jobs.md \"A single seam\"): each start "
                 "moves to its scan pose, searches its start and tracks it, arc on from the start to the end")
      ->type_name("FILE")
      ->excludes(job_opt);
  CLI11_PARSE(app, argc, argv);

  if (!check_path.empty()) return seamtrack::check_config(check_path, std::cout, std::cerr);
  if (config_path.empty()) {
    std::cerr << "seamtrackd: --config FILE is required (or --check-config FILE); see --help\n";
    return 2;
  }

  const auto loaded = seamtrack::config::load_cell_config(config_path);
  if (!loaded.ok()) {
    for (const auto& e : loaded.errors) std::cerr << e.to_string() << '\n';
    return loaded.unreadable ? 1 : 2;
  }
  const seamtrack::config::CellConfig& cfg = *loaded.config;

  seamtrack::logging::Settings ls = seamtrack::logging::settings_from(cfg.logging);
  if (!log_level.empty()) {
    const auto lvl = seamtrack::logging::parse_level(log_level);
    if (!lvl) {
      std::cerr << "seamtrackd: --log-level: unknown level '" << log_level
                << "' (expected trace, debug, info, warn, error, critical or off)\n";
      return 2;
    }
    ls.level = *lvl;
  }
  try {
    seamtrack::logging::init("seamtrackd", ls);
  } catch (const std::exception& e) {
    std::cerr << "seamtrackd: " << e.what() << '\n';
    return 1;
  }
  spdlog::info("seamtrackd {} starting: {}", seamtrack::kVersion, seamtrack::config::summary(cfg));
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  struct sigaction hup {};
  hup.sa_handler = on_hangup;
  sigemptyset(&hup.sa_mask);
  sigaction(SIGHUP, &hup, nullptr);
  run.config_path = config_path;
  if (!weld_path.empty()) {
    seamtrack::runtime::DaemonJob dj;
    if (!taught_weld_job(weld_path, cfg, dj)) {
      seamtrack::logging::shutdown();
      return 1;
    }
    run.job = std::move(dj);
  }
  if (!job.job.empty()) {
#if SEAMTRACK_HAVE_LOCATE
    if (job.cloud.empty()) {
      spdlog::error("--job needs --cloud FILE: the measured cloud to localise the workpiece in");
      seamtrack::logging::shutdown();
      return 1;
    }
    seamtrack::runtime::DaemonJob dj;
    if (!localise_job(job, dj)) {
      seamtrack::logging::shutdown();
      return 1;
    }
    run.job = std::move(dj);
#else
    spdlog::error("--job: this build has no localisation (Open3D was not found: apt install libopen3d-dev)");
    seamtrack::logging::shutdown();
    return 1;
#endif
  }
  const int rc = seamtrack::runtime::run_daemon(cfg, run, g_stop, g_reload);
  seamtrack::logging::shutdown();
  return rc;
}
