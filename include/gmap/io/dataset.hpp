/// @file
/// One GMAP dataset sample on disk (the layout of the public GMAP reproduction):
/// DIR/<sample>/point_cloud.npy (N×3 float32, camera frame), seg_label.npy (N int64: 0 for the
/// static body, k for the k-th movable part), movable_label.npy (N int64, 0/1) and
/// joint_params.json (per movable part: type, axis, position, state, range, link name; the camera
/// pose T_camera_object and the intrinsics), plus the split files DIR/train.txt, val.txt and
/// test.txt (9:1:1 by instance, never by sample).
/// Thread safety: reentrant; samples of different names may be written concurrently, but one name
/// has one writer at a time (its temporary folder is `<name>.tmp`, which a resumed run replaces).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/core/read_file.hpp"
#include "gmap/io/detail/json.hpp"
#include "gmap/io/npy.hpp"
#include "gmap/kinematics/joint.hpp"

namespace gmap::io {

/// Ground truth of one movable part of a sample, in the cloud's (camera) frame, in gmap::Joint's
/// conventions (unit axis o, axis point u, state s ∈ [0,1], range L).
struct PartRecord {
  int label = 1;           ///< the part's value in seg_label.npy (1, 2, ...)
  std::string link_name;   ///< URDF link name of the part
  std::string joint_name;  ///< URDF joint name
  std::string semantic;    ///< e.g. "door", "drawer"
  JointType type = JointType::revolute;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();     ///< o, unit, camera frame
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  ///< u, a point on the axis, camera frame
  double state = 0;                                    ///< s ∈ [0, 1]
  double range = 1;                                    ///< L (rad or m)

  /// The part as a gmap::Joint<Scalar>.
  template <class Scalar>
  Joint<Scalar> joint() const {
    Joint<Scalar> j;
    j.type = type;
    j.axis = axis.cast<Scalar>();
    j.origin = position.cast<Scalar>();
    j.state = Scalar(state);
    j.range = Scalar(range);
    return j;
  }
};

/// Pinhole intrinsics as stored in joint_params.json (OpenCV camera frame: x right, y down,
/// z forward; pixel centres at integer coordinates).
struct CameraRecord {
  int width = 640, height = 480;
  double fx = 615, fy = 615, cx = 319.5, cy = 239.5;
  /// Object-to-camera pose: p_camera = T_camera_object · p_object.
  Eigen::Matrix4d T_camera_object = Eigen::Matrix4d::Identity();
};

/// Everything one sample folder holds.
struct SampleRecord {
  std::string instance;  ///< object instance (the split unit), e.g. "microwave_0003" or "7128"
  std::string category;  ///< e.g. "Microwave"
  Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor> points;  ///< N×3, camera frame (m)
  std::vector<std::int64_t> seg_label;      ///< N part labels (0 static, k: part with label k)
  std::vector<std::int64_t> movable_label;  ///< N flags (1 on a movable part)
  std::vector<PartRecord> parts;            ///< one per movable part
  CameraRecord camera;
  std::int64_t valid_pixels = 0;      ///< depth pixels the points were drawn from
  bool with_replacement = false;      ///< true if valid_pixels < N
  std::vector<double> joint_state_q;  ///< the raw joint vector q the object was posed at
};

namespace detail {

namespace json = gmap::detail::json;

inline std::string json_number(double x) {
  if (!std::isfinite(x)) return "null";
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof(buf), x);
  return std::string(buf, r.ptr);
}

inline std::string json_vec3(const Eigen::Vector3d& v) {
  return "[" + json_number(v.x()) + ", " + json_number(v.y()) + ", " + json_number(v.z()) + "]";
}

[[noreturn]] inline void json_bad(const std::string& where, const std::string& what) {
  gmap::detail::raise<runtime_error>(
      "read_sample", "'", where, "': ", what,
      "; the file must be a joint_params.json written by gmap::io::write_sample");
}

/// Parses joint_params.json text with the strict reader, rethrowing its parse_error as
/// gmap::runtime_error naming the file.
inline json::Value json_parse(const std::string& text, const std::string& where) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    gmap::detail::raise<runtime_error>("read_sample", "'", where, "' is not valid JSON: ", e.what(),
                                       "; rewrite the sample with gmap-data");
  }
}

