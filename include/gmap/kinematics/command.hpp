/// @file
/// gmap::Command: the user's instruction ("open the drawer to 40%", or JSON
/// {"part": 2, "target": 0.4}) as a part reference plus a target state or a delta. The JSON form
/// is read by the strict RFC 8259 reader of gmap/io/detail/json.hpp.
#pragma once

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdlib>
#include <initializer_list>
#include <iterator>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "gmap/core/error.hpp"
#include "gmap/io/detail/json.hpp"

namespace gmap {

/// The verb of a command.
enum class CommandAction { open = 0, close = 1 };
/// What kind of part a command names.
enum class PartKind { any = 0, part = 1, door = 2, drawer = 3 };
/// A spatial qualifier of the part ("left door").
enum class PartSide { none = 0, left = 1, right = 2, top = 3, bottom = 4 };

/// The part a command refers to. `kind == any` means no part was named (the pipeline picks the
/// only or the most likely articulated part); `index` is the number as written ("door 1" → 1,
/// "part 2" → 2; −1 when absent); `side` is set by "left/right/top/bottom door|drawer".
struct PartRef {
  PartKind kind = PartKind::any;   ///< part, door, drawer, or any (not named)
  int index = -1;                  ///< the number as written, −1 if none
  PartSide side = PartSide::none;  ///< left/right/top/bottom, or none
  /// True when the command named a part at all.
  bool specified() const { return kind != PartKind::any; }
  /// Equality of all fields.
  bool operator==(const PartRef&) const = default;
};

/// A parsed articulation command.
///
/// `relative == false`: `value` is the absolute target state s' ∈ [0, 1] (0 closed, 1 fully
/// open; "close to 30%" means s' = 0.3). `relative == true`: `value` is a signed delta in
/// [−1, 1] ("open by 20%" → +0.2, "close by 20%" → −0.2). Use apply() to get s'.
struct Command {
  CommandAction action = CommandAction::open;  ///< open or close
  PartRef part;                                ///< the named part (or any)
  bool relative = false;                       ///< value is a delta ("by")
  double value = 1.0;                          ///< s' (absolute) or Δs (relative)

  /// The relative amount of "a bit", "a little" and "slightly": 20 % of the range.
  static constexpr double a_bit = 0.2;

  /// The accepted forms, as listed in every parse error.
  static constexpr const char* accepted_forms =
      "accepted forms: VERB [it | [the] [OBJECT] [PART]] [AMOUNT], VERB = \"open\" | \"close\" | "
      "\"shut\" | \"pull [out]\" | \"push [in]\" | \"slide out|in\", OBJECT = the object's name "
      "(fridge, oven, microwave, dishwasher, safe, cabinet, table, ...: its main part), PART = "
      "\"part K\" | \"door [K]\" | \"drawer [K]\" | \"left|right|top|bottom door|drawer [K]\", "
      "AMOUNT = \"to N%\" | \"by N%\" | \"N%\" | \"halfway\" | \"fully\" | \"all the way\" | "
      "\"a bit\" | \"a little\" | \"slightly\" (20%); e.g. \"open the drawer to 40%\", \"close "
      "door 1 by 20%\", \"open the fridge to 30%\", \"pull out the top drawer halfway\", \"open "
      "it fully\"; or JSON {\"part\": 2, \"target\": 0.4} with optional \"action\" "
      "(\"open\"/\"close\") and \"delta\" (signed, instead of \"target\"); \"part\" may also be "
      "a string like \"left door\"";

  /// Parses a command, case-insensitively. "open" alone means s' = 1, "close" alone s' = 0;
  /// "to N%" (or a bare "N%") is absolute, "by N%" relative (signed by the verb); N ∈ [0, 100].
  /// "halfway" is s' = 0.5, "fully" / "all the way" / "completely" the verb's end (1 or 0), "a
  /// bit" / "a little" / "slightly" a relative a_bit (signed by the verb). "shut", "push [in]",
  /// "slide in" close; "pull [out]", "slide out" open. "it", or the object's own name ("the
  /// fridge"), names no part: the pipeline takes the only or the most likely articulated part.
  /// Text that starts with '{' is parsed as the JSON form (a flat object; keys "part"
  /// (integer or part string), "target" ∈ [0, 1], "delta" ∈ [−1, 1], "action").
  /// @param[in] text  the command
  /// @throws gmap::invalid_argument quoting the text and listing the accepted forms
  static Command parse(std::string_view text);

