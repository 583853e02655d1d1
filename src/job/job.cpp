// Job files: YAML -> job::Job through the shared schema reader, so a job file gets the same
// errors as a cell config ("file:line: key.path: what is wrong (expected ...)"), all at once.
#include "seamtrack/job/job.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <set>
#include <utility>

namespace seamtrack::job {

namespace {

using config::MapReader;

constexpr double kDeg = std::numbers::pi / 180.0;

bool mesh_extension_ok(const std::string& file) {
  std::string ext = std::filesystem::path(file).extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".stl" || ext == ".ply" || ext == ".obj";
}

config::Schema build_schema() {
  config::SchemaBuilder t;
  t.top_level_expectation("a mapping with the sections model and welds");
  t.str("name", "Name of the workpiece (for messages and reports).").def("\"\"");

  t.map("model", "The CAD model: one mesh file per part, all in the same CAD frame, in mm.")
      .required();
  t.map("model.parts", "The parts; at least one. Each weld is attached to one of them.")
      .sequence(1)
      .required();
  t.str("model.parts[].name", "Name of the part, unique in the job.").required();
  t.path("model.parts[].file",
         "Mesh file of the part: STL, PLY or OBJ, in mm (absolute, or relative to the job "
         "file's folder).")
      .required();
  t.str("model.reference_part",
        "The part whose pose is the workpiece pose; the other parts' assembly variations are "
        "relative to it.")
      .def_note("the first part");

  t.map("welds", "The welds, MULTI Table 1's global parameters in the CAD frame; at least one.")
      .sequence(1)
      .required();
  t.str("welds[].name", "Name of the weld, unique in the job.").required();
  t.str("welds[].part", "The part the weld is attached to (it moves with that part).").required();
  t.choice("welds[].joint", config::names_of(config::all_joint_types), "Joint type.")
      .required()
      .noun("joint type");
  t.vec3("welds[].start_mm", "mm", -100000, 100000, "Start point x0, CAD frame.").required();
  t.vec3("welds[].end_mm", "mm", -100000, 100000, "End point x1, CAD frame; not x0.").required();
  t.vec3("welds[].start_posture_rpy_deg", "deg", -360, 360,
         "Start posture R_t of the torch, CAD frame, as fixed-axis angles [rx, ry, rz] "
         "(R = Rz·Ry·Rx, as the robot poses).")
      .required();
  t.vec3("welds[].scan_direction", "",
         "Scan direction Γ in the CAD frame (any length, non-zero): where to look for the exact "
         "start.")
      .def_note("from start_mm toward end_mm");
  t.number("welds[].travel_angle_deg", "deg", -89, 89, "Travel angle α.").required();
  t.number("welds[].work_angle_deg", "deg", -179, 179, "Work angle β, as the cell's tracking.work_angle_deg: about the path frame's X, 0 = the torch along the path frame's Z (a fillet's bisector).").required();
  t.number("welds[].pitch_mm", "mm", 0, 500, "Pitch d: distance torch to seam.").required();
  t.map("welds[].posture_change",
        "Posture-change point x_m and the α, β, d to use after it.")
      .def_note("none");
  t.vec3("welds[].posture_change.at_mm", "mm", -100000, 100000,
         "x_m, CAD frame; on the segment x0 … x1 (within 1 mm).")
      .required();
  t.number("welds[].posture_change.travel_angle_deg", "deg", -89, 89, "α after x_m.").required();
  t.number("welds[].posture_change.work_angle_deg", "deg", -179, 179, "β after x_m.").required();
  t.number("welds[].posture_change.pitch_mm", "mm", 0, 500, "d after x_m.").required();

  t.map("localisation", "Localisation parameters (MULTI §3.2.2, ASSY §3).").def_note("defaults");
  const LocateParams d;
  auto num = [&](const char* key, const char* unit, double lo, double hi, double def,
                 const char* what) {
    t.number(std::string("localisation.") + key, unit, lo, hi, what).def(config::format_number(def));
  };
  num("model_sample_spacing_mm", "mm", 0.2, 50, d.model_sample_spacing_mm,
      "Dense CAD cloud: one point per spacing² of surface (Poisson-disk).");
  num("voxel_mm", "mm", 0.2, 50, d.voxel_mm, "Fine voxel grid of the model and measured clouds (ICP).");
  num("coarse_voxel_mm", "mm", 0.5, 200, d.coarse_voxel_mm,
      "Voxel grid for the global alignment (FPFH + RANSAC); at least voxel_mm.");
  num("max_depth_mm", "mm", 1, 100000, d.max_depth_mm,
      "Z_d: pass-through filter, measured points with 0 < z ≤ Z_d in the camera frame are kept.");
  num("outlier_radius_mm", "mm", 0.1, 500, d.outlier_radius_mm, "Radius outlier removal: radius.");
  t.integer("localisation.outlier_min_neighbours", "", 0, 1000,
            "Radius outlier removal: fewest neighbours within the radius to keep a point.")
      .def(std::to_string(d.outlier_min_neighbours));
  t.boolean("localisation.remove_background_plane",
            "Remove the largest plane of the measured cloud (RANSAC) when it is larger than "
            "half the model's surface area, i.e. larger than the workpiece could show: the floor "
            "or the table it stands on.")
      .def(d.remove_background_plane ? "true" : "false");
  num("background_plane_distance_mm", "mm", 0.1, 100, d.background_plane_distance_mm,
      "Inlier distance of that plane (the workpiece must stand further than this above it).");
  t.choice("localisation.global_alignment", config::names_of(all_global_alignments),
           "Initial pose: plane_sweep (the reference part's largest face laid on the measured "
           "cloud's largest plane, the yaw about it swept in yaw_steps, each refined by coarse "
           "ICP) or fpfh_ransac (FPFH features + RANSAC, up to 3 seeds).")
      .def("plane_sweep")
      .noun("global alignment");
  t.integer("localisation.yaw_steps", "", 4, 360, "plane_sweep: yaw hypotheses over the full circle.")
      .def(std::to_string(d.yaw_steps));
  num("feature_radius_mm", "mm", 1, 1000, d.feature_radius_mm, "FPFH feature radius.");
  num("ransac_distance_mm", "mm", 0.1, 500, d.ransac_distance_mm, "RANSAC inlier distance.");
  t.integer("localisation.ransac_iterations", "", 100, 10000000, "RANSAC iterations (most).")
      .def(std::to_string(d.ransac_iterations));
  num("icp_distance_mm", "mm", 0.1, 500, d.icp_distance_mm,
      "ICP correspondence distance of the first stage (halved per stage).");
  num("icp_final_distance_mm", "mm", 0.05, 500, d.icp_final_distance_mm,
      "ICP correspondence distance of the last stage, also the inlier distance of fitness and "
      "RMSE; at most icp_distance_mm.");
  num("part_search_mm", "mm", 0.5, 200, d.part_search_mm,
      "Largest expected assembly variation of a part (per-part GICP search distance).");
  num("min_fitness", "", 0, 1, d.min_fitness,
      "Refuse the match (the assembly, or a part) below this fitness: of the measured points "
      "whose camera ray meets the posed model first, the share lying on it within "
      "icp_final_distance_mm rather than beyond it. Also the coarse stage's bar for trying "
      "more initial hypotheses.");
  num("max_rmse_mm", "mm", 0.01, 100, d.max_rmse_mm, "Refuse the match above this inlier RMSE.");
  t.integer("localisation.seed", "", 0, 2147483647, "Seed of RANSAC (same seed, same result).")
      .def(std::to_string(d.seed));

  return std::move(t).build("job");
}

class Loader {
 public:
  Loader(config::Context& ctx, std::string base_dir) : ctx_(&ctx), base_dir_(std::move(base_dir)) {}

