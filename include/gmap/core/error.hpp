/// @file
/// gmap's error types, the cold `raise` helper and the overridable GMAP_ASSERT (STYLE R8).
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>

namespace gmap {

/// Invalid data handed to a gmap function (empty cloud, NaN, out-of-range size, ...).
/// Messages read "[gmap] function_name: what is wrong; how to fix it".
class invalid_argument : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A failure that depends on the environment or on file contents (I/O, a malformed file,
/// a numerical breakdown). Same message convention as gmap::invalid_argument.
class runtime_error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

namespace detail {

/// Throws `Error` with the message "[gmap] <function>: <pieces...>". Kept out of line and cold
/// so that the checks on hot paths stay a compare and a predicted branch.
template <class Error, class... Pieces>
[[noreturn]] [[gnu::cold]] [[gnu::noinline]] void raise(const char* function, Pieces&&... pieces) {
  std::ostringstream message;
  message << "[gmap] " << function << ": ";
  (message << ... << std::forward<Pieces>(pieces));
  throw Error(message.str());
}

/// Untrusted text made safe to quote in an error message: control bytes (which would cut
/// `what()` at a NUL or garble a terminal) become \xNN, and text longer than `max` bytes is cut
/// with "...".
inline std::string printable(std::string_view text, std::size_t max = 200) {
  static constexpr char hex[] = "0123456789abcdef";
  std::string out;
  for (std::size_t i = 0; i < text.size() && i < max; ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c == 0x7f) {
      out += "\\x";
      out += hex[c >> 4];
      out += hex[c & 15];
    } else {
      out += char(c);
    }
  }
  if (text.size() > max) out += "...";
  return out;
}

}  // namespace detail
}  // namespace gmap

/// Programmer-precondition check (STYLE R8 tier 2). On unless NDEBUG or GMAP_NO_DEBUG is
/// defined. Define GMAP_ASSERT before including any gmap header to route it elsewhere (the
/// tests define GMAP_ASSERT_THROWS, which turns it into a throw of
/// gmap::testing::assertion_failure).
#ifndef GMAP_ASSERT
#if defined(GMAP_ASSERT_THROWS)
#include "gmap/testing/assertion.hpp"
#define GMAP_ASSERT(cond, msg)                                  \
  do {                                                          \
    if (!(cond)) throw ::gmap::testing::assertion_failure(msg); \
  } while (0)
#elif defined(NDEBUG) || defined(GMAP_NO_DEBUG)
#define GMAP_ASSERT(cond, msg) ((void)0)
#else
#include <cassert>
#define GMAP_ASSERT(cond, msg) assert((cond) && msg)
#endif
#endif
