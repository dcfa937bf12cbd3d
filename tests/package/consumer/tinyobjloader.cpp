// Consumer of gmap::tinyobjloader: writes a one-triangle OBJ and loads it through tinyobjloader.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <gmap/scene/obj_loader.hpp>

int main() {
  const auto path = std::filesystem::temp_directory_path() / "gmap_consumer_triangle.obj";
  std::ofstream(path) << "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
  const auto m = gmap::scene::load_obj<float>(path.string());
  std::filesystem::remove(path);
  std::printf("gmap::tinyobjloader consumer: %ld vertices, %ld faces (tinyobjloader: %d)\n",
              long(m.V.rows()), long(m.F.rows()),
              int(gmap::scene::obj_loader_uses_tinyobjloader()));
  return m.V.rows() == 3 && m.F.rows() == 1 && gmap::scene::obj_loader_uses_tinyobjloader() ? 0 : 1;
}