  Job run(MapReader& root) {
    Job j;
    if (auto n = root.text("name")) j.name = *n;
    std::optional<std::string> reference;
    int reference_line = 0;
    if (auto m = root.mapping("model")) {
      std::set<std::string> names;
      std::size_t i = 0;
      for (MapReader& p : m->mappings("parts")) {
        Part part;
        const auto name = p.text("name");
        const auto file = p.file_path("file", base_dir_);
        if (name) {
          if (name->empty())
            p.error("name", "is empty (expected a part name)");
          else if (!names.insert(*name).second)
            p.error("name", "part " + config::quote(*name) + " is named twice (expected unique names)");
          part.name = *name;
        }
        if (file) {
          std::error_code ec;
          if (!mesh_extension_ok(*file))
            p.error("file", config::quote(*file) + " is not a mesh file (expected .stl, .ply or .obj)");
          else if (!std::filesystem::is_regular_file(*file, ec))
            p.error("file", config::quote(*file) + " does not exist (expected a mesh file)");
          part.file = *file;
        }
        j.parts.push_back(std::move(part));
        p.finish();
        ++i;
      }
      reference = m->text("reference_part");
      reference_line = m->line("reference_part");
      if (reference && m->has("reference_part") && !names.count(*reference))
        m->error("reference_part", "no part is named " + config::quote(*reference) +
                                       " (expected one of: " + join_names(j.parts) + ")");
      m->finish();
    }
    (void)reference_line;
    if (reference && !reference->empty())
      j.reference_part = *reference;
    else if (!j.parts.empty())
      j.reference_part = j.parts.front().name;

    std::set<std::string> weld_names;
    for (MapReader& w : root.mappings("welds")) {
      j.welds.push_back(read_weld(w, j, weld_names));
      w.finish();
    }
    if (auto l = root.mapping("localisation")) {
      read_locate(*l, j.locate);
      l->finish();
    }
    return j;
  }