inline const json::Value& json_get(const json::Value& o, const char* key, json::Value::Kind kind,
                                   const std::string& where) {
  const json::Value* v = o.find(key);
  if (v == nullptr) json_bad(where, std::string("missing key '") + key + "'");
  if (v->kind != kind) json_bad(where, std::string("key '") + key + "' has the wrong type");
  return *v;
}

/// A number value as a double; `what` names it in the error if it is out of double's range.
inline double json_double(const json::Value& v, const std::string& what, const std::string& where) {
  double x = 0;
  if (!v.as_double(x)) json_bad(where, what + " (" + v.text + ") is out of double's range");
  return x;
}

inline double json_get_number(const json::Value& o, const char* key, const std::string& where) {
  return json_double(json_get(o, key, json::Value::Kind::Number, where),
                     std::string("key '") + key + "'", where);
}

/// A number that must be a whole number in [lo, hi] (a count, a size, a label).
inline std::int64_t json_get_int(const json::Value& o, const char* key, std::int64_t lo,
                                 std::int64_t hi, const std::string& where) {
  const double x = json_get_number(o, key, where);
  if (!(x >= double(lo) && x <= double(hi)) || x != std::floor(x))
    json_bad(where, std::string("key '") + key + "' (" + o.find(key)->text +
                        ") must be a whole number in [" + std::to_string(lo) + ", " +
                        std::to_string(hi) + "]");
  return std::int64_t(x);
}

inline Eigen::Vector3d json_get_vec3(const json::Value& o, const char* key,
                                     const std::string& where) {
  const json::Value& a = json_get(o, key, json::Value::Kind::Array, where);
  if (a.array.size() != 3) json_bad(where, std::string("key '") + key + "' must hold 3 numbers");
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    if (!a.array[std::size_t(i)].is_number())
      json_bad(where, std::string("key '") + key + "' must hold 3 numbers");
    v[i] = json_double(a.array[std::size_t(i)], std::string("key '") + key + "'", where);
  }
  return v;
}

}  // namespace detail

/// The joint_params.json text of a sample (see the file comment for the keys).
inline std::string joint_params_json(const SampleRecord& r) {
  using detail::json_number;
  using gmap::detail::json::quote;
  std::ostringstream o;
  o << "{\n  \"instance\": " << quote(r.instance) << ",\n  \"category\": " << quote(r.category)
    << ",\n  \"num_points\": " << r.points.rows() << ",\n  \"valid_pixels\": " << r.valid_pixels
    << ",\n  \"with_replacement\": " << (r.with_replacement ? "true" : "false")
    << ",\n  \"camera\": {\n    \"frame\": \"opencv (x right, y down, z forward)\",\n"
    << "    \"width\": " << r.camera.width << ", \"height\": " << r.camera.height
    << ", \"fx\": " << json_number(r.camera.fx) << ", \"fy\": " << json_number(r.camera.fy)
    << ", \"cx\": " << json_number(r.camera.cx) << ", \"cy\": " << json_number(r.camera.cy)
    << ",\n    \"T_camera_object\": [";
  for (int i = 0; i < 4; ++i) {
    o << (i ? ", [" : "[");
    for (int j = 0; j < 4; ++j) o << (j ? ", " : "") << json_number(r.camera.T_camera_object(i, j));
    o << "]";
  }
  o << "]\n  },\n  \"joint_state_q\": [";
  for (std::size_t i = 0; i < r.joint_state_q.size(); ++i)
    o << (i ? ", " : "") << json_number(r.joint_state_q[i]);
  o << "],\n  \"parts\": [";
  for (std::size_t k = 0; k < r.parts.size(); ++k) {
    const PartRecord& p = r.parts[k];
    o << (k ? ",\n" : "\n") << "    {\"label\": " << p.label
      << ", \"link_name\": " << quote(p.link_name) << ", \"joint_name\": " << quote(p.joint_name)
      << ", \"semantic\": " << quote(p.semantic) << ", \"type\": \""
      << (p.type == JointType::revolute ? "revolute" : "prismatic")
      << "\", \"axis\": " << detail::json_vec3(p.axis)
      << ", \"position\": " << detail::json_vec3(p.position)
      << ", \"state\": " << json_number(p.state) << ", \"range\": " << json_number(p.range) << "}";
  }
  o << (r.parts.empty() ? "]\n}\n" : "\n  ]\n}\n");
  return o.str();
}

