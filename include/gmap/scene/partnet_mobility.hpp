/// @file
/// gmap::scene::load_partnet_mobility: an ArticulatedObject from a PartNet-Mobility (SAPIEN)
/// folder — mobility.urdf, textured_objs/*.obj meshes (through load_obj), semantics.txt part
/// labels and meta.json's category — and load_partnet_mobility_batch, which loads many folders,
/// never stopping on a bad one, and reports each refusal. PartNet-Mobility objects are for tests
/// and evaluation only (their terms: academic, non-commercial); gmap never trains on them.
#pragma once

#include <cstddef>
#include <exception>
#include <filesystem>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/obj_loader.hpp"
#include "gmap/scene/urdf_loader.hpp"

namespace gmap::detail {

/// The string value of top-level-or-nested key `key` in a small JSON text, or "" if absent or not
/// a string. Enough for meta.json's flat {"model_cat": "Bottle", ...}; escapes \" \\ \/ are
/// decoded, \uXXXX is kept verbatim.
inline std::string json_string_field(std::string_view json, std::string_view key) {
  const std::string quoted = "\"" + std::string(key) + "\"";
  std::size_t at = 0;
  while ((at = json.find(quoted, at)) != std::string_view::npos) {
    std::size_t i = at + quoted.size();
    while (i < json.size() &&
           (json[i] == ' ' || json[i] == '\t' || json[i] == '\n' || json[i] == '\r'))
      ++i;
    if (i >= json.size() || json[i] != ':') {
      at = i;
      continue;
    }
    ++i;
    while (i < json.size() &&
           (json[i] == ' ' || json[i] == '\t' || json[i] == '\n' || json[i] == '\r'))
      ++i;
    if (i >= json.size() || json[i] != '"') return "";
    std::string out;
    for (++i; i < json.size() && json[i] != '"'; ++i) {
      if (json[i] == '\\' && i + 1 < json.size()) {
        const char e = json[++i];
        out += (e == 'n') ? '\n' : (e == 't') ? '\t' : (e == 'u') ? 'u' : e;
        if (e == 'u') out.insert(out.size() - 1, "\\");
      } else {
        out += json[i];
      }
    }
    return out;
  }
  return "";
}

}  // namespace gmap::detail

namespace gmap::scene {

/// One line of semantics.txt: "link_0 hinge rotation_door".
struct PartSemantic {
  std::string link;    ///< link name
  std::string motion;  ///< PartNet-Mobility joint kind: hinge, slider, free, static, ...
  std::string label;   ///< part label: rotation_door, drawer, lid, ...
};

/// Parses semantics.txt (one "link motion label" per line; blank lines skipped).
/// @throws gmap::runtime_error naming `source` and the line if a line has fewer than 3 fields.
inline std::vector<PartSemantic> parse_partnet_semantics(std::string_view text,
                                                         const std::string& source) {
  std::vector<PartSemantic> out;
  std::istringstream in{std::string(text)};
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    std::istringstream fields(line);
    PartSemantic s;
    if (!(fields >> s.link)) continue;  // blank
    if (!(fields >> s.motion >> s.label))
      gmap::detail::raise<runtime_error>("scene::load_partnet_mobility", source, ":", n,
                                         ": expected \"<link> <motion> <label>\", got \"", line,
                                         "\"");
    out.push_back(std::move(s));
  }
  return out;
}

/// Loads a PartNet-Mobility (SAPIEN layout) object folder.
///
/// - `mobility.urdf` (required): links, joints and visual meshes (paths relative to the
///   folder, usually textured_objs/*.obj), through load_urdf and load_obj;
/// - `semantics.txt` (optional): Link::semantic = the label of each listed link (names absent
///   from the URDF, like 8877's link_2, are ignored); the root link's semantic is "base" unless
///   listed; helper links stay "";
/// - `meta.json` (optional): ArticulatedObject::category = "model_cat".
/// The object's name is the folder name (the annotation id).
/// Joint ground truth uses ClosedEnd::nearest_zero, PartNet-Mobility's closed-at-0 convention.
/// @param[in] folder  the object folder
/// @throws gmap::runtime_error naming the file (and joint, attribute) for anything unreadable or
///         malformed, e.g. 3763's upper="-z0.008…".
template <class Scalar>
ArticulatedObject<Scalar> load_partnet_mobility(const std::string& folder) {
  namespace fs = std::filesystem;
  constexpr const char* fn = "scene::load_partnet_mobility";
  const fs::path dir(folder);
  if (!fs::is_directory(dir))
    gmap::detail::raise<runtime_error>(fn, folder,
                                       ": not a folder; pass a PartNet-Mobility object "
                                       "folder (with mobility.urdf)");
  const fs::path urdf = dir / "mobility.urdf";
  if (!fs::is_regular_file(urdf))
    gmap::detail::raise<runtime_error>(fn, urdf.string(),
                                       ": no such file; a PartNet-Mobility "
                                       "folder holds mobility.urdf");
  ArticulatedObject<Scalar> obj = load_urdf<Scalar>(
      urdf.string(), [](const std::string& path) { return load_obj<Scalar>(path); });
  obj.name =
      dir.filename().empty() ? dir.parent_path().filename().string() : dir.filename().string();
  if (!obj.links.empty()) obj.links[0].semantic = "base";
  const fs::path sem = dir / "semantics.txt";
  if (fs::is_regular_file(sem))
    for (const auto& s : parse_partnet_semantics(read_text_file(sem.string(), fn), sem.string())) {
      const int l = obj.link_index(s.link);
      if (l >= 0) obj.links[static_cast<std::size_t>(l)].semantic = s.label;
    }
  const fs::path meta = dir / "meta.json";
  if (fs::is_regular_file(meta))
    obj.category = gmap::detail::json_string_field(read_text_file(meta.string(), fn), "model_cat");
  return obj;
}

/// The result of load_partnet_mobility_batch.
template <class Scalar>
struct PartNetMobilityBatch {
  std::vector<ArticulatedObject<Scalar>> objects;  ///< the objects that loaded, in input order
  std::vector<std::string> loaded;                 ///< their folders
  std::vector<std::string> refused;  ///< one line per refused folder: "<folder>: <error>"
  std::string summary;  ///< "loaded 12 of 13 PartNet-Mobility objects; refused 1: 3763"
};

/// Loads every folder with load_partnet_mobility; a folder that fails is reported in `refused`
/// and the batch goes on (it never throws for a bad object).
/// @param[in] folders  object folders
template <class Scalar>
PartNetMobilityBatch<Scalar> load_partnet_mobility_batch(const std::vector<std::string>& folders) {
  PartNetMobilityBatch<Scalar> out;
  std::string refused_names;
  for (const auto& f : folders) {
    try {
      out.objects.push_back(load_partnet_mobility<Scalar>(f));
      out.loaded.push_back(f);
    } catch (const std::exception& e) {
      out.refused.push_back(f + ": " + e.what());
      const std::filesystem::path p(f);
      refused_names += (refused_names.empty() ? "" : ", ") +
                       (p.filename().empty() ? p.parent_path().filename() : p.filename()).string();
    }
  }
  std::ostringstream s;
  s << "loaded " << out.objects.size() << " of " << folders.size()
    << " PartNet-Mobility objects; refused " << out.refused.size();
  if (!out.refused.empty()) s << ": " << refused_names;
  out.summary = s.str();
  return out;
}

}  // namespace gmap::scene
