/// @file
/// gmap::scene::generate_object: a procedural generator of articulated objects in eight
/// categories (storage furniture, microwave, oven, dishwasher, refrigerator, safe, table/desk
/// with drawers, washing machine), with randomized dimensions, part counts, layouts, panel
/// thickness, gaps, handles (bars, knobs) and inner structure (shelves, racks, drums), every
/// instance from an explicit seed.
///
/// Conventions (shared with the depth camera's viewpoints):
/// - object frame: x points to the FRONT, defined as the side the doors open toward and the
///   drawers slide out of; y to the object's left (the viewer's right when facing the front);
///   z up; origin at the centre of the footprint, on the floor.
/// - every movable joint is a child of the base (links[0]); q = 0 = `lower` is closed (the
///   joints carry ClosedEnd::lower), q = `upper` = L fully open; doors open by positive rotation,
///   drawers by positive translation along +x.
/// - link semantics: "base", "door", "drawer"; handles and knobs belong to their part's link.
/// Determinism: only detail::Rng (std::mt19937_64 with written-out distributions) is used, so
/// the same (category, seed) gives bit-identical meshes everywhere.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "gmap/core/error.hpp"
#include "gmap/scene/articulated_object.hpp"
#include "gmap/scene/detail/generator_parts.hpp"
#include "gmap/scene/detail/generator_random.hpp"