/// Whether DIR/<name> is a complete sample folder (a previous run wrote and renamed it).
inline bool sample_exists(const std::filesystem::path& dir, const std::string& name) {
  const auto d = dir / name;
  return std::filesystem::is_regular_file(d / "joint_params.json") &&
         std::filesystem::is_regular_file(d / "point_cloud.npy");
}

/// Writes one sample as DIR/<name>/: the files go into DIR/<name>.tmp/, which is then renamed,
/// so an interrupted run never leaves a half-written DIR/<name>. An existing DIR/<name> is
/// replaced: moved aside to DIR/<name>.old.tmp until the new one is in place, and put back if
/// that rename fails.
/// @param[in] r  seg_label and movable_label must have r.points.rows() entries
/// @throws gmap::invalid_argument if the label counts differ from the point count or name is
///         empty or contains '/'
/// @throws gmap::runtime_error if a file cannot be written
inline void write_sample(const std::filesystem::path& dir, const std::string& name,
                         const SampleRecord& r) {
  namespace fs = std::filesystem;
  if (name.empty() || name.find('/') != std::string::npos || name == "." || name == "..")
    gmap::detail::raise<invalid_argument>("write_sample", "bad sample name '", name,
                                          "'; use a plain folder name");
  const std::size_t n = std::size_t(r.points.rows());
  if (r.seg_label.size() != n || r.movable_label.size() != n)
    gmap::detail::raise<invalid_argument>(
        "write_sample", "seg_label has ", r.seg_label.size(), " and movable_label ",
        r.movable_label.size(), " entries but there are ", n, " points; give one label per point");
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec)
    gmap::detail::raise<runtime_error>("write_sample", "cannot create '", dir.string(),
                                       "': ", ec.message());
  const fs::path tmp = dir / (name + ".tmp");
  const fs::path final_dir = dir / name;
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (ec)
    gmap::detail::raise<runtime_error>("write_sample", "cannot create '", tmp.string(),
                                       "': ", ec.message());
  write_npy(tmp / "point_cloud.npy", r.points.data(), {std::int64_t(n), 3});
  write_npy(tmp / "seg_label.npy", r.seg_label.data(), {std::int64_t(n)});
  write_npy(tmp / "movable_label.npy", r.movable_label.data(), {std::int64_t(n)});
  detail::write_file_atomic(tmp / "joint_params.json", joint_params_json(r), "write_sample");
  // A previous sample of this name is moved aside, not deleted, until the new one is in place:
  // if the rename fails it is put back, so a failed write never destroys it.
  const fs::path old = dir / (name + ".old.tmp");
  fs::remove_all(old, ec);
  const bool had = fs::exists(final_dir);
  if (had) {
    fs::rename(final_dir, old, ec);
    if (ec)
      gmap::detail::raise<runtime_error>("write_sample", "cannot move the previous '",
                                         final_dir.string(), "' aside: ", ec.message(),
                                         "; check the folder's permissions");
  }
  fs::rename(tmp, final_dir, ec);
  if (ec) {
    std::error_code restore;
    if (had) fs::rename(old, final_dir, restore);
    gmap::detail::raise<runtime_error>("write_sample", "cannot rename '", tmp.string(), "' to '",
                                       final_dir.string(), "': ", ec.message());
  }
  if (had) fs::remove_all(old, ec);
}