  /// The clamped absolute target for a part currently at s_current: value for an absolute
  /// command, clamp(s_current + value, 0, 1) for a relative one.
  /// @throws gmap::invalid_argument if s_current is NaN or outside [0, 1]
  double apply(double s_current) const {
    if (!(s_current >= 0.0 && s_current <= 1.0))
      detail::raise<invalid_argument>("Command::apply", "s_current = ", s_current,
                                      " is outside [0, 1]; pass the part's normalized state");
    if (!relative) return value;
    return std::clamp(s_current + value, 0.0, 1.0);
  }
};

namespace detail {

[[noreturn]] inline void command_error(std::string_view text, const std::string& why) {
  raise<invalid_argument>("Command::parse", "cannot parse \"", printable(text),
                          "\": ", printable(why, 1000), "; ", Command::accepted_forms);
}

/// Parses a non-negative decimal number (digits with an optional fraction); false otherwise.
inline bool parse_number(const std::string& s, double& out) {
  if (s.empty()) return false;
  int dots = 0, digits = 0;
  for (char c : s) {
    if (c == '.') {
      ++dots;
    } else if (std::isdigit(static_cast<unsigned char>(c))) {
      ++digits;
    } else {
      return false;
    }
  }
  if (dots > 1 || digits == 0) return false;
  out = std::strtod(s.c_str(), nullptr);
  return true;
}

inline bool parse_integer(const std::string& s, int& out) {
  if (s.empty() || s.size() > 6) return false;
  for (char c : s)
    if (!std::isdigit(static_cast<unsigned char>(c))) return false;
  out = std::atoi(s.c_str());
  return true;
}

/// Lower-cased tokens; "40%" splits into "40" and "%"; trailing '.' / '!' of the text dropped.
inline std::vector<std::string> command_tokens(std::string_view text) {
  std::string s(text);
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  while (!s.empty() &&
         (s.back() == '.' || s.back() == '!' || std::isspace((unsigned char)s.back())))
    s.pop_back();
  std::vector<std::string> tokens;
  std::string cur;
  auto flush = [&] {
    if (!cur.empty()) tokens.push_back(cur);
    cur.clear();
  };
  for (char c : s) {
    if (std::isspace(static_cast<unsigned char>(c))) {
      flush();
    } else if (c == '%') {
      flush();
      tokens.emplace_back("%");
    } else {
      cur.push_back(c);
    }
  }
  flush();
  return tokens;
}

inline bool side_of(const std::string& t, PartSide& side) {
  if (t == "left")
    side = PartSide::left;
  else if (t == "right")
    side = PartSide::right;
  else if (t == "top")
    side = PartSide::top;
  else if (t == "bottom")
    side = PartSide::bottom;
  else
    return false;
  return true;
}

inline bool kind_of(const std::string& t, PartKind& kind) {
  if (t == "door")
    kind = PartKind::door;
  else if (t == "drawer")
    kind = PartKind::drawer;
  else
    return false;
  return true;
}

/// The object's own names ("open the fridge", "the cabinet's left door"): they name the
/// object's main part, not a part.
inline bool object_noun(std::string t) {
  if (t.size() > 2 && t.ends_with("'s")) t.resize(t.size() - 2);
  static constexpr std::string_view nouns[] = {
      "fridge", "refrigerator", "freezer",  "oven",      "microwave", "dishwasher",
      "safe",   "cabinet",      "cupboard", "wardrobe",  "closet",    "table",
      "desk",   "box",          "storage",  "furniture", "dresser",   "nightstand"};
  return std::find(std::begin(nouns), std::end(nouns), t) != std::end(nouns);
}

/// Parses a part reference from tokens[i..]; advances i. Returns false if none starts at i.
inline bool parse_part(const std::vector<std::string>& tk, std::size_t& i, PartRef& part,
                       std::string_view text) {
  auto is_pct = [&](std::size_t k) {
    return k < tk.size() && (tk[k] == "%" || tk[k] == "percent");
  };
  std::size_t k = i;
  if (k < tk.size() && tk[k] == "part") {
    int idx;
    if (k + 1 >= tk.size() || !parse_integer(tk[k + 1], idx) || is_pct(k + 2))
      command_error(text, "\"part\" must be followed by its number (\"part 2\")");
    part.kind = PartKind::part;
    part.index = idx;
    i = k + 2;
    return true;
  }
  PartSide side = PartSide::none;
  if (k < tk.size() && side_of(tk[k], side)) {
    ++k;
    PartKind kind;
    if (k >= tk.size() || !kind_of(tk[k], kind))
      command_error(text, "\"" + tk[k - 1] + "\" must be followed by \"door\" or \"drawer\"");
  }
  PartKind kind;
  if (k < tk.size() && kind_of(tk[k], kind)) {
    part.kind = kind;
    part.side = side;
    ++k;
    int idx;
    if (k < tk.size() && parse_integer(tk[k], idx) && !is_pct(k + 1)) {
      part.index = idx;
      ++k;
    }
    i = k;
    return true;
  }
  return false;
}

/// Parses the JSON form with the strict reader (gmap/io/detail/json.hpp) and checks that it is a
/// flat object: unique keys, values that are numbers, strings, bools or null. Reader errors are
/// rethrown as command errors.
inline std::vector<json::Member> parse_flat_json(std::string_view text) {
  json::Value root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    command_error(text, std::string("JSON: ") + e.what());
  }
  if (!root.is_object()) command_error(text, "JSON: the command must be an object");
  for (std::size_t k = 0; k < root.object.size(); ++k) {
    const json::Member& m = root.object[k];
    for (std::size_t j = 0; j < k; ++j)
      if (root.object[j].key == m.key) command_error(text, "JSON: duplicate key \"" + m.key + "\"");
    if (m.value.is_object() || m.value.is_array())
      command_error(text,
                    "JSON: nested objects and arrays are not supported (key \"" + m.key + "\")");
  }
  return std::move(root.object);
}

/// A JSON number as a double; a command error if it is out of double's range.
inline double json_command_number(const json::Value& v, std::string_view text) {
  double x = 0;
  if (!v.as_double(x)) command_error(text, "JSON: the number " + v.text + " is out of range");
  return x;
}

inline Command parse_json_command(std::string_view text) {
  Command cmd;
  bool has_action = false, has_target = false, has_delta = false;
  for (const auto& [key, v] : parse_flat_json(text)) {
    if (key == "part") {
      if (v.is_number()) {
        const double num = json_command_number(v, text);
        if (!v.is_integer_literal() || num < 0 || num > 999999)
          command_error(text, "\"part\" must be a non-negative integer or a part string");
        cmd.part.kind = PartKind::part;
        cmd.part.index = int(num);
      } else if (v.is_string()) {
        std::vector<std::string> tk = command_tokens(v.text);
        std::size_t i = 0;
        if (!parse_part(tk, i, cmd.part, text) || i != tk.size())
          command_error(text, "\"part\": \"" + v.text + "\" is not a part reference");
      } else {
        command_error(text, "\"part\" must be an integer or a string");
      }
    } else if (key == "target" || key == "delta") {
      if (!v.is_number()) command_error(text, "\"" + key + "\" must be a number");
      const double num = json_command_number(v, text);
      if (key == "target") {
        if (!(num >= 0 && num <= 1))
          command_error(text, "\"target\" must be in [0, 1] (a fraction, 0.4 for 40%)");
        has_target = true;
      } else {
        if (!(num >= -1 && num <= 1))
          command_error(text, "\"delta\" must be in [-1, 1] (a signed fraction)");
        has_delta = true;
      }
      cmd.value = num;
    } else if (key == "action") {
      if (!v.is_string()) command_error(text, "\"action\" must be a string");
      std::string a = v.text;
      for (char& c : a) c = char(std::tolower(static_cast<unsigned char>(c)));
      if (a == "open")
        cmd.action = CommandAction::open;
      else if (a == "close")
        cmd.action = CommandAction::close;
      else
        command_error(text, "\"action\" must be \"open\" or \"close\"");
      has_action = true;
    } else {
      command_error(text, "unknown key \"" + key + "\"");
    }
  }
  if (has_target && has_delta) command_error(text, "give either \"target\" or \"delta\", not both");
  if (!has_target && !has_delta) {
    if (!has_action) command_error(text, "missing \"target\", \"delta\" or \"action\"");
    cmd.value = cmd.action == CommandAction::open ? 1.0 : 0.0;
  }
  cmd.relative = has_delta;
  if (!has_action && has_delta && cmd.value < 0) cmd.action = CommandAction::close;
  return cmd;
}

}  // namespace detail

