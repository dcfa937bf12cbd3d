/// @file
/// Reading a whole file for gmap's parsers (io/, scene/): a missing file, a folder, a file that
/// shrinks while it is read or an operating-system read error is a gmap::runtime_error naming the
/// file, never an iostream exception, a std::bad_alloc from a bogus size or an empty string that a
/// parser would call "truncated". Thread-safe (no shared state).
#pragma once

#include <filesystem>
#include <fstream>
#include <ios>
#include <iterator>
#include <string>
#include <system_error>

#include "gmap/core/error.hpp"

namespace gmap::detail {

/// Reads the whole of `path` into a `Bytes` container (std::string or std::vector<std::uint8_t>).
/// Regular files are read in one call after their size is known, then to their end (a file that
/// grew, /proc files that report size 0, pipes, devices).
/// @param[in] path      the file
/// @param[in] function  the public function the errors name, e.g. "read_npy"
/// @throws gmap::runtime_error "[gmap] <function>: cannot open '<path>'; check the path",
///         "'<path>' is a folder, not a file; pass the path of a file inside it" or
///         "reading '<path>' failed (<reason>)"
template <class Bytes = std::string>
Bytes read_file(const std::filesystem::path& path, const char* function) {
  namespace fs = std::filesystem;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);
  if (fs::is_directory(st))
    raise<runtime_error>(function, "'", path.string(),
                         "' is a folder, not a file; pass the path of a file inside it");
  std::ifstream in(path, std::ios::binary);
  if (!in) raise<runtime_error>(function, "cannot open '", path.string(), "'; check the path");
  Bytes bytes;
  try {
    // A regular file's size lets it be read in one call; whatever follows (a file that grew, a
    // /proc file that reports size 0, a pipe) is read to its end.
    const std::uintmax_t size = fs::is_regular_file(st) ? fs::file_size(path, ec) : 0;
    if (size > 0 && !ec) {
      bytes.resize(std::size_t(size));
      in.read(reinterpret_cast<char*>(bytes.data()), std::streamsize(size));
      if (std::uintmax_t(in.gcount()) != size)
        raise<runtime_error>(function, "reading '", path.string(), "' failed (", in.gcount(),
                             " of ", size, " bytes read; did the file change meanwhile?)");
    }
    bytes.insert(bytes.end(), std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (in.bad())
      raise<runtime_error>(function, "reading '", path.string(), "' failed (stream error)");
  } catch (const std::ios_base::failure& e) {
    raise<runtime_error>(function, "reading '", path.string(), "' failed (", e.code().message(),
                         ")");
  }
  return bytes;
}

}  // namespace gmap::detail