/// Parses the text of a sample's joint_params.json (written by joint_params_json) into `r`'s
/// instance, category, camera, valid_pixels, with_replacement, joint_state_q and parts. Whole
/// numbers (image size, pixel count, part labels) are range-checked before conversion.
/// @param[in]  text   the file's contents
/// @param[out] r      the record to fill (points and labels are left as they are)
/// @param[in]  where  what the error messages call the input (the file's path)
/// @throws gmap::runtime_error naming `where` if the text is not valid JSON, lacks a key, has a
///         value of the wrong type or out of range
inline void parse_joint_params(std::string_view text, SampleRecord& r,
                               const std::string& where = "joint_params.json") {
  r.parts.clear();
  r.joint_state_q.clear();
  const detail::json::Value root = detail::json_parse(std::string(text), where);
  using K = detail::json::Value::Kind;
  using detail::json_get;
  using detail::json_get_number;
  if (!root.is_object()) detail::json_bad(where, "the top level must be an object");
  r.instance = json_get(root, "instance", K::String, where).text;
  r.category = json_get(root, "category", K::String, where).text;
  r.valid_pixels = detail::json_get_int(root, "valid_pixels", 0, std::int64_t(1) << 40, where);
  r.with_replacement = json_get(root, "with_replacement", K::Bool, where).boolean;
  const detail::json::Value& cam = json_get(root, "camera", K::Object, where);
  r.camera.width = int(detail::json_get_int(cam, "width", 1, 1 << 16, where));
  r.camera.height = int(detail::json_get_int(cam, "height", 1, 1 << 16, where));
  r.camera.fx = json_get_number(cam, "fx", where);
  r.camera.fy = json_get_number(cam, "fy", where);
  r.camera.cx = json_get_number(cam, "cx", where);
  r.camera.cy = json_get_number(cam, "cy", where);
  const detail::json::Value& T = json_get(cam, "T_camera_object", K::Array, where);
  if (T.array.size() != 4) detail::json_bad(where, "T_camera_object must be 4×4");
  for (int i = 0; i < 4; ++i) {
    const detail::json::Value& row = T.array[std::size_t(i)];
    if (!row.is_array() || row.array.size() != 4)
      detail::json_bad(where, "T_camera_object must be 4×4");
    for (int j = 0; j < 4; ++j) {
      if (!row.array[std::size_t(j)].is_number())
        detail::json_bad(where, "T_camera_object must hold numbers");
      r.camera.T_camera_object(i, j) =
          detail::json_double(row.array[std::size_t(j)], "T_camera_object entry", where);
    }
  }
  if (const detail::json::Value* q = root.find("joint_state_q"); q != nullptr && q->is_array())
    for (const detail::json::Value& x : q->array)
      r.joint_state_q.push_back(x.is_number() ? detail::json_double(x, "joint_state_q entry", where)
                                              : 0.0);
  const detail::json::Value& parts = json_get(root, "parts", K::Array, where);
  for (const detail::json::Value& p : parts.array) {
    if (!p.is_object()) detail::json_bad(where, "each part must be an object");
    PartRecord pr;
    pr.label = int(detail::json_get_int(p, "label", 1, 1 << 20, where));
    pr.link_name = json_get(p, "link_name", K::String, where).text;
    pr.joint_name = json_get(p, "joint_name", K::String, where).text;
    pr.semantic = json_get(p, "semantic", K::String, where).text;
    const std::string& t = json_get(p, "type", K::String, where).text;
    if (t == "revolute")
      pr.type = JointType::revolute;
    else if (t == "prismatic")
      pr.type = JointType::prismatic;
    else
      detail::json_bad(where, "part type '" + t + "' is neither revolute nor prismatic");
    pr.axis = detail::json_get_vec3(p, "axis", where);
    pr.position = detail::json_get_vec3(p, "position", where);
    pr.state = json_get_number(p, "state", where);
    pr.range = json_get_number(p, "range", where);
    r.parts.push_back(pr);
  }
}