 private:
  static std::string join_names(const std::vector<Part>& parts) {
    std::vector<std::string> n;
    for (const Part& p : parts) n.push_back(p.name);
    return config::join_list(n);
  }

  Weld read_weld(MapReader& r, const Job& j, std::set<std::string>& names) {
    Weld w;
    if (auto n = r.text("name")) {
      if (n->empty())
        r.error("name", "is empty (expected a weld name)");
      else if (!names.insert(*n).second)
        r.error("name", "weld " + config::quote(*n) + " is named twice (expected unique names)");
      w.name = *n;
    }
    if (auto p = r.text("part")) {
      if (!j.parts.empty() && !j.find_part(*p))
        r.error("part", "no part is named " + config::quote(*p) + " (expected one of: " +
                            join_names(j.parts) + ")");
      w.part = *p;
    }
    if (auto jt = r.choice("joint", config::all_joint_types)) w.joint = *jt;
    const auto x0 = r.vec3("start_mm");
    const auto x1 = r.vec3("end_mm");
    if (x0) w.start_mm = *x0;
    if (x1) w.end_mm = *x1;
    if (x0 && x1 && !((*x1 - *x0).norm() > 1e-3))
      r.error("end_mm", config::format_vec3(*x1) + " is the start point (expected an end point at "
                                                   "least 0.001 mm from start_mm)");
    if (auto rpy = r.vec3("start_posture_rpy_deg"))
      w.start_posture = rotation_from_rpy((*rpy)[0], (*rpy)[1], (*rpy)[2]);
    if (r.has("scan_direction")) {
      if (auto g = r.vec3("scan_direction")) {
        if (!(g->norm() > 1e-9))
          r.error("scan_direction",
                  config::format_vec3(*g) + " is not a direction (expected a non-zero vector)");
        else
          w.scan_direction = g->normalized();
      }
    } else {
      (void)r.vec3("scan_direction");
      if (x0 && x1 && (*x1 - *x0).norm() > 1e-3) w.scan_direction = (*x1 - *x0).normalized();
    }
    if (auto a = r.number("travel_angle_deg")) w.travel_angle_rad = *a;
    if (auto b = r.number("work_angle_deg")) w.work_angle_rad = *b;
    if (auto d = r.number("pitch_mm")) w.pitch_mm = *d;
    if (auto pc = r.mapping("posture_change")) {
      if (pc->present()) {
        PostureChange c;
        const auto at = pc->vec3("at_mm");
        const auto a = pc->number("travel_angle_deg");
        const auto b = pc->number("work_angle_deg");
        const auto d = pc->number("pitch_mm");
        if (at && x0 && x1) {
          const Vec3 seg = *x1 - *x0;
          const double len = seg.norm();
          if (len > 1e-3) {
            const double s = (*at - *x0).dot(seg) / (len * len);
            const double off = (*at - (*x0 + std::clamp(s, 0.0, 1.0) * seg)).norm();
            if (off > 1.0)
              pc->error("at_mm", config::format_vec3(*at) + " is " + config::format_short(off) +
                                     " mm off the segment start_mm … end_mm (expected a point on "
                                     "it, within 1 mm)");
          }
        }
        if (at) c.at_mm = *at;
        if (a) c.travel_angle_rad = *a;
        if (b) c.work_angle_rad = *b;
        if (d) c.pitch_mm = *d;
        w.posture_change = c;
        pc->finish();  // (an absent mapping is not finished: its required keys were not asked)
      }
    }
    return w;
  }