inline Command Command::parse(std::string_view text) {
  std::size_t first = 0;
  while (first < text.size() && std::isspace(static_cast<unsigned char>(text[first]))) ++first;
  if (first < text.size() && text[first] == '{')
    return detail::parse_json_command(text.substr(first));

  const std::vector<std::string> tk = detail::command_tokens(text);
  if (tk.empty()) detail::command_error(text, "the command is empty");
  auto at = [&](std::size_t k, std::string_view w) { return k < tk.size() && tk[k] == w; };
  auto opening_particle = [&](std::size_t k) { return at(k, "out") || at(k, "open"); };
  auto closing_particle = [&](std::size_t k) {
    return at(k, "in") || at(k, "closed") || at(k, "shut");
  };
  Command cmd;
  std::size_t i = 1;
  bool movement_verb = false;  // pull / push / slide take an optional particle ("out", "in")
  bool particle = false;       // ... which came right after the verb
  if (tk[0] == "open") {
    cmd.action = CommandAction::open;
  } else if (tk[0] == "close" || tk[0] == "shut") {
    cmd.action = CommandAction::close;
  } else if (tk[0] == "pull" || tk[0] == "push" || tk[0] == "slide") {
    movement_verb = true;
    cmd.action = tk[0] == "pull" ? CommandAction::open : CommandAction::close;
    if (opening_particle(1) && tk[0] != "push") {
      cmd.action = CommandAction::open;
      ++i, particle = true;
    } else if (closing_particle(1) && tk[0] != "pull") {
      cmd.action = CommandAction::close;
      ++i, particle = true;
    } else if (tk[0] == "slide") {
      detail::command_error(text, "\"slide\" must be followed by \"out\" or \"in\"");
    }
  } else {
    detail::command_error(text,
                          "it must start with a verb: \"open\", \"close\", \"shut\", "
                          "\"pull [out]\", \"push [in]\" or \"slide out|in\"");
  }
  if (at(i, "it")) {
    ++i;  // "open it": no part named
  } else {
    const bool had_the = at(i, "the");
    if (had_the) ++i;
    bool had_object = false;
    while (i < tk.size() && detail::object_noun(tk[i])) ++i, had_object = true;
    if (!detail::parse_part(tk, i, cmd.part, text) && had_the && !had_object)
      detail::command_error(text,
                            "\"the\" must be followed by a part (door, drawer, part K) or the "
                            "object's name (fridge, oven, cabinet, ...)");
  }
  if (movement_verb && !particle) {  // "pull the drawer out", "push the drawer in"
    if (cmd.action == CommandAction::open ? opening_particle(i) : closing_particle(i)) ++i;
  }
  // Amounts in words.
  auto rest_is = [&](std::initializer_list<std::string_view> words) {
    if (tk.size() - i != words.size()) return false;
    std::size_t k = i;
    for (std::string_view w : words)
      if (tk[k++] != w) return false;
    return true;
  };
  if (rest_is({"halfway"}) || rest_is({"half", "way"}) || rest_is({"half-way"})) {
    cmd.value = 0.5;
    return cmd;
  }
  if (rest_is({"fully"}) || rest_is({"completely"}) || rest_is({"all", "the", "way"})) {
    cmd.value = cmd.action == CommandAction::open ? 1.0 : 0.0;
    return cmd;
  }
  if (rest_is({"a", "bit"}) || rest_is({"a", "little"}) || rest_is({"a", "little", "bit"}) ||
      rest_is({"slightly"})) {
    cmd.relative = true;
    cmd.value = cmd.action == CommandAction::open ? a_bit : -a_bit;
    return cmd;
  }

  bool by = false, to = false;
  if (i < tk.size() && (tk[i] == "to" || tk[i] == "by")) {
    by = tk[i] == "by";
    to = !by;
    ++i;
  }
  if (i < tk.size()) {
    double pct;
    if (!detail::parse_number(tk[i], pct))
      detail::command_error(text, "unexpected word \"" + tk[i] + "\"");
    if (i + 1 >= tk.size() || (tk[i + 1] != "%" && tk[i + 1] != "percent"))
      detail::command_error(text, "the amount must be a percentage (\"" + tk[i] + "%\")");
    if (!(pct >= 0.0 && pct <= 100.0))
      detail::command_error(text, "the percentage must be within [0, 100]");
    i += 2;
    if (i != tk.size()) detail::command_error(text, "unexpected words after the percentage");
    cmd.relative = by;
    cmd.value = pct / 100.0;
    if (by && cmd.action == CommandAction::close) cmd.value = -cmd.value;
  } else {
    if (to || by) detail::command_error(text, "\"to\"/\"by\" must be followed by a percentage");
    cmd.value = cmd.action == CommandAction::open ? 1.0 : 0.0;
  }
  return cmd;
}

}  // namespace gmap