/// Reads the sample folder `sample_dir` written by write_sample.
/// @throws gmap::runtime_error naming the file if a file is missing or malformed, or the label
///         files do not match the cloud
inline SampleRecord read_sample(const std::filesystem::path& sample_dir) {
  SampleRecord r;
  const auto P = read_npy_matrix<float>(sample_dir / "point_cloud.npy", 3);
  r.points = P;
  auto labels = [&](const char* file) {
    const NpyArray a = read_npy(sample_dir / file);
    if (a.shape.size() != 1 || a.shape[0] != P.rows())
      gmap::detail::raise<runtime_error>("read_sample", "'", (sample_dir / file).string(),
                                         "' must be a 1-D array of ", P.rows(), " labels");
    if (a.dtype == NpyDType::f32 || a.dtype == NpyDType::f64)
      gmap::detail::raise<runtime_error>("read_sample", "'", (sample_dir / file).string(),
                                         "' holds floats; labels must be integers");
    return a.values<std::int64_t>();
  };
  r.seg_label = labels("seg_label.npy");
  r.movable_label = labels("movable_label.npy");

  const std::string where = (sample_dir / "joint_params.json").string();
  parse_joint_params(gmap::detail::read_file(where, "read_sample"), r, where);
  return r;
}

/// Instance-level 9:1:1 split. Instances are sorted, shuffled with `seed` (Fisher–Yates over
/// std::mt19937_64, index drawn by a plain modulo so the result is the same on every standard
/// library), then the first round(9/11·n) go to train, the next round(1/11·n) to val, the rest to
/// test; with n ≥ 3 each split gets at least one instance.
/// @return {train, val, test} instance names
inline std::array<std::vector<std::string>, 3> split_instances(std::vector<std::string> instances,
                                                               std::uint64_t seed) {
  std::sort(instances.begin(), instances.end());
  instances.erase(std::unique(instances.begin(), instances.end()), instances.end());
  std::mt19937_64 rng(seed);
  for (std::size_t i = instances.size(); i > 1; --i)
    std::swap(instances[i - 1], instances[rng() % i]);
  const std::size_t n = instances.size();
  std::size_t n_val = (n + 5) / 11, n_test = (n + 5) / 11;  // round(n/11)
  if (n >= 3) n_val = std::max<std::size_t>(n_val, 1), n_test = std::max<std::size_t>(n_test, 1);
  if (n_val + n_test > n) n_val = n_test = 0;
  const std::size_t n_train = n - n_val - n_test;
  std::array<std::vector<std::string>, 3> out;
  out[0].assign(instances.begin(), instances.begin() + std::ptrdiff_t(n_train));
  out[1].assign(instances.begin() + std::ptrdiff_t(n_train),
                instances.begin() + std::ptrdiff_t(n_train + n_val));
  out[2].assign(instances.begin() + std::ptrdiff_t(n_train + n_val), instances.end());
  return out;
}

/// Writes DIR/train.txt, val.txt, test.txt: one sample name per line, sorted, every sample of an
/// instance in the same file (split_instances decides which).
/// @param[in] samples_by_instance  instance name → its sample folder names
/// @throws gmap::runtime_error if a file cannot be written
inline void write_splits(const std::filesystem::path& dir,
                         const std::map<std::string, std::vector<std::string>>& samples_by_instance,
                         std::uint64_t seed) {
  std::vector<std::string> inst;
  for (const auto& [k, v] : samples_by_instance) inst.push_back(k);
  const auto splits = split_instances(inst, seed);
  const char* files[3] = {"train.txt", "val.txt", "test.txt"};
  for (int s = 0; s < 3; ++s) {
    std::vector<std::string> names;
    for (const auto& i : splits[std::size_t(s)]) {
      const auto& v = samples_by_instance.at(i);
      names.insert(names.end(), v.begin(), v.end());
    }
    std::sort(names.begin(), names.end());
    std::string text;
    for (const auto& n : names) text += n + "\n";
    detail::write_file_atomic(dir / files[s], text, "write_splits");
  }
}

/// Reads one split file (one sample name per line; blank lines skipped).
/// @throws gmap::runtime_error if it cannot be opened
inline std::vector<std::string> read_split(const std::filesystem::path& file) {
  std::istringstream in(gmap::detail::read_file(file, "read_split"));
  std::vector<std::string> out;
  std::string line;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty()) out.push_back(line);
  }
  return out;
}

}  // namespace gmap::io
