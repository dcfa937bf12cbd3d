// gmap-data: GMAP-format datasets of articulated objects (issue 5 §5).
//
//   gmap-data generate --categories all --instances 10 --states 20 --points 8192 --seed 0 --out DIR
//   gmap-data render --urdf PATH [--urdf PATH ...] --states 20 --seed 0 --out DIR
//
// Layout: DIR/<sample>/{point_cloud.npy, seg_label.npy, movable_label.npy, joint_params.json}
// (+ cloud.ply with --ply) and DIR/{train,val,test}.txt split 9:1:1 by instance. Each sample is
// written to DIR/<sample>.tmp and renamed, so an interrupted run leaves no half-written sample;
// rerunning the same command skips the samples that exist (every sample is a function of the
// seed, the instance and the state index only, so a resumed run produces the same bytes).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <system_error>
#include <thread>
#include <vector>

#include "gmap/core/parallel.hpp"
#include "gmap/io/dataset.hpp"
#include "gmap/scene/procedural_generator.hpp"
#include "progress.hpp"
#include "sample_pipeline.hpp"

#if __has_include("gmap/scene/partnet_mobility.hpp")
#include "gmap/scene/partnet_mobility.hpp"
#define GMAP_DATA_HAS_PARTNET 1
#endif

namespace fs = std::filesystem;
using gmap::scene::detail::mix_seed;

namespace {

struct CommonOptions {
  std::string out;
  int states = 20;
  long points = 8192;
  std::uint64_t seed = 0;
  bool ply = false;
  bool no_noise = false;
  bool quiet = false;
  int width = 640, height = 480;
  double fx = -1, fy = -1, cx = -1, cy = -1;
  unsigned threads = 0;
};

void add_common(CLI::App* app, CommonOptions& o) {
  app->add_option("--out", o.out, "output folder")->required();
  app->add_option("--states", o.states, "random joint-state configurations per instance")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  app->add_option("--points", o.points, "points per cloud")
      ->capture_default_str()
      ->check(CLI::Range(1L, 10000000L));
  app->add_option("--seed", o.seed, "random seed (same seed, same bytes)")->capture_default_str();
  app->add_flag("--ply", o.ply, "also write <sample>/cloud.ply coloured by part");
  app->add_flag("--no-noise", o.no_noise, "render clean depth (no sim-to-real noise)");
  app->add_flag("--quiet", o.quiet, "no progress bar");
  app->add_option("--width", o.width, "image width (pixels)")->check(CLI::Range(8, 16384));
  app->add_option("--height", o.height, "image height (pixels)")->check(CLI::Range(8, 16384));
  app->add_option("--fx", o.fx, "focal length x (pixels; default 615 at 640 wide, scaled)");
  app->add_option("--fy", o.fy, "focal length y (pixels)");
  app->add_option("--cx", o.cx, "principal point x (default: image centre)");
  app->add_option("--cy", o.cy, "principal point y (default: image centre)");
  app->add_option("--threads", o.threads, "worker threads (0: all cores)");
}

gmap_data::RenderOptions render_options(const CommonOptions& o) {
  gmap_data::RenderOptions r;
  r.points = o.points;
  const double scale = double(o.width) / 640.0;
  r.camera.width = o.width;
  r.camera.height = o.height;
  r.camera.fx = o.fx > 0 ? o.fx : 615 * scale;
  r.camera.fy = o.fy > 0 ? o.fy : 615 * scale;
  r.camera.cx = o.cx >= 0 ? o.cx : 0.5 * o.width - 0.5;
  r.camera.cy = o.cy >= 0 ? o.cy : 0.5 * o.height - 0.5;
  r.camera.validate("gmap-data");
  if (o.no_noise) r.noise = gmap::scene::DepthNoise<double>::none();
  return r;
}

/// One unit of work: an instance's object (made on demand) and a state index.
struct Job {
  int instance;
  int state;
};

struct Instance {
  std::string name;
  std::string category;
  std::uint64_t seed = 0;
  // generate: the category; render: the loaded object.
  gmap::scene::Category cat = gmap::scene::Category::storage_furniture;
  const gmap_data::Object* object = nullptr;
  double yaw = 0;
};

/// FNV-1a: a portable string hash (std::hash may differ between standard libraries).
std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

std::string sample_name(const Instance& in, int state) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "_%02d", state);
  return in.name + buf;
}