  void read_locate(MapReader& r, LocateParams& p) {
    auto set = [&](const char* key, double& out) {
      if (auto v = r.number(key)) out = *v;
    };
    set("model_sample_spacing_mm", p.model_sample_spacing_mm);
    set("voxel_mm", p.voxel_mm);
    set("coarse_voxel_mm", p.coarse_voxel_mm);
    set("max_depth_mm", p.max_depth_mm);
    set("outlier_radius_mm", p.outlier_radius_mm);
    if (auto v = r.integer("outlier_min_neighbours")) p.outlier_min_neighbours = *v;
    if (auto v = r.boolean("remove_background_plane")) p.remove_background_plane = *v;
    set("background_plane_distance_mm", p.background_plane_distance_mm);
    if (auto v = r.choice("global_alignment", all_global_alignments)) p.global_alignment = *v;
    if (auto v = r.integer("yaw_steps")) p.yaw_steps = *v;
    set("feature_radius_mm", p.feature_radius_mm);
    set("ransac_distance_mm", p.ransac_distance_mm);
    if (auto v = r.integer("ransac_iterations")) p.ransac_iterations = *v;
    set("icp_distance_mm", p.icp_distance_mm);
    set("icp_final_distance_mm", p.icp_final_distance_mm);
    set("part_search_mm", p.part_search_mm);
    set("min_fitness", p.min_fitness);
    set("max_rmse_mm", p.max_rmse_mm);
    if (auto v = r.integer64("seed")) p.seed = static_cast<std::uint32_t>(*v);
    if (p.coarse_voxel_mm < p.voxel_mm)
      r.error("coarse_voxel_mm", config::format_short(p.coarse_voxel_mm) +
                                     " mm is finer than voxel_mm = " + config::format_short(p.voxel_mm) +
                                     " mm (expected at least voxel_mm)");
    if (p.icp_final_distance_mm > p.icp_distance_mm)
      r.error("icp_final_distance_mm",
              config::format_short(p.icp_final_distance_mm) + " mm is more than icp_distance_mm = " +
                  config::format_short(p.icp_distance_mm) + " mm (expected at most icp_distance_mm)");
  }

  config::Context* ctx_;
  std::string base_dir_;
};

}  // namespace

const char* to_string(GlobalAlignment g) {
  switch (g) {
    case GlobalAlignment::plane_sweep: return "plane_sweep";
    case GlobalAlignment::fpfh_ransac: return "fpfh_ransac";
  }
  return "?";
}

const Part* Job::find_part(const std::string& part_name) const {
  for (const Part& p : parts)
    if (p.name == part_name) return &p;
  return nullptr;
}

const config::Schema& job_schema() {
  static const config::Schema schema = build_schema();
  return schema;
}

JobLoad parse_job(const std::string& yaml_text, const std::string& file_name,
                  const std::string& base_dir) {
  JobLoad out;
  Job j;
  out.errors = config::read_document(job_schema(), yaml_text, file_name, [&](MapReader& root) {
    Loader loader(root.context(), base_dir);
    j = loader.run(root);
  });
  if (out.errors.empty()) {
    j.source_file = file_name;
    out.job = std::move(j);
  }
  return out;
}

JobLoad load_job(const std::string& path) {
  return config::load_text_file<JobLoad>(path, job_schema(), [&](const std::string& text) {
    return parse_job(text, path, std::filesystem::path(path).parent_path().string());
  });
}

}  // namespace seamtrack::job