namespace gmap::scene {

/// The generator's object categories.
enum class Category {
  storage_furniture,
  microwave,
  oven,
  dishwasher,
  refrigerator,
  safe,
  table,
  washing_machine
};

/// Every category, in enum order.
inline constexpr std::array<Category, 8> all_categories = {
    Category::storage_furniture, Category::microwave, Category::oven,  Category::dishwasher,
    Category::refrigerator,      Category::safe,      Category::table, Category::washing_machine};

/// The category's command-line / file name ("storage_furniture", "microwave", ...).
inline const char* category_slug(Category c) {
  switch (c) {
    case Category::storage_furniture:
      return "storage_furniture";
    case Category::microwave:
      return "microwave";
    case Category::oven:
      return "oven";
    case Category::dishwasher:
      return "dishwasher";
    case Category::refrigerator:
      return "refrigerator";
    case Category::safe:
      return "safe";
    case Category::table:
      return "table";
    case Category::washing_machine:
      return "washing_machine";
  }
  return "";
}

/// The PartNet-Mobility name of the category ("StorageFurniture", "Microwave", ...).
inline const char* category_name(Category c) {
  switch (c) {
    case Category::storage_furniture:
      return "StorageFurniture";
    case Category::microwave:
      return "Microwave";
    case Category::oven:
      return "Oven";
    case Category::dishwasher:
      return "Dishwasher";
    case Category::refrigerator:
      return "Refrigerator";
    case Category::safe:
      return "Safe";
    case Category::table:
      return "Table";
    case Category::washing_machine:
      return "WashingMachine";
  }
  return "";
}

/// The category named `s` (its slug or its PartNet-Mobility name).
/// @throws gmap::invalid_argument if no category has that name
inline Category parse_category(std::string_view s) {
  for (Category c : all_categories)
    if (s == category_slug(c) || s == category_name(c)) return c;
  std::string known;
  for (Category c : all_categories)
    known += std::string(known.empty() ? "" : ", ") + category_slug(c);
  gmap::detail::raise<invalid_argument>("scene::parse_category", "unknown category '", s,
                                        "'; use one of ", known);
}

namespace detail {

inline void gen_storage(ObjectBuilder& b, Rng& rng) {
  const double W = rng.uniform(0.5, 1.4), D = rng.uniform(0.35, 0.6), H = rng.uniform(0.5, 1.9);
  const double t = rng.uniform(0.012, 0.025), gap = rng.uniform(0.002, 0.006);
  const double td = rng.uniform(0.015, 0.025);
  const double plinth = rng.bernoulli(0.5) ? rng.uniform(0.04, 0.1) : 0.0;
  if (plinth > 0)
    b.base().box(V3(-D / 2 + 0.03, -W / 2 + 0.03, 0), V3(D / 2 - 0.03, W / 2 - 0.03, plinth));
  b.carcass(W, D, H - plinth, t, plinth);
  const int cols = W > 0.9 ? rng.uniform_int(1, 3) : rng.uniform_int(1, 2);
  const HandleStyle hs = random_handle(rng, 0.35);
  const double x_front = D / 2, cw = (W - 2 * t) / cols;
  int parts = 0;
  for (int c = 0; c < cols; ++c) {
    const double y0 = -W / 2 + t + c * cw, y1 = y0 + cw;
    if (c > 0) b.base().box(V3(-D / 2 + t, y0 - t / 2, plinth + t), V3(D / 2, y0 + t / 2, H - t));
    const int rows = H > 1.0 ? rng.uniform_int(1, 4) : rng.uniform_int(1, 2);
    const double ch = (H - plinth - 2 * t) / rows;
    for (int r = 0; r < rows; ++r) {
      const double z0 = plinth + t + r * ch, z1 = z0 + ch;
      if (r > 0) b.base().box(V3(-D / 2 + t, y0, z0 - t / 2), V3(D / 2, y1, z0 + t / 2));
      const double kind = rng.uniform();
      if (parts >= 8 || kind < 0.12) {
        // An open cell with a shelf.
        b.base().box(V3(-D / 2 + t, y0, 0.5 * (z0 + z1) - t / 2),
                     V3(D / 2 - 0.02, y1, 0.5 * (z0 + z1) + t / 2));
        continue;
      }
      const bool drawer = ch < 0.35 && kind < 0.7;
      if (drawer) {
        b.drawer(x_front, y0 + gap, y1 - gap, z0 + gap, z1 - gap, td, D - 2 * t - 0.02,
                 (D - 2 * t) * rng.uniform(0.55, 0.85), hs, rng);
        ++parts;
      } else if (cw > 0.55 && rng.bernoulli(0.6) && parts < 7) {
        const double ym = 0.5 * (y0 + y1);
        b.side_door(x_front, y0 + gap, ym - gap / 2, z0 + gap, z1 - gap, td, false,
                    rng.uniform(1.4, 2.0), hs, rng);
        b.side_door(x_front, ym + gap / 2, y1 - gap, z0 + gap, z1 - gap, td, true,
                    rng.uniform(1.4, 2.0), hs, rng);
        parts += 2;
      } else {
        b.side_door(x_front, y0 + gap, y1 - gap, z0 + gap, z1 - gap, td, rng.bernoulli(0.5),
                    rng.uniform(1.4, 2.1), hs, rng);
        ++parts;
      }
      if (!drawer && ch > 0.45)  // inner shelf behind the door
        b.base().box(V3(-D / 2 + t, y0, 0.5 * (z0 + z1) - t / 2),
                     V3(D / 2 - 0.03, y1, 0.5 * (z0 + z1) + t / 2));
    }
  }
  if (parts == 0)  // ensure at least one movable part
    b.side_door(x_front, -W / 2 + gap, W / 2 - gap, plinth + gap, H - gap, td, true, 1.6, hs, rng);
}

inline void gen_microwave(ObjectBuilder& b, Rng& rng) {
  const double W = rng.uniform(0.42, 0.6), D = rng.uniform(0.3, 0.45), H = rng.uniform(0.25, 0.36);
  const double t = rng.uniform(0.01, 0.02), td = rng.uniform(0.02, 0.035),
               gap = rng.uniform(0.002, 0.005);
  const double panel = W * rng.uniform(0.22, 0.3);  // control panel on the viewer's right (+y)
  const double feet = rng.uniform(0.005, 0.015);
  b.carcass(W, D, H, t, feet);
  b.base().box(V3(-D / 2, W / 2 - panel, feet), V3(D / 2, W / 2 - t, feet + H));  // panel block
  for (int i = 0; i < 2; ++i) {
    const double z = feet + H * (0.35 + 0.3 * i);
    b.base().cylinder(V3(D / 2, W / 2 - panel / 2, z), V3(D / 2 + 0.015, W / 2 - panel / 2, z),
                      rng.uniform(0.012, 0.02), 16);
  }
  b.base().cylinder(V3(0, -panel / 2, feet + t), V3(0, -panel / 2, feet + t + 0.008),
                    std::min(D, W - panel) * 0.38, 24);  // turntable
  for (double y : {-W / 2 + 0.03, W / 2 - 0.03})
    for (double x : {-D / 2 + 0.03, D / 2 - 0.03})
      b.base().box(V3(x - 0.01, y - 0.01, 0), V3(x + 0.01, y + 0.01, feet));
  // The door hinges on the viewer's left (−y) and covers the cavity.
  const HandleStyle hs = rng.bernoulli(0.6) ? HandleStyle::bar : HandleStyle::none;
  b.side_door(D / 2, -W / 2 + gap, W / 2 - panel - gap, feet + gap, feet + H - gap, td, false,
              rng.uniform(1.6, 2.0), hs, rng);
}

inline void gen_oven(ObjectBuilder& b, Rng& rng) {
  const double W = rng.uniform(0.5, 0.9), D = rng.uniform(0.5, 0.65), H = rng.uniform(0.55, 0.95);
  const double t = rng.uniform(0.015, 0.03), td = rng.uniform(0.03, 0.05),
               gap = rng.uniform(0.003, 0.006);
  const double top = rng.uniform(0.08, 0.14);  // control strip
  const bool drawer = H > 0.75 && rng.bernoulli(0.6);
  const double dh = drawer ? rng.uniform(0.12, 0.18) : 0.0;
  b.carcass(W, D, H, t);
  b.base().box(V3(-D / 2 + t, -W / 2 + t, H - t - top), V3(D / 2, W / 2 - t, H - t));
  const int knobs = rng.uniform_int(2, 6);
  for (int i = 0; i < knobs; ++i) {
    const double y = -W / 2 + (i + 1) * W / (knobs + 1);
    b.base().cylinder(V3(D / 2, y, H - t - top / 2), V3(D / 2 + 0.02, y, H - t - top / 2),
                      rng.uniform(0.014, 0.022), 16);
  }
  const double z_cav = t + dh;
  if (drawer)
    b.base().box(V3(-D / 2 + t, -W / 2 + t, z_cav - t / 2), V3(D / 2, W / 2 - t, z_cav + t / 2));
  const int racks = rng.uniform_int(1, 3);
  for (int i = 0; i < racks; ++i) {
    const double z = z_cav + (i + 1) * (H - t - top - z_cav) / (racks + 1);
    b.base().box(V3(-D / 2 + t, -W / 2 + t, z), V3(D / 2 - 0.05, W / 2 - t, z + 0.006));
  }
  b.bottom_door(D / 2, -W / 2 + gap, W / 2 - gap, z_cav + gap, H - t - top - gap, td,
                rng.uniform(1.35, 1.6), HandleStyle::bar, rng);
  if (drawer)
    b.drawer(D / 2, -W / 2 + gap, W / 2 - gap, t + gap, z_cav - gap, td, D - 2 * t - 0.05,
             rng.uniform(0.25, 0.4), random_handle(rng, 0.2), rng);
}

inline void gen_dishwasher(ObjectBuilder& b, Rng& rng) {
  const double W = rng.uniform(0.44, 0.62), D = rng.uniform(0.55, 0.63),
               H = rng.uniform(0.78, 0.88);
  const double t = rng.uniform(0.012, 0.025), td = rng.uniform(0.04, 0.07),
               gap = rng.uniform(0.002, 0.006);
  const double kick = rng.uniform(0.06, 0.12);
  b.carcass(W, D, H, t);
  b.base().box(V3(D / 2 - 0.06, -W / 2 + t, t), V3(D / 2 - 0.04, W / 2 - t, kick));  // kick plate
  for (int i = 0; i < 2; ++i) {  // racks (fixed here)
    const double z = kick + (H - kick) * (0.25 + 0.4 * i);
    b.base().box(V3(-D / 2 + t + 0.02, -W / 2 + t + 0.02, z),
                 V3(D / 2 - 0.08, W / 2 - t - 0.02, z + 0.008));
    b.base().box(V3(-D / 2 + t + 0.02, -W / 2 + t + 0.02, z),
                 V3(-D / 2 + t + 0.03, W / 2 - t - 0.02, z + 0.1));
  }
  b.base().cylinder(V3(0, 0, t), V3(0, 0, kick + 0.04), 0.02, 12);  // spray arm hub
  const HandleStyle hs = rng.bernoulli(0.8) ? HandleStyle::bar : HandleStyle::none;
  b.bottom_door(D / 2, -W / 2 + gap, W / 2 - gap, kick + gap, H - gap, td, rng.uniform(1.4, 1.6),
                hs, rng);
}

inline void gen_refrigerator(ObjectBuilder& b, Rng& rng) {
  const double W = rng.uniform(0.55, 0.95), D = rng.uniform(0.6, 0.78), H = rng.uniform(1.3, 1.95);
  const double t = rng.uniform(0.03, 0.06), td = rng.uniform(0.04, 0.07),
               gap = rng.uniform(0.003, 0.008);
  b.carcass(W, D, H, t);
  const int layout = W > 0.8 ? rng.uniform_int(0, 2) : rng.uniform_int(0, 1);
  const double range = rng.uniform(1.6, 2.1);
  const bool hinge_left = rng.bernoulli(0.5);
  auto shelves = [&](double y0, double y1, double z0, double z1, int n) {
    for (int i = 1; i <= n; ++i) {
      const double z = z0 + i * (z1 - z0) / (n + 1);
      b.base().box(V3(-D / 2 + t, y0, z - 0.005), V3(D / 2 - 0.08, y1, z + 0.005));
    }
  };
  if (layout == 0) {  // one door
    shelves(-W / 2 + t, W / 2 - t, t, H - t, rng.uniform_int(2, 5));
    b.side_door(D / 2, -W / 2 + gap, W / 2 - gap, gap, H - gap, td, hinge_left, range,
                HandleStyle::bar, rng);
  } else if (layout == 1) {  // freezer on top (or bottom), two doors hinged on the same side
    const double zs = H * rng.uniform(0.3, 0.4);
    const bool freezer_top = rng.bernoulli(0.6);
    const double zsplit = freezer_top ? H - zs : zs;
    b.base().box(V3(-D / 2 + t, -W / 2 + t, zsplit - t / 2), V3(D / 2, W / 2 - t, zsplit + t / 2));
    shelves(-W / 2 + t, W / 2 - t, zsplit, H - t, rng.uniform_int(1, 3));
    shelves(-W / 2 + t, W / 2 - t, t, zsplit, rng.uniform_int(1, 3));
    b.side_door(D / 2, -W / 2 + gap, W / 2 - gap, gap, zsplit - gap / 2, td, hinge_left, range,
                HandleStyle::bar, rng);
    b.side_door(D / 2, -W / 2 + gap, W / 2 - gap, zsplit + gap / 2, H - gap, td, hinge_left, range,
                HandleStyle::bar, rng);
  } else {  // side by side
    const double ys = W * rng.uniform(-0.1, 0.05);
    b.base().box(V3(-D / 2 + t, ys - t / 2, t), V3(D / 2, ys + t / 2, H - t));
    shelves(-W / 2 + t, ys, t, H - t, rng.uniform_int(2, 4));
    shelves(ys, W / 2 - t, t, H - t, rng.uniform_int(2, 4));
    b.side_door(D / 2, -W / 2 + gap, ys - gap / 2, gap, H - gap, td, false, range, HandleStyle::bar,
                rng);
    b.side_door(D / 2, ys + gap / 2, W / 2 - gap, gap, H - gap, td, true, range, HandleStyle::bar,
                rng);
  }
}

inline void gen_safe(ObjectBuilder& b, Rng& rng) {
  const double W = rng.uniform(0.3, 0.6), D = rng.uniform(0.3, 0.5), H = rng.uniform(0.3, 0.8);
  const double t = rng.uniform(0.03, 0.06), td = rng.uniform(0.04, 0.08),
               gap = rng.uniform(0.002, 0.005);
  b.carcass(W, D, H, t);
  if (H > 0.45)
    b.base().box(V3(-D / 2 + t, -W / 2 + t, H / 2 - 0.005),
                 V3(D / 2 - 0.02, W / 2 - t, H / 2 + 0.005));
  const bool hinge_left = rng.bernoulli(0.5);
  const int l = b.side_door(D / 2, -W / 2 + gap, W / 2 - gap, gap, H - gap, td, hinge_left,
                            rng.uniform(1.5, 2.0),
                            rng.bernoulli(0.5) ? HandleStyle::bar : HandleStyle::knob, rng);
  // A combination dial near the door's centre.
  const double s = hinge_left ? -1.0 : 1.0;
  detail::MeshBuilder& m = b.meshes[std::size_t(l)];
  const double wd = W - 2 * gap;
  m.cylinder(V3(td, s * wd * 0.45, H * 0.62), V3(td + 0.02, s * wd * 0.45, H * 0.62),
             rng.uniform(0.025, 0.04), 20);
}

inline void gen_table(ObjectBuilder& b, Rng& rng) {
  const double W = rng.uniform(0.8, 1.6), D = rng.uniform(0.5, 0.8), H = rng.uniform(0.7, 0.78);
  const double top = rng.uniform(0.025, 0.045), leg = rng.uniform(0.035, 0.06);
  const double apron = rng.uniform(0.1, 0.16), td = rng.uniform(0.015, 0.022),
               gap = rng.uniform(0.002, 0.005);
  MeshBuilder& m = b.base();
  m.box(V3(-D / 2, -W / 2, H - top), V3(D / 2, W / 2, H));
  const bool pedestal = W > 1.1 && rng.bernoulli(0.5);
  const double pw = pedestal ? rng.uniform(0.35, 0.45) : 0.0;
  const double in = 0.03;
  // Legs (the pedestal replaces the two on the +y side).
  for (double y : {-W / 2 + in, W / 2 - in - leg})
    for (double x : {-D / 2 + in, D / 2 - in - leg}) {
      if (pedestal && y > 0) continue;
      if (rng.bernoulli(0.3))
        m.cylinder(V3(x + leg / 2, y + leg / 2, 0), V3(x + leg / 2, y + leg / 2, H - top), leg / 2,
                   12);
      else
        m.box(V3(x, y, 0), V3(x + leg, y + leg, H - top));
    }
  const double xf = D / 2 - in;  // drawer fronts sit flush with the apron front
  m.box(V3(-D / 2 + in, -W / 2 + in, H - top - apron),
        V3(-D / 2 + in + 0.018, W / 2 - in, H - top));  // back apron
  const HandleStyle hs = random_handle(rng, 0.4);
  const double y_end = pedestal ? W / 2 - in - pw : W / 2 - in - leg;
  const double y_beg = -W / 2 + in + leg;
  const int n = rng.uniform_int(1, 3);
  const double dw = (y_end - y_beg) / n;
  for (int i = 0; i < n; ++i)
    b.drawer(xf, y_beg + i * dw + gap, y_beg + (i + 1) * dw - gap, H - top - apron + gap,
             H - top - gap, td, D - 2 * in - 0.05, rng.uniform(0.3, 0.7) * (D - 2 * in), hs, rng);
  if (pedestal) {
    const double y0 = W / 2 - in - pw, y1 = W / 2 - in;
    m.box(V3(-D / 2 + in, y0, 0), V3(xf, y0 + 0.018, H - top));
    m.box(V3(-D / 2 + in, y1 - 0.018, 0), V3(xf, y1, H - top));
    m.box(V3(-D / 2 + in, y0, 0), V3(xf, y1, 0.03));
    const int k = rng.uniform_int(2, 4);
    const double zh = (H - top - 0.03) / k;
    for (int i = 0; i < k; ++i)
      b.drawer(xf, y0 + gap, y1 - gap, 0.03 + i * zh + gap, 0.03 + (i + 1) * zh - gap, td,
               D - 2 * in - 0.05, rng.uniform(0.4, 0.75) * (D - 2 * in), hs, rng);
  }
}

inline void gen_washing_machine(ObjectBuilder& b, Rng& rng) {
  const double W = rng.uniform(0.55, 0.62), D = rng.uniform(0.5, 0.62), H = rng.uniform(0.8, 0.87);
  const double t = rng.uniform(0.01, 0.02), gap = rng.uniform(0.003, 0.008);
  MeshBuilder& m = b.base();
  m.box(V3(-D / 2, -W / 2, 0), V3(-D / 2 + t, W / 2, H));
  m.box(V3(-D / 2, -W / 2, 0), V3(D / 2, -W / 2 + t, H));
  m.box(V3(-D / 2, W / 2 - t, 0), V3(D / 2, W / 2, H));
  m.box(V3(-D / 2, -W / 2, H - t), V3(D / 2, W / 2, H));
  m.box(V3(-D / 2, -W / 2, 0), V3(D / 2, W / 2, t));
  const double strip = rng.uniform(0.1, 0.16);
  // Front panel around a square opening of side 2r centred at (yc, zc).
  const double r = std::min(W * 0.36, (H - strip) * 0.36);
  const double zc = (H - strip) * rng.uniform(0.5, 0.56), yc = 0;
  const double xf0 = D / 2 - t, xf1 = D / 2;
  m.box(V3(xf0, -W / 2, H - strip), V3(xf1, W / 2, H - t));
  m.box(V3(xf0, -W / 2, t), V3(xf1, W / 2, zc - r));
  m.box(V3(xf0, -W / 2, zc + r), V3(xf1, W / 2, H - strip));
  m.box(V3(xf0, -W / 2, zc - r), V3(xf1, yc - r, zc + r));
  m.box(V3(xf0, yc + r, zc - r), V3(xf1, W / 2, zc + r));
  m.cylinder(V3(xf0 - 0.02, yc, zc), V3(-D / 2 + t + 0.05, yc, zc), r * 0.95, 24);  // drum
  m.cylinder(V3(xf1, W * 0.3, H - strip / 2), V3(xf1 + 0.025, W * 0.3, H - strip / 2), strip * 0.3,
             16);
  m.box(V3(xf1, -W / 2 + 0.04, H - strip * 0.75),
        V3(xf1 + 0.01, -W / 2 + 0.04 + W * 0.3, H - strip * 0.25));
  // Round door, hinged on the viewer's left (−y) edge of the opening.
  const double rd = r + rng.uniform(0.02, 0.05), thick = rng.uniform(0.04, 0.07);
  const V3 origin(xf1, yc - rd, zc);
  const int l =
      b.add_part("door", ArticulationType::revolute, origin, -V3::UnitZ(), rng.uniform(1.6, 2.0));
  MeshBuilder& d = b.meshes[std::size_t(l)];
  d.cylinder(V3(0, rd, 0), V3(thick, rd, 0), rd, 28);
  d.cylinder(V3(thick, rd, 0), V3(thick + 0.02, rd, 0), rd * 0.7, 24);  // porthole glass bulge
  ObjectBuilder::handle(d, HandleStyle::bar, thick, 2 * rd - 0.04, 0, rd * 0.5, true, rng);
  ++b.n_doors;
  (void)gap;
}

}  // namespace detail

/// Generates one articulated object of category `c` from `seed`.
///
/// The same (c, seed) always gives the same object, bit for bit, on any platform. Dimensions,
/// part counts and layouts, panel thickness, gaps, handle styles and inner structure are drawn
/// from ranges typical of real furniture and appliances (metres; revolute ranges 77°–120°,
/// drawers 25–85 % of their depth). See the file comment for the object frame and joint
/// conventions.
/// @tparam Scalar float or double
/// @param[in] c     the category
/// @param[in] seed  any 64-bit seed
/// @return an object whose links[0] is the base and whose movable joints are children of it;
///         name = "<slug>_<seed>", category = the PartNet-Mobility name
template <class Scalar>
ArticulatedObject<Scalar> generate_object(Category c, std::uint64_t seed) {
  detail::Rng rng(detail::mix_seed(seed, std::uint64_t(c) + 1));
  detail::ObjectBuilder b(std::string(category_slug(c)) + "_" + std::to_string(seed),
                          category_name(c));
  switch (c) {
    case Category::storage_furniture:
      detail::gen_storage(b, rng);
      break;
    case Category::microwave:
      detail::gen_microwave(b, rng);
      break;
    case Category::oven:
      detail::gen_oven(b, rng);
      break;
    case Category::dishwasher:
      detail::gen_dishwasher(b, rng);
      break;
    case Category::refrigerator:
      detail::gen_refrigerator(b, rng);
      break;
    case Category::safe:
      detail::gen_safe(b, rng);
      break;
    case Category::table:
      detail::gen_table(b, rng);
      break;
    case Category::washing_machine:
      detail::gen_washing_machine(b, rng);
      break;
  }
  return b.finish<Scalar>();
}

}  // namespace gmap::scene