/// Runs every (instance, state) job over a pool of workers; returns the number of failures.
int run_jobs(const std::vector<Instance>& instances, const CommonOptions& o, bool generated) {
  const gmap_data::RenderOptions ropts = render_options(o);
  const fs::path out(o.out);
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec || !fs::is_directory(out))
    gmap::detail::raise<gmap::runtime_error>(
        "gmap-data", "cannot create the folder --out '", out.string(), "' (",
        ec ? ec.message() : "a file of that name exists", "); pass a folder path");
  std::vector<Job> todo;
  std::map<std::string, std::vector<std::string>> by_instance;
  long skipped = 0;
  for (int i = 0; i < int(instances.size()); ++i)
    for (int s = 0; s < o.states; ++s) {
      const std::string name = sample_name(instances[std::size_t(i)], s);
      by_instance[instances[std::size_t(i)].name].push_back(name);
      if (gmap::io::sample_exists(out, name) && (!o.ply || fs::exists(out / name / "cloud.ply"))) {
        ++skipped;
        continue;
      }
      todo.push_back({i, s});
    }
  if (skipped > 0 && !o.quiet)
    std::fprintf(stderr, "gmap-data: %ld samples already present, resuming\n", skipped);
  gmap_data::ProgressBar bar(generated ? "generate" : "render", long(todo.size()), !o.quiet);
  std::atomic<std::size_t> next{0};
  std::atomic<int> failures{0}, repeated{0};
  std::mutex log_mutex;
  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  const unsigned nthreads =
      std::max(1u, std::min<unsigned>(o.threads ? o.threads : hw,
                                      unsigned(std::max<std::size_t>(1, todo.size()))));
  auto worker = [&]() {
    gmap::scene::EmbreeRaycaster rc("threads=1");
    gmap::scene::DepthImage image;
    gmap::scene::PointCloudSample<double> sample;
    Eigen::VectorXd q;
    int cached = -1, parts_of = -1;
    gmap_data::Object obj;
    std::unique_ptr<gmap_data::PartCollisions> parts;
    for (std::size_t k; (k = next.fetch_add(1)) < todo.size();) {
      const Job job = todo[k];
      const Instance& in = instances[std::size_t(job.instance)];
      const std::string name = sample_name(in, job.state);
      try {
        if (gmap::io::sample_exists(out, name)) {  // only the PLY is missing
          const auto rec = gmap::io::read_sample(out / name);
          gmap_data::write_part_ply(out / name / "cloud.ply", rec);
          bar.tick();
          continue;
        }
        if (generated && cached != job.instance) {
          obj = gmap::scene::generate_object<double>(in.cat, in.seed);
          cached = job.instance;
        }
        const gmap_data::Object& o_ref = generated ? obj : *in.object;
        if (parts_of != job.instance) {  // the object's meshes as FCL BVHs, once per instance
          parts = std::make_unique<gmap_data::PartCollisions>(o_ref);
          parts_of = job.instance;
        }
        const double yaw = generated ? 0.0 : in.yaw;
        const std::uint64_t sseed = mix_seed(in.seed, 1000 + std::uint64_t(job.state));
        if (!gmap_data::make_sample(rc, o_ref, sseed, ropts, yaw, image, sample, q, parts.get())) {
          std::lock_guard<std::mutex> lock(log_mutex);
          std::fprintf(stderr, "\ngmap-data: %s: no viewpoint saw the object; skipped\n",
                       name.c_str());
          ++failures;
          bar.tick();
          continue;
        }
        if (sample.with_replacement) ++repeated;
        const auto rec = gmap_data::to_record(sample, in.name, in.category, q);
        gmap::io::write_sample(out, name, rec);
        if (o.ply) gmap_data::write_part_ply(out / name / "cloud.ply", rec);
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(log_mutex);
        std::fprintf(stderr, "\ngmap-data: %s: %s\n", name.c_str(), e.what());
        ++failures;
      }
      bar.tick();
    }
  };
  std::vector<std::thread> pool;
  for (unsigned t = 1; t < nthreads; ++t) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  bar.finish();
  gmap::io::write_splits(out, by_instance, mix_seed(o.seed, 0x5b11));
  if (!o.quiet) {
    std::fprintf(stderr, "gmap-data: %zu samples written in %.1f s (%d failed) to %s\n",
                 todo.size() - std::size_t(failures.load()), bar.elapsed(), failures.load(),
                 o.out.c_str());
    if (repeated > 0)
      std::fprintf(stderr,
                   "gmap-data: %d samples had fewer valid pixels than --points and were sampled "
                   "with replacement (joint_params.json: with_replacement)\n",
                   repeated.load());
  }
  return failures;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"gmap-data: GMAP-format point-cloud datasets of articulated objects"};
  app.require_subcommand(1);

  CommonOptions gen;
  std::vector<std::string> categories{"all"};
  int instances = 10;
  CLI::App* g = app.add_subcommand("generate", "procedurally generated objects");
  g->add_option("--categories", categories, "categories (comma separated) or 'all'")
      ->delimiter(',');
  g->add_option("--instances", instances, "instances per category")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  add_common(g, gen);

  CommonOptions ren;
  std::vector<std::string> urdfs;
  CLI::App* r = app.add_subcommand("render", "PartNet-Mobility objects (mobility.urdf)");
  r->add_option("--urdf", urdfs, "mobility.urdf files or their folders")->required();
  add_common(r, ren);

  CLI11_PARSE(app, argc, argv);

  try {
    if (g->parsed()) {
      std::vector<gmap::scene::Category> cats;
      for (const auto& c : categories) {
        if (c == "all") {
          cats.assign(gmap::scene::all_categories.begin(), gmap::scene::all_categories.end());
          break;
        }
        cats.push_back(gmap::scene::parse_category(c));
      }
      std::vector<Instance> list;
      for (auto c : cats)
        for (int i = 0; i < instances; ++i) {
          Instance in;
          char buf[16];
          std::snprintf(buf, sizeof(buf), "_%04d", i);
          in.name = std::string(gmap::scene::category_slug(c)) + buf;
          in.category = gmap::scene::category_name(c);
          in.cat = c;
          in.seed = mix_seed(mix_seed(gen.seed, std::uint64_t(c) + 1), std::uint64_t(i));
          list.push_back(in);
        }
      return run_jobs(list, gen, true) == 0 ? 0 : 1;
    }
    if (r->parsed()) {
#ifdef GMAP_DATA_HAS_PARTNET
      std::vector<gmap_data::Object> objects;
      std::vector<Instance> list;
      objects.reserve(urdfs.size());
      int refused = 0;
      for (const auto& u : urdfs) {
        fs::path p(u);
        if (fs::is_directory(p)) p /= "mobility.urdf";
        try {
          objects.push_back(gmap::scene::load_partnet_mobility<double>(p.parent_path().string()));
        } catch (const std::exception& e) {
          std::fprintf(stderr, "gmap-data: refused %s: %s\n", p.string().c_str(), e.what());
          ++refused;
          continue;
        }
        Instance in;
        in.name = p.parent_path().filename().string();
        in.category = objects.back().category;
        in.seed = mix_seed(ren.seed, fnv1a(in.name));
        list.push_back(in);
      }
      for (std::size_t i = 0; i < list.size(); ++i) {
        list[i].object = &objects[i];
        list[i].yaw = gmap_data::front_yaw(objects[i]);
      }
      std::fprintf(stderr, "gmap-data: %zu objects loaded, %d refused\n", list.size(), refused);
      const int failed = list.empty() ? 0 : run_jobs(list, ren, false);
      return (failed == 0 && refused == 0) ? 0 : 1;
#else
      std::fprintf(stderr, "gmap-data: render needs gmap/scene/partnet_mobility.hpp\n");
      return 2;
#endif
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "gmap-data: %s\n", e.what());
    return 2;
  }
  return 0;
}
